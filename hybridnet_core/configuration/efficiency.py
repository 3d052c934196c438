"""Energy efficiency (49) and the Pareto-front decision rule."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

# Why an EE value is absent (JSON ``null``): the point is the ideal of its reference.
UNBOUNDED_REASON = (
    "unbounded: the point is best in every weighted objective of its reference, so the "
    "weighted sum of (49) is 0 (docs/model.md, (49))"
)


#: Priority weights of Fig. 8(d). Gamma = 0 or 1 is left out: with min-max N(.) the best
#: point of the one weighted objective has N = 0 there, so the maximum of (49) is unbounded.
GAMMAS: tuple[float, ...] = (0.1, 0.25, 0.5, 0.75, 0.9)


def normalise(values: ArrayLike, reference: ArrayLike) -> np.ndarray:
    """N(.) of (49): min-max over ``reference``, (v - min) / (max - min), in [0, 1].

    Sec. IV normalises ERT and EC "to fall between 0 and 1". An objective that does not
    vary over the reference (one point, or equal values) carries no information for the
    choice: it normalises to 0 everywhere (docs/model.md, (49)). ``values`` must lie within
    the reference's range.
    """
    ref = np.asarray(reference, dtype=float)
    v = np.asarray(values, dtype=float)
    if ref.size == 0 or not np.all(np.isfinite(ref)):
        raise ValueError(f"reference must be non-empty and finite (got {ref.tolist()!r})")
    lo, hi = float(ref.min()), float(ref.max())
    span = hi - lo
    tol = 1e-9 * max(abs(lo), abs(hi), 1.0)
    if v.size and (float(np.min(v)) < lo - tol or float(np.max(v)) > hi + tol):
        raise ValueError(f"values {v.tolist()!r} lie outside the reference range [{lo}, {hi}]")
    if span <= tol:
        return np.zeros_like(v)
    return np.clip((v - lo) / span, 0.0, 1.0)


def energy_efficiency(
    ert_s: ArrayLike,
    ec_j: ArrayLike,
    *,
    gamma: float = 0.5,
    reference_ert_s: ArrayLike | None = None,
    reference_ec_j: ArrayLike | None = None,
) -> np.ndarray:
    """EE = [Gamma N(ERT) + (1 - Gamma) N(EC)]^-1, (49), N(.) min-max (:func:`normalise`).

    Parameters
    ----------
    ert_s, ec_j : arrays
        Maximum emergency response time (42) and total energy consumption (43).
    gamma : float
        Priority weight Gamma in [0, 1] (0.5 in the paper: time as important as energy).
    reference_ert_s, reference_ec_j : arrays, optional
        The set the normalisation N(.) is taken over (default: the points themselves);
        comparing schemes needs one common reference.

    Returns
    -------
    EE of every point; ``inf`` where the weighted sum is 0 (the point is the reference's
    ideal in every weighted objective): (49) is unbounded there and the point is the best
    by (49)'s order. Writers report it as ``null`` with :data:`UNBOUNDED_REASON`.
    """
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must be in [0, 1] (got {gamma!r})")
    ert = np.asarray(ert_s, dtype=float)
    ec = np.asarray(ec_j, dtype=float)
    n_ert = normalise(ert, ert if reference_ert_s is None else reference_ert_s)
    n_ec = normalise(ec, ec if reference_ec_j is None else reference_ec_j)
    weighted = np.asarray(gamma * n_ert + (1.0 - gamma) * n_ec, dtype=float)
    return np.divide(1.0, weighted, out=np.full_like(weighted, math.inf), where=weighted > 0.0)


def best_ee_by_gamma(
    ert_s: ArrayLike, ec_j: ArrayLike, gammas: tuple[float, ...] = GAMMAS
) -> list[float]:
    """Fig. 8(d): the largest EE (49) over one front for each priority weight Gamma."""
    return [float(np.max(energy_efficiency(ert_s, ec_j, gamma=g))) for g in gammas]


def non_dominated(objectives: np.ndarray) -> np.ndarray:
    """Boolean mask of the rows of ``objectives`` (k, m) that no other row dominates (minimise)."""
    f = np.asarray(objectives, dtype=float)
    le = np.all(f[:, None, :] <= f[None, :, :], axis=2)
    lt = np.any(f[:, None, :] < f[None, :, :], axis=2)
    dominated = np.any(le & lt, axis=0)
    return ~dominated
