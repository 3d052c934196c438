"""EE (49), its min-max normalisation, and the non-dominated filter."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hybridnet_core.configuration.efficiency import energy_efficiency, non_dominated, normalise


def test_ee_min_max_hand_values() -> None:
    # A three-point front: ERT 100, 150, 300 s; EC 900, 400, 100 J.
    ert = np.array([100.0, 150.0, 300.0])
    ec = np.array([900.0, 400.0, 100.0])
    # N(ERT) = [0, 0.25, 1], N(EC) = [1, 0.375, 0]; Gamma 0.5: 1/0.5, 1/0.3125, 1/0.5
    np.testing.assert_allclose(energy_efficiency(ert, ec, gamma=0.5), [2.0, 3.2, 2.0])
    # Gamma 0.25: 1/0.75, 1/(0.0625 + 0.28125), 1/0.25
    np.testing.assert_allclose(energy_efficiency(ert, ec, gamma=0.25), [4 / 3, 1 / 0.34375, 4.0])
    # Gamma = 1 ranks by time only: the fastest point is the ideal, (49) unbounded there.
    got = energy_efficiency(ert, ec, gamma=1.0)
    assert math.isinf(got[0]) and got[1:].tolist() == pytest.approx([4.0, 1.0])
    # A common reference changes the scale: N over [100, 400] s and [100, 1000] J.
    ref = energy_efficiency(
        ert, ec, gamma=0.5, reference_ert_s=[100.0, 400.0], reference_ec_j=[100.0, 1000.0]
    )
    np.testing.assert_allclose(ref, [1 / (0.5 * 8 / 9), 1 / (0.5 / 6 + 0.5 / 3), 1 / (0.5 * 2 / 3)])
    with pytest.raises(ValueError, match="gamma"):
        energy_efficiency(ert, ec, gamma=1.5)
    with pytest.raises(ValueError, match="outside the reference"):
        energy_efficiency(ert, ec, reference_ert_s=[150.0, 300.0], reference_ec_j=ec)


def test_min_max_degenerate_fronts() -> None:
    # One point: nothing varies, both N are 0, (49) is unbounded (reported null).
    assert math.isinf(energy_efficiency([400.0], [5e5])[0])
    # Equal values of one objective: it normalises to 0 and only the other decides.
    assert normalise([7.0, 7.0], [7.0, 7.0]).tolist() == [0.0, 0.0]
    got = energy_efficiency([300.0, 300.0], [100.0, 300.0], gamma=0.5)
    assert math.isinf(got[0]) and got[1] == pytest.approx(2.0)
    # Inside (0, 1) no point of a front of two or more distinct points is unbounded.
    f = energy_efficiency([100.0, 200.0], [400.0, 100.0], gamma=0.5)
    assert f.tolist() == pytest.approx([2.0, 2.0])
    with pytest.raises(ValueError, match="reference"):
        normalise([1.0], [])


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 30), st.integers(0, 2**31))
def test_non_dominated_rows_do_not_dominate_each_other(k: int, seed: int) -> None:
    f = np.random.default_rng(seed).integers(0, 6, (k, 2)).astype(float)
    mask = non_dominated(f)
    assert mask.any()
    front = f[mask]
    for a in front:
        assert not np.any(np.all(front <= a, axis=1) & np.any(front < a, axis=1))
    for b in f[~mask]:  # every dropped row is dominated by some row
        assert np.any(np.all(f <= b, axis=1) & np.any(f < b, axis=1))
