"""Checks that a component's compiled form (``sopta.compiled``) agrees with its Python form.

A component that opts into the compiled episode path promises the same numbers as its Python
methods. Each check drives a component's compiled functions directly from Python beside a
twin built the same way and driven through its Python methods, and asserts that every result
is the same, bit for bit: a world's steps, lookaheads, poses and odometry; a feature learner's
winners, activations and prototypes; a learner's decisions and values; a control law's
primitives and lookaheads (its ``start``/``next`` driven here exactly as the runtime drives
it). A component without a compiled form, or whose configuration has none (``NotCompiled``),
is skipped with the reason.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..._runtime.compiled import (
    LOOK,
    STOP,
    V_COLLIDED,
    V_STEPS,
    V_UNIT,
    V_WINNER,
    LawSetting,
    NotCompiled,
)
from ..._runtime.interfaces import BuildContext, FeatureLearner, FloatArray, State, World
from ..._runtime.options import ControlLaw, OptionContext
from ._core import Maker, Skip, expect

__all__ = [
    "compiled_control_law_check",
    "compiled_feature_learner_check",
    "compiled_learner_check",
    "compiled_world_check",
    "drive_compiled_law",
]


def _form(component: Any, *args: Any) -> Any:
    make = getattr(component, "compiled", None)
    if make is None:
        raise Skip(f"{type(component).__name__} has no compiled form (compiled())")
    form = make(*args)
    if isinstance(form, NotCompiled):
        raise Skip(f"{type(component).__name__}: no compiled form here: {form.reason}")
    return form


def _same(a: Any, b: Any) -> bool:
    return bool(np.array_equal(np.asarray(a), np.asarray(b)))


# -- world ------------------------------------------------------------------------------------
def compiled_world_check(make: Maker, *, seed: int, steps: int) -> Callable[[], None]:
    def check() -> None:
        python, compiled = make(BuildContext(seed=seed)), make(BuildContext(seed=seed))
        form = _form(compiled)
        rng = np.random.default_rng([seed, 25])
        actions = rng.integers(0, python.n_actions, size=steps).tolist()
        first = python.reset(np.random.default_rng(seed))
        expect(_same(first, compiled.reset(np.random.default_rng(seed))), "reset differs")
        ws = form.state()
        obs = np.empty(len(first))
        looked = np.empty(len(first))
        pose = np.empty(3)
        for k, action in enumerate(actions):
            other = actions[(k + 1) % len(actions)]
            form.peek(ws, other, looked)
            expect(
                _same(looked, python.peek(other)),
                f"step {k}: the compiled peek({other}) differs from World.peek",
            )
            result = python.step(action)
            reward, terminated, truncated, collided = form.step(ws, action, obs)
            form.pose(ws, pose)
            expect(
                (float(reward), bool(terminated), bool(truncated), bool(collided))
                == (result.reward, result.terminated, result.truncated, result.collided),
                f"step {k} (action {action}): the compiled step gave reward {reward}, "
                f"terminated {terminated}, truncated {truncated}, collided {collided}; "
                f"World.step gave {result.reward}, {result.terminated}, {result.truncated}, "
                f"{result.collided}",
            )
            expect(_same(obs, result.observation), f"step {k}: the observations differ")
            expect(_same(pose, python.pose), f"step {k}: the compiled pose differs")
            if result.terminated or result.truncated:
                form.sync(ws, None)
                expect(
                    _same(compiled.odometry, python.odometry),
                    f"step {k}: the odometry after the episode differs",
                )
                episode_rng = np.random.default_rng([seed, k])
                python.reset(episode_rng)
                compiled.reset(np.random.default_rng([seed, k]))
                ws = form.state()
        form.sync(ws, np.array([0, int(form.mark(ws))]))
        expect(_same(compiled.odometry, python.odometry), "the odometry at the end differs")

    return check


# -- feature learner --------------------------------------------------------------------------
def compiled_feature_learner_check(
    make: Maker, *, samples: FloatArray, seed: int
) -> Callable[[], None]:
    def check() -> None:
        learner = make(BuildContext(seed=seed, observation_size=samples.shape[1]))
        learner.partial_fit(samples)
        form = _form(learner)
        fs = form.state()
        proto = np.empty(samples.shape[1])
        for i, x in enumerate(samples):
            x = np.ascontiguousarray(x, dtype=np.float64)
            winner = learner.winner(x)
            got = int(form.winner(fs, x))
            expect(got == winner, f"sample {i}: the compiled winner {got}, winner() {winner}")
            for unit in {winner, i % learner.n_units}:
                a = float(form.activation(fs, x, unit))
                expect(
                    a == learner.activation(x, unit),
                    f"sample {i}: the compiled activation of unit {unit} is {a!r}, "
                    f"activation() {learner.activation(x, unit)!r}",
                )
                form.prototype(fs, unit, proto)
                expect(
                    _same(proto, learner.prototypes[unit]),
                    f"the compiled prototype of unit {unit} differs",
                )

    return check


# -- learner ----------------------------------------------------------------------------------
def compiled_learner_check(
    make: Maker, *, n_states: int, n_actions: int, seed: int, episodes: int
) -> Callable[[], None]:
    def check() -> None:
        context = BuildContext(seed=seed, n_states=n_states, n_actions=n_actions, n_features=1)
        python, compiled = make(context), make(context)
        form = _form(compiled)
        rng = np.random.default_rng([seed, 25])
        for episode in range(episodes):
            learned = episode % 4 != 3  # every fourth episode greedy
            ls = form.state()
            decisions = int(rng.integers(1, 40))
            mask = np.ones(n_actions, dtype=np.bool_)
            for k in range(decisions + 1):
                s = int(rng.integers(n_states))
                if rng.random() < 0.3 and n_actions > 1:
                    mask = rng.random(n_actions) < 0.6
                    mask[int(rng.integers(n_actions))] = True
                else:
                    mask = np.ones(n_actions, dtype=np.bool_)
                state = State(s, np.zeros(0), mask)
                reward, duration = float(rng.normal()), int(rng.integers(1, 30))
                if not learned:
                    a, b = python.greedy(state), int(form.greedy(ls, s, mask))
                elif k == 0:
                    a, b = python.begin_episode(state), int(form.begin(ls, s, mask))
                elif k < decisions:
                    a = python.step(reward, duration, state)
                    b = int(form.step(ls, reward, duration, s, mask))
                else:
                    terminated = bool(rng.random() < 0.5)
                    python.end_episode(reward, duration, state, terminated=terminated)
                    form.end(ls, reward, duration, s, mask, terminated)
                    a = b = -1
                expect(a == b, f"episode {episode}, decision {k}: Python chose {a}, compiled {b}")
            form.sync(ls, learned)
        for s in range(n_states):
            state = State(s, np.zeros(0), None)
            expect(
                python.greedy(state) == compiled.greedy(state),
                f"after {episodes} episodes the greedy choice in state {s} differs",
            )
        for name in ("q", "episodes", "epsilon", "alpha"):
            if hasattr(python, name):
                expect(
                    _same(getattr(python, name), getattr(compiled, name)),
                    f"after {episodes} episodes the learner's {name} differs",
                )

    return check


# -- control law ------------------------------------------------------------------------------
def drive_compiled_law(form: Any, ctx: OptionContext, action: int) -> None:
    """Run a law's compiled form in ``ctx`` exactly as the compiled episode runs it (a
    ``LOOK`` answered through ``ctx.peek`` and the feature learner's own activation)."""
    features = ctx.features
    n = ctx.world.n_actions
    dim = len(ctx.observation)
    st = form.state()
    view = np.zeros(4, dtype=np.int64)
    rows, act = np.empty((n + 1, dim)), np.empty(n + 1)
    proto, want = np.empty(dim), np.zeros(n, dtype=np.bool_)

    def show() -> None:
        view[V_WINNER], view[V_COLLIDED], view[V_STEPS] = ctx.winner, int(ctx.collided), ctx.steps

    show()
    form.start(st, view, action)
    while True:
        show()
        code = int(form.next(st, view, ctx.observation, rows, act, proto, want, action))
        if code == STOP:
            return
        if code == LOOK:
            unit = int(view[V_UNIT])
            for a in range(n):
                if want[a]:
                    rows[a] = ctx.peek(a)
                    act[a] = features.activation(rows[a], unit)
            act[n] = features.activation(ctx.observation, unit)
            proto[:] = features.prototypes[unit]
            continue
        if not 0 <= code < n:
            raise AssertionError(f"the compiled law asked for primitive {code} (0..{n - 1})")
        if not ctx.step(code):
            return


def compiled_control_law_check(
    fresh: Callable[[], ControlLaw],
    world: Callable[[int], tuple[World, FeatureLearner]],
    *,
    seed: int,
    max_steps: int,
) -> Callable[[], None]:
    def check() -> None:
        law = fresh()
        probe, features = world(max_steps)
        setting = LawSetting(
            n_actions=probe.n_actions,
            inverse=tuple(probe.inverse_action(a) for a in range(probe.n_actions)),
            features=features,
        )
        form = _form(law, setting)
        for action in range(probe.n_actions):
            python_law = fresh()
            runs = []
            for compiled in (False, True):
                w, f = world(max_steps)
                observation = w.reset(np.random.default_rng([seed, action]), random_start=True)
                ctx = OptionContext(w, f, 1.0, observation, record=True)
                for _ in range(5):  # a few options in a row
                    if ctx.done:
                        break
                    ctx.begin_option()
                    if compiled:
                        drive_compiled_law(form, ctx, action)
                    else:
                        python_law.run(ctx, action)
                runs.append(
                    (np.array(ctx.trajectory), ctx.episode_steps, ctx.episode_peeks, ctx.winner)
                )
            (t1, s1, p1, w1), (t2, s2, p2, w2) = runs
            expect(
                s1 == s2 and p1 == p2 and w1 == w2 and _same(t1, t2),
                f"tf/hc option on primitive {action}: the Python law took {s1} steps and {p1} "
                f"peeks to winner {w1}, the compiled form {s2} steps and {p2} peeks to winner "
                f"{w2}" + ("" if _same(t1, t2) else " along another path"),
            )

    return check
