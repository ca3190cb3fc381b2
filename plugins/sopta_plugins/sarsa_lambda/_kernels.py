"""The SARSA(lambda) hot path: one decision = epsilon-greedy choice + TD update + trace decay.

Two interchangeable backends give bit-identical results:

* ``SparseTraces`` (numba): the eligibility traces are kept as a list of active entries (flat
  table index and value) plus a slot map ``slot[s * n_actions + a]`` (-1 when inactive), so each
  update costs O(number of active traces), independent of the table size;
* ``DenseTraces`` (numpy reference): a dense trace table the size of Q, updated with whole-table
  array operations.

Both apply, per decision (Sutton & Barto 1998, Fig. 7.11, with the SMDP discount of Sutton,
Precup & Singh 1999)::

    e(s, a) <- 1                   (replacing)   or   e(s, a) + 1   (accumulating)
    Q       <- Q + (alpha * delta) * e
    e       <- (gamma^k * lambda) * e
    e       <- 0 where e < cutoff  (so traces never decay into subnormal floats)

in this order and with these floating-point operations, so the results agree exactly.

Action choice (both backends): two uniforms ``u_explore, u_pick`` are consumed per decision,
among the ``n`` options the state offers (``State.available``; all of them by default). If
``u_explore < epsilon`` the action is the ``floor(u_pick * n)``-th offered option; otherwise it
is the ``floor(u_pick * n_ties)``-th of the offered options whose value equals their maximum
(ties broken at random, which matters at the start when every value is equal). With every
option offered this is exactly the choice without initiation sets.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

from sopta import FloatArray, IntArray

BoolArray = NDArray[np.bool_]

__all__ = ["DenseTraces", "SparseTraces", "select_numpy"]


@njit(cache=True)
def _select(
    q_flat: FloatArray,
    row: int,
    n_actions: int,
    epsilon: float,
    u: FloatArray,
    upos: int,
    offered: BoolArray,
) -> int:
    """Epsilon-greedy choice among the ``offered`` options of state ``row``, with random
    tie-breaking (see module docstring)."""
    u_explore = u[upos]
    u_pick = u[upos + 1]
    base = row * n_actions
    n_offered = 0
    best = -np.inf
    ties = 0
    for i in range(n_actions):
        if offered[i]:
            n_offered += 1
            value = q_flat[base + i]
            if n_offered == 1 or value > best:
                best = value
                ties = 1
            elif value == best:
                ties += 1
    if u_explore < epsilon:
        pick = int(u_pick * n_offered)
        if pick >= n_offered:
            pick = n_offered - 1
        for i in range(n_actions):
            if offered[i]:
                if pick == 0:
                    return i
                pick -= 1
        return n_actions - 1  # unreachable: at least one option is offered
    pick = int(u_pick * ties)
    if pick >= ties:
        pick = ties - 1
    for i in range(n_actions):
        if offered[i] and q_flat[base + i] == best:
            if pick == 0:
                return i
            pick -= 1
    return n_actions - 1  # unreachable for finite values


@njit(cache=True)
def _update(
    q_flat: FloatArray,
    trace_index: IntArray,
    trace_value: FloatArray,
    slot: IntArray,
    n_active: int,
    sa: int,
    delta: float,
    alpha: float,
    decay: float,
    cutoff: float,
    accumulate: bool,
) -> int:
    """Mark (s, a), apply ``Q += (alpha*delta) e`` over active traces, decay and cut them.

    Returns the new number of active traces; the active list is compacted in place.
    """
    position = slot[sa]
    if position < 0:
        position = n_active
        trace_index[position] = sa
        trace_value[position] = 1.0
        slot[sa] = position
        n_active += 1
    elif accumulate:
        trace_value[position] += 1.0
    else:
        trace_value[position] = 1.0
    step = alpha * delta
    kept = 0
    for i in range(n_active):
        index = trace_index[i]
        value = trace_value[i]
        q_flat[index] += step * value
        value = value * decay
        if value < cutoff or value == 0.0:
            slot[index] = -1
        else:
            trace_index[kept] = index
            trace_value[kept] = value
            slot[index] = kept
            kept += 1
    return kept


@njit(cache=True)
def _decide(
    q_flat: FloatArray,
    n_actions: int,
    trace_index: IntArray,
    trace_value: FloatArray,
    slot: IntArray,
    n_active: int,
    state: int,
    action: int,
    reward: float,
    discount: float,
    next_state: int,
    alpha: float,
    decay: float,
    cutoff: float,
    accumulate: bool,
    epsilon: float,
    u: FloatArray,
    upos: int,
    offered: BoolArray,
) -> tuple[int, int]:
    """One non-terminal SMDP decision: choose a' among the options s' offers, then update with
    ``delta = R + gamma^k Q(s', a') - Q(s, a)``. Returns (a', n_active)."""
    next_action = _select(q_flat, next_state, n_actions, epsilon, u, upos, offered)
    delta = (
        reward
        + discount * q_flat[next_state * n_actions + next_action]
        - q_flat[state * n_actions + action]
    )
    n_active = _update(
        q_flat,
        trace_index,
        trace_value,
        slot,
        n_active,
        state * n_actions + action,
        delta,
        alpha,
        decay,
        cutoff,
        accumulate,
    )
    return next_action, n_active


@njit(cache=True)
def _clear(trace_index: IntArray, slot: IntArray, n_active: int) -> None:
    for i in range(n_active):
        slot[trace_index[i]] = -1


def select_numpy(
    q: FloatArray,
    state: int,
    epsilon: float,
    u: FloatArray,
    upos: int,
    offered: BoolArray | None = None,
) -> int:
    """Numpy reference of the epsilon-greedy choice (same uniforms, same result)."""
    candidates = np.arange(q.shape[1]) if offered is None else np.flatnonzero(offered)
    u_explore = float(u[upos])
    u_pick = float(u[upos + 1])
    if u_explore < epsilon:
        return int(candidates[min(int(u_pick * len(candidates)), len(candidates) - 1)])
    row = q[state, candidates]
    ties = candidates[row == row.max()]
    return int(ties[min(int(u_pick * len(ties)), len(ties) - 1)])


class SparseTraces:
    """Numba backend: active-trace list over a flat view of Q."""

    def __init__(self, q: FloatArray) -> None:
        self.q = q
        self.q_flat = q.reshape(-1)  # a view: updates land in q
        self.n_actions = q.shape[1]
        size = self.q_flat.size
        self.trace_index = np.zeros(size, dtype=np.int64)
        self.trace_value = np.zeros(size, dtype=np.float64)
        self.slot = np.full(size, -1, dtype=np.int64)
        self.n_active = 0

    def __getstate__(self) -> dict[str, object]:
        # a pickled view would come back as a copy, detached from q: rebuild it instead
        state = dict(self.__dict__)
        del state["q_flat"]
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self.q_flat = self.q.reshape(-1)

    def clear(self) -> None:
        _clear(self.trace_index, self.slot, self.n_active)
        self.n_active = 0

    def select(
        self, state: int, epsilon: float, u: FloatArray, upos: int, offered: BoolArray
    ) -> int:
        return int(_select(self.q_flat, state, self.n_actions, epsilon, u, upos, offered))

    def decide(
        self,
        state: int,
        action: int,
        reward: float,
        discount: float,
        next_state: int,
        alpha: float,
        decay: float,
        cutoff: float,
        accumulate: bool,
        epsilon: float,
        u: FloatArray,
        upos: int,
        offered: BoolArray,
    ) -> int:
        next_action, self.n_active = _decide(
            self.q_flat,
            self.n_actions,
            self.trace_index,
            self.trace_value,
            self.slot,
            self.n_active,
            state,
            action,
            reward,
            discount,
            next_state,
            alpha,
            decay,
            cutoff,
            accumulate,
            epsilon,
            u,
            upos,
            offered,
        )
        return int(next_action)

    def final(
        self,
        state: int,
        action: int,
        delta: float,
        alpha: float,
        decay: float,
        cutoff: float,
        accumulate: bool,
    ) -> None:
        self.n_active = _update(
            self.q_flat,
            self.trace_index,
            self.trace_value,
            self.slot,
            self.n_active,
            state * self.n_actions + action,
            delta,
            alpha,
            decay,
            cutoff,
            accumulate,
        )

    def dense(self) -> FloatArray:
        """The traces as a table shaped like Q (for saving and tests)."""
        table = np.zeros(self.q_flat.size)
        active = self.trace_index[: self.n_active]
        table[active] = self.trace_value[: self.n_active]
        return table.reshape(self.q.shape)

    def set_dense(self, table: FloatArray) -> None:
        self.clear()
        flat = table.reshape(-1)
        active = np.flatnonzero(flat)
        n = len(active)
        self.trace_index[:n] = active
        self.trace_value[:n] = flat[active]
        self.slot[active] = np.arange(n)
        self.n_active = n


class DenseTraces:
    """Numpy reference backend: a dense trace table, whole-table array operations."""

    def __init__(self, q: FloatArray) -> None:
        self.q = q
        self.e = np.zeros_like(q)

    @property
    def n_active(self) -> int:
        return int(np.count_nonzero(self.e))

    def clear(self) -> None:
        self.e[...] = 0.0

    def select(
        self, state: int, epsilon: float, u: FloatArray, upos: int, offered: BoolArray
    ) -> int:
        return select_numpy(self.q, state, epsilon, u, upos, offered)

    def decide(
        self,
        state: int,
        action: int,
        reward: float,
        discount: float,
        next_state: int,
        alpha: float,
        decay: float,
        cutoff: float,
        accumulate: bool,
        epsilon: float,
        u: FloatArray,
        upos: int,
        offered: BoolArray,
    ) -> int:
        next_action = select_numpy(self.q, next_state, epsilon, u, upos, offered)
        delta = (
            reward
            + discount * float(self.q[next_state, next_action])
            - float(self.q[state, action])
        )
        self.final(state, action, delta, alpha, decay, cutoff, accumulate)
        return next_action

    def final(
        self,
        state: int,
        action: int,
        delta: float,
        alpha: float,
        decay: float,
        cutoff: float,
        accumulate: bool,
    ) -> None:
        if accumulate:
            self.e[state, action] += 1.0
        else:
            self.e[state, action] = 1.0
        self.q += (alpha * delta) * self.e
        self.e *= decay
        self.e[self.e < cutoff] = 0.0

    def dense(self) -> FloatArray:
        return self.e.copy()

    def set_dense(self, table: FloatArray) -> None:
        self.e[...] = table
