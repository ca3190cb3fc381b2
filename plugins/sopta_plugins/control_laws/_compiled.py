"""The control laws' compiled forms (``sopta.compiled.CompiledLaw``): each law's ``run`` loop
turned inside out, so the runtime takes the primitive steps and the lookaheads for it.

``start(st, view, action)`` begins the law; ``next(st, view, obs, rows, act, proto, want,
action)`` is called before every primitive step and returns the primitive to take,
``STOP``, or ``LOOK`` (the runtime then peeks the primitives in ``want`` into ``rows``, writes
the activations of unit ``view[V_UNIT]`` into ``act`` and its prototype into ``proto``, and
calls again). Each form makes the decisions of its Python law with the same floating-point
expressions: trajectory following (:class:`TrajectoryFollowing`), hill climbing with the
lookahead (:class:`HillClimbing`, ``mode: lookahead``, either form of the activation), and
learned hill climbing on the sensation model (:class:`LearnedHillClimbing`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from sopta import FeatureLearner, SoptaError
from sopta.compiled import (
    LOOK,
    STOP,
    V_COLLIDED,
    V_UNIT,
    V_WINNER,
    CompiledLaw,
    LawSetting,
    NotCompiled,
)

from ._laws import _climb_direction
from ._predictors import _sensation_gains_kernel

if TYPE_CHECKING:
    from ._laws import HillClimbing, TrajectoryFollowing
    from ._learned import LearnedHillClimbing

__all__ = [
    "compiled_hill_climbing",
    "compiled_learned_hill_climbing",
    "compiled_trajectory_following",
    "hc_next",
    "hc_start",
    "lhc_next",
    "lhc_start",
    "tf_next",
    "tf_start",
]


# -- trajectory following ---------------------------------------------------------------------
@njit(cache=True)
def tf_start(st, view, action):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    counters = st[1]
    counters[0] = 0  # steps taken
    counters[1] = view[V_WINNER]  # the winner when the law started


@njit(cache=True)
def tf_next(st, view, obs, rows, act, proto, want, action):  # type: ignore[no-untyped-def]  # pragma: no cover
    """Repeat ``action`` until a new winner, a collision (``stop_on_collision``) or
    ``max_steps``."""
    params, counters = st
    if counters[0] > 0:
        if view[V_WINNER] != counters[1]:
            return STOP
        if params[1] != 0 and view[V_COLLIDED] != 0:
            return STOP
    if counters[0] >= params[0]:
        return STOP
    counters[0] += 1
    return action


def compiled_trajectory_following(law: TrajectoryFollowing, setting: LawSetting) -> CompiledLaw:
    params = np.array([law.max_steps, int(law.stop_on_collision)], dtype=np.int64)
    counters = np.zeros(2, dtype=np.int64)
    return CompiledLaw(start=tf_start, next=tf_next, state=lambda: (params, counters))


# -- hill climbing on the lookahead -----------------------------------------------------------
_MAX_STEPS, _STRICT, _FORBID, _FAST = 0, 1, 2, 3
_MOVES, _PHASE, _EXCLUDED = 0, 1, 2


@njit(cache=True)
def _excluded(forbid, inverse, action):  # type: ignore[no-untyped-def]  # pragma: no cover
    """The option's inverse primitive, never taken nor looked at (-1: none is excluded)."""
    return inverse[action] if forbid != 0 else -1


@njit(cache=True)
def hc_start(st, view, action):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    params, _, counters, inverse = st
    counters[_MOVES] = 0
    counters[_PHASE] = 0  # 0: look next; 1: the lookahead is in
    counters[_EXCLUDED] = _excluded(params[_FORBID], inverse, action)


@njit(cache=True)
def hc_next(st, view, obs, rows, act, proto, want, action):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``HillClimbing.run`` (mode lookahead, target current_winner), one move per LOOK."""
    params, threshold, counters, _ = st
    n = rows.shape[0] - 1
    excluded = counters[_EXCLUDED]
    if counters[_PHASE] == 0:
        if counters[_MOVES] >= params[_MAX_STEPS]:
            return STOP
        counters[_MOVES] += 1
        view[V_UNIT] = view[V_WINNER]
        for a in range(n):
            want[a] = a != excluded
        counters[_PHASE] = 1
        return LOOK
    counters[_PHASE] = 0
    best = 0
    best_gradient = -np.inf
    if params[_FAST] != 0:
        # the prototype fast path of the Python law: rows = [x_0 .. x_n-1, x]
        if excluded >= 0:
            rows[excluded, :] = np.inf
        rows[n, :] = obs
        best, best_gradient = _climb_direction(rows, proto)
    else:
        # g_a = a_j(x_a) - a_j(x) through the feature learner's own activation
        for a in range(n):
            gradient = -np.inf if a == excluded else act[a] - act[n]
            if a == 0 or gradient > best_gradient:
                best = a
                best_gradient = gradient
    if params[_STRICT] != 0:
        if best_gradient < threshold[0]:
            return STOP
    elif best_gradient <= threshold[0]:
        return STOP
    return best


def _inverse_table(setting: LawSetting) -> np.ndarray | None:
    if any(inverse is None for inverse in setting.inverse):
        return None
    return np.array(setting.inverse, dtype=np.int64)


def compiled_hill_climbing(law: HillClimbing, setting: LawSetting) -> CompiledLaw | NotCompiled:
    if law.mode != "lookahead":
        return NotCompiled(f"mode {law.mode!r} (only the lookahead is compiled)")
    if law.target != "current_winner":
        return NotCompiled(f"target {law.target!r} (only current_winner is compiled)")
    fast = type(setting.features).activation is FeatureLearner.activation
    if fast and not law.accelerate:
        return NotCompiled("accelerate: false asks for the numpy reference")
    inverse = _inverse_table(setting)
    if inverse is None:
        if law.forbid_inverse:  # the Python law raises, naming the primitive
            return NotCompiled("forbid_inverse needs every primitive's inverse")
        inverse = np.full(setting.n_actions, -1, dtype=np.int64)
    params = np.array(
        [law.max_steps, int(law._strict), int(law.forbid_inverse), int(fast)], dtype=np.int64
    )
    state = (params, np.array([law._threshold]), np.zeros(3, dtype=np.int64), inverse)
    return CompiledLaw(start=hc_start, next=hc_next, state=lambda: state)


# -- learned hill climbing --------------------------------------------------------------------
_ON_DROP = {"stop": 0, "undo": 1, "retry": 2}
_L_MAX_STEPS, _L_FORBID, _L_ON_DROP = 0, 1, 2
_L_ITERATIONS, _L_PHASE, _L_BEST, _L_EXCLUDED = 0, 1, 2, 3


@njit(cache=True)
def lhc_start(st, view, action):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    params, counters, inverse = st[0], st[2], st[3]
    blocked = st[4]
    blocked[:] = False
    counters[_L_ITERATIONS] = 0
    counters[_L_PHASE] = 0
    counters[_L_EXCLUDED] = _excluded(params[_L_FORBID], inverse, action)


@njit(cache=True)
def _distance(x, w):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    total = 0.0
    for j in range(x.shape[0]):
        d = x[j] - w[j]
        total += d * d
    return np.sqrt(total)


@njit(cache=True)
def lhc_next(st, view, obs, rows, act, proto, want, action):  # type: ignore[no-untyped-def]  # pragma: no cover
    """``LearnedHillClimbing.run`` (predicts sensation, target current_winner): phases 0 (ask
    for the climbed unit's prototype), 1 (predict, move), 2 (after the move), 3 (after a step
    back)."""
    params, threshold, counters, inverse, blocked, matrix, bias, scratch, gains, here = st
    n = gains.shape[0]
    while True:
        phase = counters[_L_PHASE]
        if phase == 0:
            if counters[_L_ITERATIONS] >= params[_L_MAX_STEPS]:
                return STOP
            counters[_L_ITERATIONS] += 1
            view[V_UNIT] = view[V_WINNER]
            want[:] = False
            counters[_L_PHASE] = 1
            return LOOK
        if phase == 1:
            _sensation_gains_kernel(obs, matrix, bias, proto, scratch, gains)
            excluded = counters[_L_EXCLUDED]
            best = 0
            for a in range(n):
                if blocked[a] or a == excluded:
                    gains[a] = -np.inf
                if gains[a] > gains[best]:
                    best = a
            if not gains[best] > threshold[0]:
                return STOP
            here[0] = _distance(obs, proto)
            counters[_L_BEST] = best
            counters[_L_PHASE] = 2
            return best
        best = counters[_L_BEST]
        if phase == 2:
            if view[V_COLLIDED] != 0:
                blocked[best] = True
                counters[_L_PHASE] = 0
                continue
            if _distance(obs, proto) < here[0]:  # the activation rose: go on
                blocked[:] = False
                counters[_L_PHASE] = 0
                continue
            if params[_L_ON_DROP] == 0:  # stop
                return STOP
            back = inverse[best]
            if back < 0:
                return STOP
            counters[_L_PHASE] = 3
            return back
        # phase 3: the step back is taken
        if params[_L_ON_DROP] == 1:  # undo
            return STOP
        blocked[best] = True  # retry: the next-best predicted primitive, from here
        counters[_L_PHASE] = 0


def compiled_learned_hill_climbing(
    law: LearnedHillClimbing, setting: LawSetting
) -> CompiledLaw | NotCompiled:
    predictor = law.predictor
    if predictor.predicts != "sensation":
        return NotCompiled(
            f"predicts {predictor.predicts!r} (only the sensation model is compiled)"
        )
    if not predictor.accelerate:
        return NotCompiled("accelerate: false asks for the numpy reference")
    if law.target != "current_winner":
        return NotCompiled(f"target {law.target!r} (only current_winner is compiled)")
    inverse = _inverse_table(setting)
    if inverse is None:
        if law.forbid_inverse or law.on_drop != "stop":
            return NotCompiled("the law needs every primitive's inverse")
        inverse = np.full(setting.n_actions, -1, dtype=np.int64)
    params = np.array(
        [law.max_steps, int(law.forbid_inverse), _ON_DROP[law.on_drop]], dtype=np.int64
    )
    threshold = np.array([law.tolerance])
    counters = np.zeros(4, dtype=np.int64)
    blocked = np.zeros(setting.n_actions, dtype=np.bool_)
    gains = np.empty(setting.n_actions)
    here = np.zeros(1)

    def state() -> tuple[Any, ...]:
        if not predictor.fitted:  # the Python law's own message
            predictor.gains(np.zeros(0), 0, np.zeros((0, 0)))
        if predictor.n_actions != setting.n_actions:
            _raise_mismatch(predictor.n_actions, setting.n_actions)
        return (
            params,
            threshold,
            counters,
            inverse,
            blocked,
            predictor._matrix32,
            predictor._bias,
            predictor._scratch,
            gains,
            here,
        )

    return CompiledLaw(start=lhc_start, next=lhc_next, state=state)


def _raise_mismatch(fitted: int, world: int) -> None:
    raise SoptaError(
        f"learned_hill_climbing: the predictor was fitted for {fitted} primitives, the world "
        f"has {world}"
    )
