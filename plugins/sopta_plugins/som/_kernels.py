"""The Kohonen SOM hot paths: nearest-unit search and the online training loop.

Layout: prototypes are the columns of ``wt`` (shape ``(dim, n_units)``), so the squared
distance of an input to every unit is accumulated over contiguous rows (SIMD across units),
summed over the input dimensions in order -- the same order as the numpy reference's
``np.cumsum(diff * diff, axis=0)[-1]``, which makes the distances bit-identical. Unit ``i``
sits at lattice position ``(px[i], py[i])``.

One training step for input x at step t (Kohonen 1995), with f = min(t, T) / T::

    eta(t)   = eta0 + (eta1 - eta0) f          or  eta0 (eta1 / eta0)^f       (linear / exp.)
    sigma(t) = sigma0 + (sigma1 - sigma0) f    or  sigma0 (sigma1 / sigma0)^f
    c        = argmin_i ||x - w_i||^2                                (ties: lowest index)
    h_i      = exp(-||p_i - p_c||^2 / (2 sigma(t)^2))                (gaussian on the lattice)
    w_i     += eta(t) h_i (x - w_i)                                   for every unit i

Two interchangeable backends: numba (one compiled loop over the batch) and the numpy reference
(array operations, one Python iteration per sample). They compute the same expressions in the
same order; only the neighbourhood's ``exp`` comes from different code (libm in numba, numpy's
vectorised ``exp`` in the reference), so prototypes agree to rounding and winners agree
exactly (tests check both).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sopta import FloatArray, IntArray
from sopta.kernels import WINNER_NO_UNITS, WINNER_NOT_FINITE, WINNER_WRONG_LENGTH
from sopta.kernels import nearest_two as two_winners_numba
from sopta.kernels import nearest_unit as winner_numba
from sopta.kernels import nearest_units as winners_numba
from sopta.kernels import smallest as _argmin
from sopta.kernels import squared_distances as _squared_distances
from sopta.kernels import two_smallest as _argmin2

__all__ = [
    "NOT_FINITE",
    "NO_UNITS",
    "WRONG_LENGTH",
    "activations_numba",
    "activations_numpy",
    "fit_numba",
    "fit_numpy",
    "schedule",
    "squared_distances_numpy",
    "topographic_errors_numba",
    "topographic_errors_numpy",
    "two_winners_numba",
    "two_winners_numpy",
    "winner_numba",
    "winner_numpy",
    "winners_numba",
    "winners_numpy",
]

#: what winner_numba returns instead of an index when it cannot answer (the core's codes)
NOT_FINITE = WINNER_NOT_FINITE
WRONG_LENGTH = WINNER_WRONG_LENGTH
NO_UNITS = WINNER_NO_UNITS


@njit(cache=True)
def schedule(v0: float, v1: float, t: int, total: int, exponential: bool) -> float:
    """The annealed value at step t: from v0 at t = 0 to v1 at t >= total."""
    f = min(t, total) / total
    if exponential:
        return v0 * (v1 / v0) ** f
    return v0 + (v1 - v0) * f


# --------------------------------------------------------------------------------------------
# numba backend
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def activations_numba(wt: FloatArray, n: int, x: FloatArray) -> FloatArray:
    """``-||x - w_i||`` for every unit."""
    out = np.empty(n)
    _squared_distances(wt, n, x, out)
    for i in range(n):
        out[i] = -np.sqrt(out[i])
    return out


@njit(cache=True)
def topographic_errors_numba(
    wt: FloatArray, px: FloatArray, py: FloatArray, samples: FloatArray, adjacent_d2: float
) -> int:
    """How many samples have best and second-best units that are not lattice neighbours
    (lattice distance squared above ``adjacent_d2``)."""
    n = wt.shape[1]
    scratch = np.empty(n)
    errors = 0
    for k in range(samples.shape[0]):
        _squared_distances(wt, n, samples[k], scratch)
        s1, s2 = _argmin2(scratch, n)
        dx = px[s1] - px[s2]
        dy = py[s1] - py[s2]
        if dx * dx + dy * dy > adjacent_d2:
            errors += 1
    return errors


@njit(cache=True)
def fit_numba(
    wt: FloatArray,
    px: FloatArray,
    py: FloatArray,
    samples: FloatArray,
    t: int,
    total_steps: int,
    lr0: float,
    lr1: float,
    sigma0: float,
    sigma1: float,
    exponential: bool,
) -> int:
    """Train on every row of ``samples`` in order from step ``t``; return the new step."""
    dim, n = wt.shape
    dist = np.empty(n)
    coef = np.empty(n)
    for k in range(samples.shape[0]):
        x = samples[k]
        lr = schedule(lr0, lr1, t, total_steps, exponential)
        sigma = schedule(sigma0, sigma1, t, total_steps, exponential)
        _squared_distances(wt, n, x, dist)
        c = _argmin(dist, n)
        two_s2 = 2.0 * sigma * sigma
        for i in range(n):
            dx = px[i] - px[c]
            dy = py[i] - py[c]
            coef[i] = lr * np.exp(-(dx * dx + dy * dy) / two_s2)
        for j in range(dim):
            xj = x[j]
            row = wt[j]
            for i in range(n):
                row[i] += coef[i] * (xj - row[i])
        t += 1
    return t


# --------------------------------------------------------------------------------------------
# numpy reference backend
# --------------------------------------------------------------------------------------------
def squared_distances_numpy(wt: FloatArray, x: FloatArray) -> FloatArray:
    """Squared distance of ``x`` to every unit, summed over j in order (``cumsum`` is
    sequential by definition, where ``np.sum`` may sum pairwise)."""
    diff = wt - x[:, None]
    return np.cumsum(diff * diff, axis=0)[-1]


def winner_numpy(wt: FloatArray, x: FloatArray) -> int:
    dist = squared_distances_numpy(wt, x)
    best = int(np.argmin(dist))
    return best if np.isfinite(dist[best]) else NOT_FINITE


def two_winners_numpy(wt: FloatArray, x: FloatArray) -> tuple[int, int]:
    dist = squared_distances_numpy(wt, x)
    s1 = int(np.argmin(dist))
    if not np.isfinite(dist[s1]):
        return -1, -1
    rest = dist.copy()
    rest[s1] = np.inf
    s2 = int(np.argmin(rest))
    if not np.isfinite(rest[s2]):
        s2 = 1 if s1 == 0 else 0
    return s1, s2


def winners_numpy(wt: FloatArray, samples: FloatArray) -> tuple[IntArray, FloatArray]:
    winners = np.empty(len(samples), dtype=np.int64)
    min_d2 = np.empty(len(samples))
    for k, x in enumerate(samples):
        dist = squared_distances_numpy(wt, x)
        winners[k] = int(np.argmin(dist))
        min_d2[k] = dist[winners[k]]
    return winners, min_d2


def activations_numpy(wt: FloatArray, x: FloatArray) -> FloatArray:
    return -np.sqrt(squared_distances_numpy(wt, x))


def topographic_errors_numpy(
    wt: FloatArray, px: FloatArray, py: FloatArray, samples: FloatArray, adjacent_d2: float
) -> int:
    errors = 0
    for x in samples:
        s1, s2 = two_winners_numpy(wt, x)
        dx = px[s1] - px[s2]
        dy = py[s1] - py[s2]
        errors += int(dx * dx + dy * dy > adjacent_d2)
    return errors


def schedule_numpy(v0: float, v1: float, t: int, total: int, exponential: bool) -> float:
    f = min(t, total) / total
    if exponential:
        return float(v0 * (v1 / v0) ** f)
    return float(v0 + (v1 - v0) * f)


def fit_numpy(
    wt: FloatArray,
    px: FloatArray,
    py: FloatArray,
    samples: FloatArray,
    t: int,
    total_steps: int,
    lr0: float,
    lr1: float,
    sigma0: float,
    sigma1: float,
    exponential: bool,
) -> int:
    """Reference implementation of :func:`fit_numba`."""
    for x in samples:
        lr = schedule_numpy(lr0, lr1, t, total_steps, exponential)
        sigma = schedule_numpy(sigma0, sigma1, t, total_steps, exponential)
        c = int(np.argmin(squared_distances_numpy(wt, x)))
        dx = px - px[c]
        dy = py - py[c]
        coef = lr * np.exp(-(dx * dx + dy * dy) / (2.0 * sigma * sigma))
        wt += coef[None, :] * (x[:, None] - wt)
        t += 1
    return t
