"""MOEA/D on a toy evaluator with a known front, and the problem's decoding."""

import numpy as np
import pytest

from hybridnet_core.configuration.moead import InfeasibleConfiguration, configure_network
from hybridnet_core.configuration.problem import Evaluation, NetworkConfigurationProblem


class Toy:
    """ERT = 100 / x + sum(1 - y) (powers shorten time), EC = 10 x + sum(y); E_j <= cap."""

    num_tdccs = 3
    uav_counts = (1, 2, 3, 4, 5, 6)

    def __init__(self, cap_uavs: int = 6) -> None:
        self.cap_uavs = cap_uavs

    def power_bounds_w(self, num_uavs: int) -> tuple[np.ndarray, np.ndarray]:
        return np.full(3, 0.1 * num_uavs), np.full(3, 1.0)

    def evaluate(self, num_uavs: np.ndarray, power_w: np.ndarray) -> Evaluation:
        m = num_uavs.astype(float)
        return Evaluation(
            ert_s=100.0 / m + (1.0 - power_w).sum(axis=1),
            ec_j=10.0 * m + power_w.sum(axis=1),
            energy_excess_j=np.where(num_uavs > self.cap_uavs, 1.0, 0.0),
        )


def test_decode_maps_onto_the_candidate_counts() -> None:
    class Sparse(Toy):
        uav_counts = (1, 4, 9)

    m, _ = NetworkConfigurationProblem(Sparse()).decode(np.array([[0.6, 0, 0, 0], [3.4, 0, 0, 0]]))
    assert m.tolist() == [1, 9]


def test_decode_respects_the_bounds_of_each_count() -> None:
    problem = NetworkConfigurationProblem(Toy())
    x = np.array([[0.5, 0.0, 0.5, 1.0], [6.49, 1.0, 0.0, 0.25], [3.2, 0.5, 0.5, 0.5]])
    m, power = problem.decode(x)
    assert m.tolist() == [1, 6, 3]
    np.testing.assert_allclose(power[0], [0.1, 0.55, 1.0])
    np.testing.assert_allclose(power[1], [1.0, 0.6, 0.7])
    assert problem.n_var == 4 and problem.n_obj == 2


def test_front_is_non_dominated_and_the_choice_maximises_ee() -> None:
    config = configure_network(Toy(), gamma=0.5, pop_size=20, generations=30, seed=1)
    f = np.array([[q.ert_s, q.ec_j] for q in config.front])
    for a in f:
        assert not np.any(np.all(f <= a, axis=1) & np.any(f < a, axis=1))
    assert config.chosen.ee == max(q.ee for q in config.front)
    counts = {q.num_uavs for q in config.front}
    assert len(counts) >= 4  # x spans the trade-off, not one corner
    lo, hi = Toy().power_bounds_w(config.chosen.num_uavs)
    assert np.all(config.chosen.power_w >= lo - 1e-12) and np.all(config.chosen.power_w <= hi)


def test_energy_cap_excludes_counts_and_seed_is_reproducible() -> None:
    a = configure_network(Toy(cap_uavs=3), pop_size=12, generations=15, seed=4)
    assert max(q.num_uavs for q in a.front) <= 3
    b = configure_network(Toy(cap_uavs=3), pop_size=12, generations=15, seed=4)
    assert [(q.num_uavs, q.ert_s, q.ec_j) for q in a.front] == [
        (q.num_uavs, q.ert_s, q.ec_j) for q in b.front
    ]
    with pytest.raises(ValueError, match="gamma"):
        configure_network(Toy(), gamma=-0.1)


def test_no_feasible_configuration_raises() -> None:
    class Hopeless(Toy):
        def evaluate(self, num_uavs, power_w):  # type: ignore[no-untyped-def]
            ev = super().evaluate(num_uavs, power_w)
            return Evaluation(ev.ert_s, ev.ec_j, np.ones(num_uavs.size))

    with pytest.raises(InfeasibleConfiguration, match="E_max"):
        configure_network(Hopeless(), pop_size=6, generations=3, seed=0)


def test_where_power_only_costs_energy_the_front_has_every_x_at_its_lower_bound() -> None:
    class LoraLike(Toy):
        """ERT does not depend on y (a fixed rate); EC grows with y: one point per x."""

        def evaluate(self, num_uavs, power_w):  # type: ignore[no-untyped-def]
            m = num_uavs.astype(float)
            return Evaluation(100.0 / m, 10.0 * m + power_w.sum(axis=1), np.zeros(m.size))

    config = configure_network(LoraLike(), pop_size=10, generations=5, seed=3)
    assert [q.num_uavs for q in config.front] == [1, 2, 3, 4, 5, 6]
    for q in config.front:
        np.testing.assert_array_equal(q.power_w, LoraLike().power_bounds_w(q.num_uavs)[0])
