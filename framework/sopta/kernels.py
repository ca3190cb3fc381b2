"""``sopta.kernels``: compiled winner search for feature-learner plugins.

Numba functions over prototypes stored transposed, ``wt[j, i]`` = component j of unit i (the
inner loop then runs over units in memory order and vectorises), callable from Python and from
a plugin's own ``@njit`` code, so that every feature learner shares one winner search instead
of carrying its own copy:

- :func:`nearest_unit` ``(wt, n, x, scratch) -> int``: the winner among the first ``n`` units,
  or one of the ``WINNER_*`` codes (all negative) when it cannot answer;
- :func:`nearest_two` ``(wt, n, x, scratch) -> (int, int)``: winner and second winner;
- :func:`nearest_units` ``(wt, n, samples, min_d2) -> int64 array``: the winner of every row;
- the building blocks :func:`squared_distances`, :func:`smallest` and :func:`two_smallest`.

``scratch`` is a float64 array of at least ``n`` elements that the call overwrites (allocate it
once per learner: the call then allocates nothing). ``gng`` and ``som`` use these.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._runtime.interfaces import FloatArray, IntArray

__all__ = [
    "WINNER_NOT_FINITE",
    "WINNER_NO_UNITS",
    "WINNER_WRONG_LENGTH",
    "nearest_two",
    "nearest_unit",
    "nearest_units",
    "smallest",
    "squared_distances",
    "two_smallest",
]


@njit(cache=True)
def squared_distances(wt: FloatArray, n: int, x: FloatArray, out: FloatArray) -> None:
    """``out[i] = sum_j (wt[j, i] - x[j])^2`` for i < n, summed over j in order.

    Eight input rows per pass over the units, accumulating in the same order, so that the
    accumulator is loaded and stored once per eight rows instead of once per row.
    """
    dim = wt.shape[0]
    for i in range(n):
        out[i] = 0.0
    j = 0
    while j + 8 <= dim:
        x0, x1, x2, x3 = x[j], x[j + 1], x[j + 2], x[j + 3]
        x4, x5, x6, x7 = x[j + 4], x[j + 5], x[j + 6], x[j + 7]
        r0, r1, r2, r3 = wt[j], wt[j + 1], wt[j + 2], wt[j + 3]
        r4, r5, r6, r7 = wt[j + 4], wt[j + 5], wt[j + 6], wt[j + 7]
        for i in range(n):
            a = out[i]
            d = r0[i] - x0
            a += d * d
            d = r1[i] - x1
            a += d * d
            d = r2[i] - x2
            a += d * d
            d = r3[i] - x3
            a += d * d
            d = r4[i] - x4
            a += d * d
            d = r5[i] - x5
            a += d * d
            d = r6[i] - x6
            a += d * d
            d = r7[i] - x7
            a += d * d
            out[i] = a
        j += 8
    while j < dim:
        xj = x[j]
        row = wt[j]
        for i in range(n):
            d = row[i] - xj
            out[i] += d * d
        j += 1


@njit(cache=True)
def two_smallest(dist: FloatArray, n: int) -> tuple[int, int]:
    """Indices of the smallest and second-smallest of ``dist[:n]`` (first index on ties);
    -1 for the first when the smallest is not finite (NaN or inf input)."""
    s1 = 0
    s2 = -1
    b1 = dist[0]
    b2 = np.inf
    for i in range(1, n):
        v = dist[i]
        if v < b1:
            b2 = b1
            s2 = s1
            b1 = v
            s1 = i
        elif v < b2 or s2 < 0:
            b2 = v
            s2 = i
    if not b1 < np.inf:
        return -1, -1
    return s1, s2


#: what ``nearest_unit`` returns instead of an index when it cannot answer
WINNER_NOT_FINITE = -1
WINNER_WRONG_LENGTH = -2
WINNER_NO_UNITS = -3


@njit(cache=True)
def smallest(dist: FloatArray, n: int) -> int:
    """Index of the smallest of ``dist[:n]`` (first index on ties)."""
    best = 0
    value = dist[0]
    for i in range(1, n):
        if dist[i] < value:
            value = dist[i]
            best = i
    return best


@njit(cache=True)
def nearest_unit(wt: FloatArray, n: int, x: FloatArray, scratch: FloatArray) -> int:
    """Index of the prototype nearest to ``x``; WINNER_WRONG_LENGTH (x is not of length dim),
    WINNER_NO_UNITS or WINNER_NOT_FINITE instead when it cannot answer. The checks are made
    here so that the Python caller, called once per primitive step, stays thin."""
    if x.shape[0] != wt.shape[0]:
        return WINNER_WRONG_LENGTH
    if n < 1:
        return WINNER_NO_UNITS
    squared_distances(wt, n, x, scratch)
    best = smallest(scratch, n)
    if not scratch[best] < np.inf:
        return WINNER_NOT_FINITE
    return best


@njit(cache=True)
def nearest_two(wt: FloatArray, n: int, x: FloatArray, scratch: FloatArray) -> tuple[int, int]:
    """Nearest and second-nearest prototype (-1, -1 when the input is not finite)."""
    squared_distances(wt, n, x, scratch)
    return two_smallest(scratch, n)


@njit(cache=True)
def nearest_units(wt: FloatArray, n: int, samples: FloatArray, min_d2: FloatArray) -> IntArray:
    """Nearest prototype of every row of ``samples``; ``min_d2`` receives its squared distance."""
    out = np.empty(samples.shape[0], dtype=np.int64)
    scratch = np.empty(n)
    for k in range(samples.shape[0]):
        squared_distances(wt, n, samples[k], scratch)
        out[k] = smallest(scratch, n)
        min_d2[k] = scratch[out[k]]
    return out
