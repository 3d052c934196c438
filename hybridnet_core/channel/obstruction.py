"""Terrain obstruction of D2D links: single knife-edge diffraction (ITU-R P.526-15, 4.1).

The paper isolates a GD "blocked by terrain" (Sec. IV) without a model; we add the
diffraction loss J(v) of the dominant terrain edge on the path to the path loss (1).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

EARTH_RADIUS_M = 6_371_000.0
# Elements per vectorised chunk of (links x profile samples): bounds peak memory.
_CHUNK_ELEMENTS = 2_000_000
# Slack (dB) on the exact prunes of obstruction_within_margin_db: rounding never drops a link.
_MARGIN_SLACK_DB = 1e-6


class HeightField(Protocol):
    def height_at(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray: ...


def knife_edge_loss_db(v: ArrayLike) -> np.ndarray:
    """J(v) = 6.9 + 20 log10(sqrt((v - 0.1)^2 + 1) + v - 0.1) for v > -0.78, else 0."""
    v = np.asarray(v, dtype=float)
    on = v > -0.78
    # Antennas a hair apart give |v| ~ 1e300: far below -0.78 the discarded branch would
    # cancel to log10(0) or NaN, far above it overflows to an infinite loss (blocked).
    w = np.where(on, v, 0.0)
    with np.errstate(over="ignore"):
        loss = 6.9 + 20.0 * np.log10(np.sqrt((w - 0.1) ** 2 + 1.0) + w - 0.1)
    return np.where(on, loss, 0.0)


def fresnel_parameter(
    clearance_m: ArrayLike, d1_m: ArrayLike, d2_m: ArrayLike, wavelength_m: float
) -> np.ndarray:
    """Fresnel-Kirchhoff v = h sqrt(2 (d1 + d2) / (lambda d1 d2)); h > 0 above the ray."""
    h = np.asarray(clearance_m, dtype=float)
    d1 = np.asarray(d1_m, dtype=float)
    d2 = np.asarray(d2_m, dtype=float)
    return h * np.sqrt(2.0 * (d1 + d2) / (wavelength_m * d1 * d2))


def _profile_chunks(samples: np.ndarray) -> Iterator[tuple[np.ndarray, int]]:
    """Row groups of the vectorised profile pass and the sample count each group shares.

    Rows are sorted by sample count so a chunk wastes little; every row of a chunk is
    sampled at the chunk's largest count, so the grouping is part of the result.
    """
    m = samples.size
    # Stable argsort is a radix sort for 16-bit keys: same order, several times faster.
    keys = samples.astype(np.int16) if m and samples.max() < 2**15 else samples
    order = np.argsort(keys, kind="stable")
    start = 0
    while start < m:
        rows = max(1, _CHUNK_ELEMENTS // int(samples[order[start]]))
        stop = min(m, start + rows)
        while stop - start > 1 and (stop - start) * samples[order[stop - 1]] > _CHUNK_ELEMENTS:
            stop = start + (stop - start) // 2
        yield order[start:stop], int(samples[order[stop - 1]])
        start = stop


def shared_sample_counts(horizontal_m: np.ndarray, step_m: float) -> np.ndarray:
    """The interior profile sample count each link is evaluated at, given all the links.

    A link needs ceil(d / step) - 1 >= 1 samples; the vectorised pass samples a chunk of
    links (:func:`_profile_chunks`) at the chunk's largest count, so a link's count, hence
    its loss, depends on the whole set of links it was computed with. Computing the counts
    of the whole set once lets a caller evaluate any subset with the same result.
    """
    samples = np.maximum(np.ceil(horizontal_m / step_m).astype(np.int64) - 1, 1)
    shared = np.empty(samples.size, dtype=np.int64)
    for idx, s in _profile_chunks(samples):
        shared[idx] = s
    return shared


def _groups_by_count(shared: np.ndarray) -> Iterator[tuple[np.ndarray, int]]:
    """Rows with equal shared count, in slices of at most ``_CHUNK_ELEMENTS`` elements."""
    if shared.size == 0:  # no link left (e.g. every pair pruned): no group, not one empty one
        return
    order = np.argsort(shared, kind="stable")
    counts = shared[order]
    edges = np.concatenate([[0], np.flatnonzero(np.diff(counts)) + 1, [counts.size]])
    for lo, hi in itertools.pairwise(edges.tolist()):
        s = int(counts[lo])
        step = max(1, _CHUNK_ELEMENTS // s)
        for start in range(lo, hi, step):
            yield order[start : min(hi, start + step)], s


def _coarse_strides(samples: int, base: int) -> list[int]:
    """Strides base^k, ..., base^2, base of the coarse passes, coarsest first.

    Every level keeps at least two points. The points t[stride - 1 :: stride] of a level
    are a subset of those of the next finer one (stride - 1 = base^k - 1 is congruent to
    base^(k-1) - 1), so each level's loss is a lower bound of the next one's.
    """
    strides: list[int] = []
    stride = base
    while base > 1 and samples >= 2 * stride:
        strides.insert(0, stride)
        stride *= base
    return strides


def _profile_loss_db(
    terrain: HeightField,
    a: np.ndarray,
    b: np.ndarray,
    horizontal: np.ndarray,
    t: np.ndarray,
    wavelength_m: float,
    k_factor: float,
) -> np.ndarray:
    """J(v_max) over the profile points at fractions ``t`` of each path a -> b."""
    x = a[:, None, 0] + t[None, :] * (b[:, None, 0] - a[:, None, 0])
    y = a[:, None, 1] + t[None, :] * (b[:, None, 1] - a[:, None, 1])
    ray = a[:, None, 2] + t[None, :] * (b[:, None, 2] - a[:, None, 2])
    d = horizontal[:, None]
    d1 = t[None, :] * d
    d2 = d - d1
    bulge = d1 * d2 / (2.0 * k_factor * EARTH_RADIUS_M)
    clearance = terrain.height_at(x, y) + bulge - ray
    with np.errstate(divide="ignore", invalid="ignore"):
        v = fresnel_parameter(clearance, d1, d2, wavelength_m).max(axis=1)
    # Co-located antennas have no profile to obstruct.
    return np.where(d[:, 0] > 0.0, knife_edge_loss_db(np.nan_to_num(v)), 0.0)


def _horizontal_m(a_xyz: np.ndarray, b_xyz: np.ndarray) -> np.ndarray:
    """Horizontal path length of each link."""
    return np.hypot(b_xyz[:, 0] - a_xyz[:, 0], b_xyz[:, 1] - a_xyz[:, 1])


def terrain_obstruction_db(
    terrain: HeightField,
    a_xyz: np.ndarray,
    b_xyz: np.ndarray,
    *,
    wavelength_m: float,
    step_m: float,
    k_factor: float = 4.0 / 3.0,
) -> np.ndarray:
    """Knife-edge loss J(v_max) of the most obstructing terrain point between a and b.

    Parameters
    ----------
    terrain : object with ``height_at(x_m, y_m)``
    a_xyz, b_xyz : (m, 3) arrays
        Antenna positions (metres, z above the terrain datum) of each link's ends.
    wavelength_m : float
    step_m : float
        Profile sampling step; a link gets ceil(d / step) - 1 interior samples.
    k_factor : float
        Effective earth radius factor for the earth-bulge term d1 d2 / (2 k R_e).

    Returns
    -------
    (m,) array of losses in dB (0 for a path clear of the first Fresnel zone's 60 %).
    """
    a_xyz = np.asarray(a_xyz, dtype=float)
    b_xyz = np.asarray(b_xyz, dtype=float)
    horizontal = _horizontal_m(a_xyz, b_xyz)
    shared = shared_sample_counts(horizontal, step_m)
    loss = np.zeros(a_xyz.shape[0])
    for idx, s in _groups_by_count(shared):
        t = np.arange(1, s + 1) / (s + 1.0)
        loss[idx] = _profile_loss_db(
            terrain, a_xyz[idx], b_xyz[idx], horizontal[idx], t, wavelength_m, k_factor
        )
    return loss


def obstruction_within_margin_db(
    terrain: HeightField,
    a_xyz: np.ndarray,
    b_xyz: np.ndarray,
    margin_db: np.ndarray,
    *,
    wavelength_m: float,
    step_m: float,
    k_factor: float = 4.0 / 3.0,
    coarse_stride: int = 4,
    shared_samples: np.ndarray | None = None,
) -> np.ndarray:
    """:func:`terrain_obstruction_db` for the links whose loss may stay within ``margin_db``.

    A link that closes only if its obstruction loss is at most ``margin_db`` needs the
    exact loss only when it does; for the others any value above the margin will do.
    Two exact prunes skip that work:

    * ``margin_db < 0``: J >= 0, so the link can never close (result ``inf``);
    * a coarse profile of every ``coarse_stride``-th sample of the fine profile: the
      coarse points are a subset of the fine ones, so v_coarse <= v_fine and, J being
      increasing, J(v_coarse) <= J(v_fine); a coarse loss above the margin proves the
      fine one is too (result: the coarse loss, a lower bound of the exact one).

    Every other link gets exactly the value :func:`terrain_obstruction_db` gives for the
    same ``a_xyz, b_xyz`` (same sample counts, same sample points, same arithmetic).

    Parameters
    ----------
    terrain, a_xyz, b_xyz, wavelength_m, step_m, k_factor
        As :func:`terrain_obstruction_db`.
    margin_db : (m,) array
        Largest obstruction loss with which each link still closes.
    coarse_stride : int
        Fine samples per coarse sample; profiles shorter than two strides skip the
        coarse pass.
    shared_samples : (m,) int array, optional
        Each link's sample count from :func:`shared_sample_counts` over the larger set of
        links these were taken from, so that the result equals that set's losses; by
        default the counts over these links.

    Returns
    -------
    (m,) array of losses in dB: exact where ``result <= margin_db`` may hold, otherwise
    a value greater than ``margin_db``.
    """
    if coarse_stride < 1:
        raise ValueError(f"coarse_stride must be >= 1 (got {coarse_stride!r})")
    a_xyz = np.asarray(a_xyz, dtype=float)
    b_xyz = np.asarray(b_xyz, dtype=float)
    margin_db = np.asarray(margin_db, dtype=float)
    horizontal = _horizontal_m(a_xyz, b_xyz)
    if shared_samples is None:
        shared_samples = shared_sample_counts(horizontal, step_m)
    elif np.shape(shared_samples) != margin_db.shape:
        raise ValueError(
            f"shared_samples has shape {np.shape(shared_samples)}, margin_db {margin_db.shape}"
        )
    loss = np.full(a_xyz.shape[0], np.inf)
    rows = np.flatnonzero(margin_db >= -_MARGIN_SLACK_DB)
    for group, s in _groups_by_count(np.asarray(shared_samples)[rows]):
        idx = rows[group]
        t = np.arange(1, s + 1) / (s + 1.0)
        for stride in _coarse_strides(s, coarse_stride):
            coarse = _profile_loss_db(
                terrain,
                a_xyz[idx],
                b_xyz[idx],
                horizontal[idx],
                t[stride - 1 :: stride],
                wavelength_m,
                k_factor,
            )
            blocked = coarse > margin_db[idx] + _MARGIN_SLACK_DB
            loss[idx[blocked]] = coarse[blocked]
            idx = idx[~blocked]
            if idx.size == 0:
                break
        if idx.size == 0:
            continue
        loss[idx] = _profile_loss_db(
            terrain, a_xyz[idx], b_xyz[idx], horizontal[idx], t, wavelength_m, k_factor
        )
    return loss
