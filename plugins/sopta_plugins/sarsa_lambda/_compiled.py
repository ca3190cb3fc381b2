"""SARSA(lambda)'s compiled form (``sopta.compiled.CompiledLearner``): the decisions and updates
of :class:`SarsaLambda` over its own arrays, through the same kernels (``_select``,
``_decide``, ``_update``, ``_clear``).

The exploration stream is the learner's block of uniforms, refilled from its own numpy
``Generator`` inside the compiled code when it runs out (numba draws ``Generator.random``
from the same bit generator, so the stream, and the generator's state afterwards, are those
of the Python learner). State::

    ls = (q_flat, trace_index, trace_value, slot, n_active, params_f, params_i, uniforms,
          uniform_position, rng, state_action)

with ``params_f = (alpha, epsilon, gamma, lambda, trace_cutoff)`` and ``params_i =
(n_actions, accumulating, bootstrap_on_truncation)``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from sopta.compiled import CompiledLearner, NotCompiled

from ._kernels import SparseTraces, _clear, _decide, _select, _update

if TYPE_CHECKING:
    from ._learner import SarsaLambda

__all__ = ["begin", "compiled_learner", "end", "greedy", "step"]

_ALPHA, _EPSILON, _GAMMA, _LAMBDA, _CUTOFF = 0, 1, 2, 3, 4
_N_ACTIONS, _ACCUMULATE, _BOOTSTRAP = 0, 1, 2


@njit(cache=True)
def _position(uniforms, upos, rng):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``SarsaLambda._uniform_position``: the block and position of the next two uniforms,
    refilling the block (in place) when it runs out.

    The Python learner passes ``self._uniforms`` to the kernel before the argument that
    refills it is evaluated, so the decision at a refill reads the first two uniforms of the
    old block (the new block serves from the next decision on, at position 2). This does the
    same, so the streams agree exactly."""
    position = upos[0]
    block = uniforms.shape[0]
    if position + 2 > block:
        old = uniforms[:2].copy()
        uniforms[:] = rng.random(block)
        upos[0] = 2
        return old, 0
    upos[0] = position + 2
    return uniforms, position


@njit(cache=True)
def _discount(gamma, duration):  # type: ignore[no-untyped-def]  # pragma: no cover
    # Python's float ** int is C's pow(double, double): math.pow is the same call
    return 1.0 if gamma == 1.0 else math.pow(gamma, float(duration))


@njit(cache=True)
def begin(ls, s, offered):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``begin_episode``: clear the traces, choose the first option."""
    q_flat, trace_index, _, slot, n_active, pf, pi, uniforms, upos, rng, sa = ls
    _clear(trace_index, slot, n_active[0])
    n_active[0] = 0
    u, position = _position(uniforms, upos, rng)
    action = _select(q_flat, s, pi[_N_ACTIONS], pf[_EPSILON], u, position, offered)
    sa[0] = s
    sa[1] = action
    return action


@njit(cache=True)
def _bootstrapped(ls, reward, duration, s_next, offered):  # type: ignore[no-untyped-def]  # pragma: no cover
    """The SARSA(lambda) update bootstrapped on ``s_next`` with a chosen a': returns a'."""
    q_flat, trace_index, trace_value, slot, n_active, pf, pi, uniforms, upos, rng, sa = ls
    discount = _discount(pf[_GAMMA], duration)
    u, position = _position(uniforms, upos, rng)
    action, n_active[0] = _decide(
        q_flat,
        pi[_N_ACTIONS],
        trace_index,
        trace_value,
        slot,
        n_active[0],
        sa[0],
        sa[1],
        reward,
        discount,
        s_next,
        pf[_ALPHA],
        discount * pf[_LAMBDA],
        pf[_CUTOFF],
        pi[_ACCUMULATE] != 0,
        pf[_EPSILON],
        u,
        position,
        offered,
    )
    return action


@njit(cache=True)
def step(ls, reward, duration, s_next, offered):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``step``: one SMDP decision (choose a', update with the TD error)."""
    action = _bootstrapped(ls, reward, duration, s_next, offered)
    sa = ls[10]
    sa[0] = s_next
    sa[1] = action
    return action


@njit(cache=True)
def end(ls, reward, duration, s_next, offered, terminated):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``end_episode``: the last update (terminal, or bootstrapped on a cut), clear traces."""
    q_flat, trace_index, trace_value, slot, n_active, pf, pi, _, _, _, sa = ls
    n = pi[_N_ACTIONS]
    if not terminated and pi[_BOOTSTRAP] != 0:
        _bootstrapped(ls, reward, duration, s_next, offered)
    else:
        discount = _discount(pf[_GAMMA], duration)
        delta = reward - q_flat[sa[0] * n + sa[1]]
        n_active[0] = _update(
            q_flat,
            trace_index,
            trace_value,
            slot,
            n_active[0],
            sa[0] * n + sa[1],
            delta,
            pf[_ALPHA],
            discount * pf[_LAMBDA],
            pf[_CUTOFF],
            pi[_ACCUMULATE] != 0,
        )
    _clear(trace_index, slot, n_active[0])
    n_active[0] = 0
    sa[0] = -1
    sa[1] = -1


@njit(cache=True)
def greedy(ls, s, offered):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """``greedy``: the offered option of highest value, the lowest index on ties."""
    q_flat = ls[0]
    n = ls[6][_N_ACTIONS]
    best = 0
    best_value = -np.inf
    for a in range(n):
        value = q_flat[s * n + a] if offered[a] else -np.inf
        if a == 0 or value > best_value:
            best = a
            best_value = value
    return best


def compiled_learner(learner: SarsaLambda) -> CompiledLearner | NotCompiled:
    """The compiled form, or why there is none (the dense numpy reference)."""
    traces = learner._traces
    if not isinstance(traces, SparseTraces):
        return NotCompiled("accelerate: false asks for the dense numpy reference")

    def state() -> tuple[Any, ...]:
        learner._apply_schedules()  # what begin_episode does first (the same numbers)
        t = learner._traces
        assert isinstance(t, SparseTraces)
        return (
            t.q_flat,
            t.trace_index,
            t.trace_value,
            t.slot,
            np.array([t.n_active], dtype=np.int64),
            np.array(
                [learner.alpha, learner.epsilon, learner.gamma, learner.lam, learner.trace_cutoff]
            ),
            np.array(
                [
                    learner.n_actions,
                    int(learner.accumulating),
                    int(learner.bootstrap_on_truncation),
                ],
                dtype=np.int64,
            ),
            learner._uniforms,
            np.array([learner._upos], dtype=np.int64),
            learner._rng,
            np.array([learner._state, learner._action], dtype=np.int64),
        )

    def sync(ls: tuple[Any, ...], learned: bool) -> None:
        if not learned:  # greedy decisions change nothing
            return
        t = learner._traces
        assert isinstance(t, SparseTraces)
        t.n_active = int(ls[4][0])
        learner._upos = int(ls[8][0])
        learner._in_episode = False
        learner._state = learner._action = -1
        learner.episodes += 1
        learner._apply_schedules()

    return CompiledLearner(begin=begin, step=step, end=end, greedy=greedy, state=state, sync=sync)
