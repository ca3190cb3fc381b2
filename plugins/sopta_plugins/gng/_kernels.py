"""The Growing Neural Gas hot paths: nearest-unit search and the online training loop.

Layout: prototypes are stored as the columns of ``wt`` (shape ``(dim, max_nodes)``), so that
the squared distance of one input to every unit is accumulated row by row over contiguous
memory (SIMD across units). For each unit the sum runs over the input dimensions in order
``j = 0, 1, ..., dim-1``, the same order as the reference's
``np.cumsum(diff * diff, axis=0)[-1]``, so the numba kernels and the pure-numpy reference
give bit-identical distances, winners and prototypes.

Graph: ``age[i, k]`` is the age of the edge between units i and k, or -1 when there is none
(symmetric, -1 on the diagonal and outside the live units ``0 .. n-1``).

Two interchangeable backends:

* numba (``fit_numba``, ``winner_numba``, ...): one compiled loop over the whole batch;
* numpy reference (``fit_numpy``, ``winner_numpy``, ...): the same algorithm written with
  array operations, one Python iteration per sample. Tests check they agree exactly.

One adaptation step for input x (Fritzke 1995, "A Growing Neural Gas Network Learns
Topologies", steps 2-9)::

    s1, s2 = nearest and second-nearest units                (ties: lowest index)
    age(s1, k) += 1                  for every edge (s1, k)
    E(s1)      += ||x - w_s1||^2                              (squared-distance error)
    w_s1       += eps_b (x - w_s1);   w_k += eps_n (x - w_k)  for every neighbour k of s1
    age(s1, s2) = 0                  (edge created if missing)
    remove edges older than max_edge_age; remove units left without edges
    every lambda steps, while n < max_nodes:
        q = argmax E;  f = argmax_{k neighbour of q} E(k)
        w_r = (w_q + w_f) / 2;  edges q-r, r-f replace q-f
        E(q) *= alpha;  E(f) *= alpha;  E(r) = E(q)
    E *= d                           for every unit

The first two samples seen become the first two units, joined by an edge (Fritzke starts
from two units "at random positions"; taking the first inputs keeps the result independent of
batch boundaries and needs no random numbers). A unit is removed by moving the last unit into
its index, so indices are stable except for that one unit; growth appends at index ``n``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sopta import FloatArray, IntArray
from sopta.kernels import WINNER_NO_UNITS, WINNER_NOT_FINITE, WINNER_WRONG_LENGTH
from sopta.kernels import nearest_two as two_winners_numba
from sopta.kernels import nearest_unit as winner_numba
from sopta.kernels import nearest_units as winners_numba
from sopta.kernels import squared_distances as _squared_distances
from sopta.kernels import two_smallest as _argmin2

__all__ = [
    "activations_numba",
    "activations_numpy",
    "fit_numba",
    "fit_numpy",
    "squared_distances_numpy",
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

# counters[0] = live units n, counters[1] = adaptation steps (for the insertion interval)
N_UNITS = 0
STEPS = 1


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
def _remove_unit(wt: FloatArray, error: FloatArray, age: IntArray, k: int, n: int) -> None:
    """Remove unit k of n by moving unit n-1 into index k, then clearing index n-1."""
    last = n - 1
    if k != last:
        for j in range(wt.shape[0]):
            wt[j, k] = wt[j, last]
        error[k] = error[last]
        for i in range(n):
            age[k, i] = age[last, i]
            age[i, k] = age[i, last]
        age[k, k] = -1
    for i in range(n):
        age[last, i] = -1
        age[i, last] = -1
    for j in range(wt.shape[0]):
        wt[j, last] = 0.0
    error[last] = 0.0


@njit(cache=True)
def fit_numba(
    wt: FloatArray,
    error: FloatArray,
    age: IntArray,
    counters: IntArray,
    samples: FloatArray,
    eps_b: float,
    eps_n: float,
    max_edge_age: int,
    insertion_interval: int,
    alpha: float,
    d: float,
    max_nodes: int,
) -> None:
    """Train on every row of ``samples`` in order, updating the state arrays in place."""
    dim = wt.shape[0]
    dist = np.empty(max_nodes)
    neighbours = np.empty(max_nodes, dtype=np.int64)
    for k in range(samples.shape[0]):
        x = samples[k]
        n = counters[N_UNITS]
        if n < 2:  # the first two samples are the first two units
            for j in range(dim):
                wt[j, n] = x[j]
            error[n] = 0.0
            if n == 1:
                age[0, 1] = 0
                age[1, 0] = 0
            counters[N_UNITS] = n + 1
            continue
        _squared_distances(wt, n, x, dist)
        s1, s2 = _argmin2(dist, n)
        # age the winner's edges and collect its neighbours (before the s1-s2 edge is made)
        n_nb = 0
        for i in range(n):
            if age[s1, i] >= 0:
                age[s1, i] += 1
                age[i, s1] = age[s1, i]
                neighbours[n_nb] = i
                n_nb += 1
        error[s1] += dist[s1]
        for j in range(dim):
            xj = x[j]
            wt[j, s1] += eps_b * (xj - wt[j, s1])
            for m in range(n_nb):
                i = neighbours[m]
                wt[j, i] += eps_n * (xj - wt[j, i])
        age[s1, s2] = 0
        age[s2, s1] = 0
        # drop the winner's old edges; neighbours (ascending) left without edges die
        n_dead = 0
        for m in range(n_nb):
            i = neighbours[m]
            if age[s1, i] > max_edge_age:
                age[s1, i] = -1
                age[i, s1] = -1
                isolated = True
                for q in range(n):
                    if age[i, q] >= 0:
                        isolated = False
                        break
                if isolated:
                    neighbours[n_dead] = i  # reuse the buffer: m >= n_dead always
                    n_dead += 1
        for m in range(n_dead - 1, -1, -1):  # highest index first keeps lower indices valid
            _remove_unit(wt, error, age, neighbours[m], n)
            n -= 1
        counters[STEPS] += 1
        if counters[STEPS] % insertion_interval == 0 and n < max_nodes:
            q = 0
            for i in range(1, n):
                if error[i] > error[q]:
                    q = i
            f = -1
            for i in range(n):
                if age[q, i] >= 0 and (f < 0 or error[i] > error[f]):
                    f = i
            if f >= 0:
                r = n
                for j in range(dim):
                    wt[j, r] = 0.5 * (wt[j, q] + wt[j, f])
                age[q, f] = -1
                age[f, q] = -1
                age[q, r] = 0
                age[r, q] = 0
                age[f, r] = 0
                age[r, f] = 0
                error[q] *= alpha
                error[f] *= alpha
                error[r] = error[q]
                n += 1
        for i in range(n):
            error[i] *= d
        counters[N_UNITS] = n


# --------------------------------------------------------------------------------------------
# numpy reference backend
# --------------------------------------------------------------------------------------------
def squared_distances_numpy(wt: FloatArray, n: int, x: FloatArray) -> FloatArray:
    """Squared distance of ``x`` to each of the first n units, summed over j in order.

    ``cumsum`` is sequential by definition (``np.sum`` may switch to pairwise summation for
    some shapes), which is what makes this bit-identical to the numba kernel.
    """
    diff = wt[:, :n] - x[:, None]
    return np.cumsum(diff * diff, axis=0)[-1]


def winner_numpy(wt: FloatArray, n: int, x: FloatArray) -> int:
    dist = squared_distances_numpy(wt, n, x)
    best = int(np.argmin(dist))
    return best if np.isfinite(dist[best]) else -1


def two_winners_numpy(wt: FloatArray, n: int, x: FloatArray) -> tuple[int, int]:
    dist = squared_distances_numpy(wt, n, x)
    s1 = int(np.argmin(dist))
    if not np.isfinite(dist[s1]):
        return -1, -1
    if n < 2:
        return s1, -1
    rest = dist.copy()
    rest[s1] = np.inf
    s2 = int(np.argmin(rest))
    if not np.isfinite(rest[s2]):  # the only other distances are inf: first other index
        s2 = 1 if s1 == 0 else 0
    return s1, s2


def winners_numpy(wt: FloatArray, n: int, samples: FloatArray) -> tuple[IntArray, FloatArray]:
    """Winners and the winners' squared distances of every row of ``samples``."""
    winners = np.empty(len(samples), dtype=np.int64)
    min_d2 = np.empty(len(samples))
    for k, x in enumerate(samples):
        dist = squared_distances_numpy(wt, n, x)
        winners[k] = int(np.argmin(dist))
        min_d2[k] = dist[winners[k]]
    return winners, min_d2


def activations_numpy(wt: FloatArray, n: int, x: FloatArray) -> FloatArray:
    return -np.sqrt(squared_distances_numpy(wt, n, x))


def _remove_unit_numpy(wt: FloatArray, error: FloatArray, age: IntArray, k: int, n: int) -> None:
    last = n - 1
    if k != last:
        wt[:, k] = wt[:, last]
        error[k] = error[last]
        age[k, :n] = age[last, :n]
        age[:n, k] = age[:n, last]
        age[k, k] = -1
    age[last, :n] = -1
    age[:n, last] = -1
    wt[:, last] = 0.0
    error[last] = 0.0


def fit_numpy(
    wt: FloatArray,
    error: FloatArray,
    age: IntArray,
    counters: IntArray,
    samples: FloatArray,
    eps_b: float,
    eps_n: float,
    max_edge_age: int,
    insertion_interval: int,
    alpha: float,
    d: float,
    max_nodes: int,
) -> None:
    """Reference implementation of :func:`fit_numba` (same state arrays, same results)."""
    for x in samples:
        n = int(counters[N_UNITS])
        if n < 2:
            wt[:, n] = x
            error[n] = 0.0
            if n == 1:
                age[0, 1] = age[1, 0] = 0
            counters[N_UNITS] = n + 1
            continue
        dist = squared_distances_numpy(wt, n, x)
        s1, s2 = two_winners_numpy(wt, n, x)
        neighbours = np.flatnonzero(age[s1, :n] >= 0)
        age[s1, neighbours] += 1
        age[neighbours, s1] = age[s1, neighbours]
        error[s1] += dist[s1]
        wt[:, s1] += eps_b * (x - wt[:, s1])
        wt[:, neighbours] += eps_n * (x[:, None] - wt[:, neighbours])
        age[s1, s2] = age[s2, s1] = 0
        old = neighbours[age[s1, neighbours] > max_edge_age]
        age[s1, old] = -1
        age[old, s1] = -1
        dead = [int(i) for i in old if not np.any(age[i, :n] >= 0)]
        for i in sorted(dead, reverse=True):
            _remove_unit_numpy(wt, error, age, i, n)
            n -= 1
        counters[STEPS] += 1
        if counters[STEPS] % insertion_interval == 0 and n < max_nodes:
            q = int(np.argmax(error[:n]))
            q_neighbours = np.flatnonzero(age[q, :n] >= 0)
            if len(q_neighbours):
                f = int(q_neighbours[np.argmax(error[q_neighbours])])
                r = n
                wt[:, r] = 0.5 * (wt[:, q] + wt[:, f])
                age[q, f] = age[f, q] = -1
                age[q, r] = age[r, q] = 0
                age[f, r] = age[r, f] = 0
                error[q] *= alpha
                error[f] *= alpha
                error[r] = error[q]
                n += 1
        error[:n] *= d
        counters[N_UNITS] = n
