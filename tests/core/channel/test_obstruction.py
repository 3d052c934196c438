"""Knife-edge obstruction (ITU-R P.526): J(v), v, and a hand-built ridge."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hybridnet_core.channel.obstruction import (
    EARTH_RADIUS_M,
    fresnel_parameter,
    knife_edge_loss_db,
    terrain_obstruction_db,
)
from hybridnet_core.terrain.model import Terrain


def j_of(v: float) -> float:
    return 6.9 + 20 * math.log10(math.sqrt((v - 0.1) ** 2 + 1) + v - 0.1) if v > -0.78 else 0.0


def test_knife_edge_hand_values() -> None:
    # grazing incidence costs 6.03 dB
    assert knife_edge_loss_db(0.0) == pytest.approx(6.0328, abs=1e-4)
    # J(2.4) = 6.9 + 20 log10(sqrt(2.3^2 + 1) + 2.3) = 20.54 dB
    assert knife_edge_loss_db(2.4) == pytest.approx(20.54, abs=0.01)
    assert knife_edge_loss_db(-1.0) == 0.0
    assert knife_edge_loss_db(-0.78) == pytest.approx(0.0, abs=0.01)  # continuous at the cut


def test_knife_edge_loss_of_extreme_v_is_exact_and_quiet() -> None:
    """|v| ~ 1e300 (GDs a hair apart): 0 far below the cut, an infinite loss far above."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loss = knife_edge_loss_db([-1e300, -np.inf, np.nan, 1e300, np.inf, 2.4])
    np.testing.assert_array_equal(loss[:5], [0.0, 0.0, 0.0, np.inf, np.inf])
    assert loss[5] == pytest.approx(20.54, abs=0.01)


def test_fresnel_parameter_hand_value() -> None:
    # 10 sqrt(2 * 1000 / (0.5 * 500 * 500)) = 1.2649
    assert fresnel_parameter(10.0, 500.0, 500.0, 0.5) == pytest.approx(1.26491, rel=1e-5)


def ridge_terrain() -> Terrain:
    """Flat ground at 0 m with one 30 m ridge along x = 510 m (nodes every 30 m)."""
    z = np.zeros((5, 35))
    z[:, 17] = 30.0  # x = 17 * 30 = 510 m
    return Terrain(elevation_m=z, cell_m=30.0)


def test_ridge_gives_the_hand_computed_loss() -> None:
    terrain = ridge_terrain()
    lam = 0.6924
    a = np.array([[10.0, 60.0, 10.0]])
    b = np.array([[1010.0, 60.0, 10.0]])
    # d = 1000 m, 33 interior samples at t = j / 34: j = 17 lands on x = 510 m, the ridge top.
    loss = terrain_obstruction_db(terrain, a, b, wavelength_m=lam, step_m=30.0)
    bulge = 500 * 500 / (2 * 4 / 3 * EARTH_RADIUS_M)
    v = (30.0 + bulge - 10.0) * math.sqrt(2 * 1000 / (lam * 500 * 500))
    assert loss[0] == pytest.approx(j_of(v), abs=1e-9)
    assert 19.0 < loss[0] < 20.0  # v = 2.15: a deep shadow


def test_clear_path_and_symmetry() -> None:
    terrain = ridge_terrain()
    high_a = np.array([[10.0, 60.0, 200.0]])
    high_b = np.array([[1010.0, 60.0, 200.0]])
    assert terrain_obstruction_db(terrain, high_a, high_b, wavelength_m=0.69, step_m=30.0)[0] == 0
    a = np.array([[10.0, 60.0, 10.0], [100.0, 30.0, 5.0]])
    b = np.array([[1010.0, 60.0, 12.0], [900.0, 90.0, 8.0]])
    fwd = terrain_obstruction_db(terrain, a, b, wavelength_m=0.69, step_m=30.0)
    back = terrain_obstruction_db(terrain, b, a, wavelength_m=0.69, step_m=30.0)
    np.testing.assert_allclose(fwd, back, atol=1e-9)


def test_co_located_antennas_are_unobstructed() -> None:
    terrain = ridge_terrain()
    p = np.array([[510.0, 60.0, 1.0]])
    assert terrain_obstruction_db(terrain, p, p, wavelength_m=0.69, step_m=30.0)[0] == 0.0


def random_links(n: int, *, terrain_seed: int, seed: int):
    """n links between random antennas 1.5 m above 150 m synthetic relief, and the rng."""
    from hybridnet_core.terrain.synthetic import synthetic_terrain

    terrain = synthetic_terrain(3000.0, 3000.0, relief_m=150.0, seed=terrain_seed)
    rng = np.random.default_rng(seed)
    a = np.column_stack([rng.uniform(0, 3000, (n, 2)), np.zeros(n)])
    b = np.column_stack([rng.uniform(0, 3000, (n, 2)), np.zeros(n)])
    a[:, 2] = terrain.height_at(a[:, 0], a[:, 1]) + 1.5
    b[:, 2] = terrain.height_at(b[:, 0], b[:, 1]) + 1.5
    return terrain, a, b, rng


def test_pruned_losses_are_exact_within_the_margin_and_bounds_beyond() -> None:
    from hybridnet_core.channel.obstruction import obstruction_within_margin_db

    terrain, a, b, rng = random_links(400, terrain_seed=2, seed=3)
    n = 400
    margin = rng.uniform(-5.0, 40.0, n)
    kw = dict(wavelength_m=0.6924, step_m=30.0)
    exact = terrain_obstruction_db(terrain, a, b, **kw)
    pruned = obstruction_within_margin_db(terrain, a, b, margin, **kw)
    inside = exact <= margin
    # every link that can close gets the exact loss; every other one is shown not to close
    np.testing.assert_array_equal(pruned[inside], exact[inside])
    assert np.all(pruned[~inside] > margin[~inside])
    # a negative margin can never close (inf); otherwise the coarse loss is a lower bound
    assert np.all(np.isinf(pruned[margin < 0]))
    coarse = ~inside & (margin >= 0)
    assert np.all(pruned[coarse] <= exact[coarse] + 1e-9)
    assert inside.any() and (~inside).any()


def test_a_subset_with_shared_counts_gets_the_full_sets_losses() -> None:
    from hybridnet_core.channel.obstruction import (
        _horizontal_m,
        obstruction_within_margin_db,
        shared_sample_counts,
    )

    terrain, a, b, rng = random_links(300, terrain_seed=4, seed=8)
    n = 300
    kw = dict(wavelength_m=0.6924, step_m=30.0)
    full = terrain_obstruction_db(terrain, a, b, **kw)
    shared = shared_sample_counts(_horizontal_m(a, b), 30.0)
    assert np.all(shared >= np.ceil(_horizontal_m(a, b) / 30.0) - 1)  # never coarser
    part = rng.permutation(n)[:90]
    margin = np.full(part.size, np.inf)  # every link may close: all exact
    got = obstruction_within_margin_db(
        terrain, a[part], b[part], margin, shared_samples=shared[part], **kw
    )
    np.testing.assert_array_equal(got, full[part])
    with pytest.raises(ValueError, match="shared_samples"):
        obstruction_within_margin_db(terrain, a, b, np.zeros(n), shared_samples=shared[:5], **kw)


@pytest.mark.parametrize("samples", [1, 7, 8, 31, 32, 127, 128, 600])
def test_coarse_levels_are_nested_subsets(samples: int) -> None:
    from hybridnet_core.channel.obstruction import _coarse_strides

    strides = _coarse_strides(samples, 4)
    assert strides == sorted(strides, reverse=True)
    t = np.arange(samples)
    levels = [set(t[s - 1 :: s].tolist()) for s in strides] + [set(t.tolist())]
    for coarse, fine in itertools.pairwise(levels):
        assert coarse <= fine and len(coarse) >= 2


@pytest.mark.parametrize("n", [0, 1])
def test_no_links_give_no_losses(n: int) -> None:
    """An empty link set (every candidate pair pruned) is an empty result, not an error."""
    from hybridnet_core.channel.obstruction import obstruction_within_margin_db

    terrain, a, b, _ = random_links(n, terrain_seed=2, seed=3)
    kw = dict(wavelength_m=0.6924, step_m=30.0)
    assert terrain_obstruction_db(terrain, a, b, **kw).shape == (n,)
    assert obstruction_within_margin_db(terrain, a, b, np.zeros(n), **kw).shape == (n,)


@settings(max_examples=40, deadline=None)
@example(n=3, seed=0, shift_db=-40.0)  # every margin negative: no row left to profile
@example(n=0, seed=0, shift_db=0.0)
@given(n=st.integers(0, 30), seed=st.integers(0, 2**32 - 1), shift_db=st.floats(-40.0, 40.0))
def test_pruned_losses_agree_with_the_exact_ones(n: int, seed: int, shift_db: float) -> None:
    """Exact where the link may close, above the margin elsewhere; inf for a negative margin."""
    from hybridnet_core.channel.obstruction import obstruction_within_margin_db

    terrain, a, b, rng = random_links(n, terrain_seed=5, seed=seed)
    margin = rng.uniform(-5.0, 30.0, n) + shift_db
    kw = dict(wavelength_m=0.6924, step_m=30.0)
    exact = terrain_obstruction_db(terrain, a, b, **kw)
    pruned = obstruction_within_margin_db(terrain, a, b, margin, **kw)
    inside = exact <= margin
    np.testing.assert_array_equal(pruned[inside], exact[inside])
    assert np.all(pruned[~inside] > margin[~inside])
    assert np.all(np.isinf(pruned[margin < 0]))
