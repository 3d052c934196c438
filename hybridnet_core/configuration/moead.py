"""Solve (42)-(47) with MOEA/D (46) and pick the front point of maximum EE (49)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pymoo.algorithms.moo.moead import ParallelMOEAD
from pymoo.optimize import minimize
from pymoo.util.ref_dirs import get_reference_directions

from hybridnet_core.configuration.efficiency import energy_efficiency, non_dominated
from hybridnet_core.configuration.problem import ConfigurationEvaluator, NetworkConfigurationProblem


class InfeasibleConfiguration(ValueError):
    """No evaluated configuration keeps every UAV within E_max (45)."""

    def __init__(self, num_uavs: int, excess_j: float) -> None:
        self.num_uavs = num_uavs
        self.excess_j = excess_j
        super().__init__(
            f"no configuration keeps every UAV within E_max (45): the best, {num_uavs} UAVs, "
            f"exceeds it by {excess_j / 1e3:.1f} kJ"
        )


@dataclass(frozen=True)
class ParetoPoint:
    """One configuration on the front: UAV count, TDCC powers, ERT, EC and EE."""

    num_uavs: int
    power_w: np.ndarray
    ert_s: float
    ec_j: float
    ee: float


@dataclass(frozen=True)
class Configuration:
    """The front (by increasing UAV count, then ERT) and the point of maximum EE."""

    front: tuple[ParetoPoint, ...]
    chosen: ParetoPoint
    gamma: float


def configure_network(
    evaluator: ConfigurationEvaluator,
    *,
    gamma: float = 0.5,
    pop_size: int = 40,
    generations: int = 60,
    seed: int | None = None,
) -> Configuration:
    """MOEA/D with Tchebycheff decomposition (46) over (42)-(45); EE (49) decides.

    Parameters
    ----------
    evaluator : ConfigurationEvaluator
        Analytic ERT and EC of a batch of (x, y); see ``configuration/model.py``.
    gamma : float
        Priority weight Gamma of (49).
    pop_size, generations : int
        MOEA/D population (one weight vector each) and iterations.
    seed : int, optional
        Seed of the optimiser's random stream.

    Returns
    -------
    Configuration
        Feasible non-dominated points of the final population; ``chosen`` maximises EE
        with N(.) taken over the front.

    References
    ----------
    Q. Zhang and H. Li, "MOEA/D: A multiobjective evolutionary algorithm based on
    decomposition", IEEE Trans. Evol. Comput. 11(6), 2007.
    """
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1] (got {gamma!r})")
    problem = NetworkConfigurationProblem(evaluator)
    rng = np.random.default_rng(seed)
    # Seed every UAV count into the first generation: x is coarse, and MOEA/D's mating
    # rarely reaches counts that no parent has.
    counts = np.resize(np.arange(1, len(evaluator.uav_counts) + 1), pop_size)
    start = np.column_stack([counts.astype(float), rng.random((pop_size, evaluator.num_tdccs))])
    ref_dirs = get_reference_directions("uniform", 2, n_partitions=pop_size - 1)
    algorithm = ParallelMOEAD(ref_dirs, n_neighbors=max(2, min(15, pop_size // 2)), sampling=start)
    result = minimize(problem, algorithm, ("n_gen", generations), seed=seed, verbose=False)
    # Proposition 2's corner of every x (each y_i at its lower bound of (44)) is evaluated
    # too: where the rate does not follow the power (the LoRa rate) it is the least-EC
    # point of that x, which a stochastic search only approaches.
    corners = np.column_stack(
        [np.arange(1, len(evaluator.uav_counts) + 1, dtype=float),
         np.zeros((len(evaluator.uav_counts), evaluator.num_tdccs))]
    )  # fmt: skip
    x = np.vstack([start, corners, np.atleast_2d(result.pop.get("X"))])
    return _front(problem, x, gamma)


def _front(problem: NetworkConfigurationProblem, x: np.ndarray, gamma: float) -> Configuration:
    m, power = problem.decode(x)
    ev = problem.evaluator.evaluate(m, power)
    feasible = ev.energy_excess_j <= 0.0
    if not np.any(feasible):
        worst = int(np.argmin(ev.energy_excess_j))
        raise InfeasibleConfiguration(int(m[worst]), float(ev.energy_excess_j[worst]))
    m, power = m[feasible], power[feasible]
    f = np.column_stack([ev.ert_s[feasible], ev.ec_j[feasible]])
    keep = non_dominated(f)
    m, power, f = m[keep], power[keep], f[keep]
    # Points that differ only in the last digits of the powers are one point of the front.
    scale = np.maximum(np.abs(f).max(axis=0), 1e-300)
    _, unique = np.unique(np.column_stack([m, np.round(f / scale, 6)]), axis=0, return_index=True)
    order = unique[np.lexsort((f[unique, 0], m[unique]))]
    ee = energy_efficiency(f[order, 0], f[order, 1], gamma=gamma)
    front = tuple(
        ParetoPoint(int(m[k]), power[k].copy(), float(f[k, 0]), float(f[k, 1]), float(e))
        for k, e in zip(order, ee, strict=True)
    )
    chosen = max(front, key=lambda p: (p.ee, -p.num_uavs))
    return Configuration(front=front, chosen=chosen, gamma=gamma)
