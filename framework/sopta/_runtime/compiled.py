"""The compiled episode path: a whole episode of :func:`sopta.run_episode` in one numba call.

The Python loop of ``run_episode`` is the reference: per primitive step it builds a ``Step``,
asks the feature learner for the winner, and per decision a ``State``, an initiation mask and
a learner call, all through the interpreter. When every component of an agent gives a compiled
form of its per-step work, the runtime composes those forms into one compiled episode instead,
which does the same floating-point operations in the same order and draws the same random
numbers from the same generators, so both paths give the same numbers, bit for bit
(tests/test_compiled.py holds it for every built-in condition).

The protocol (each role's functions are ``@njit`` functions at module level, so numba can cache
them and the composed episode):

* a world's ``compiled()`` returns :class:`CompiledWorld`: ``step(ws, action, obs) -> (reward,
  terminated, truncated, collided)`` (the task's step, the sensation written into ``obs``),
  ``peek(ws, action, obs)`` (the lookahead) and ``pose(ws, out)`` (the simulator's pose, a
  diagnostic for the causal map only);
* a feature learner's returns :class:`CompiledFeatures`: ``winner(fs, x) -> int`` (negative:
  it cannot answer; the Python form then raises its own error), ``activation(fs, x, unit) ->
  float`` and ``prototype(fs, unit, out)``;
* a learner's returns :class:`CompiledLearner`: ``begin(ls, s, offered) -> a``, ``step(ls, R, k,
  s', offered) -> a'``, ``end(ls, R, k, s', offered, terminated)``, ``greedy(ls, s, offered) -> a``;
* a control law's ``compiled(setting)`` returns :class:`CompiledLaw`: ``start(st, view, action)``
  and ``next(st, view, obs, rows, act, proto, want, action) -> code``, the law's loop turned
  inside out: the code is a primitive to take (``>= 0``), :data:`STOP`, or :data:`LOOK` (the
  law has set ``view[V_UNIT]`` and ``want``; the runtime peeks every wanted primitive ``a``
  into ``rows[a]`` (counted like ``ctx.peek``), writes the activation of unit ``view[V_UNIT]``
  there into ``act[a]``, the activation at the current sensation into ``act[n_actions]`` and
  the unit's prototype into ``proto``, then asks again).

Each record carries ``state()``, which gathers the arrays its functions work on at the start
of every episode (after ``World.reset``), and ``sync(state)``, which writes back what the
Python object keeps as plain attributes at its end. A component that cannot compile its
current configuration (sensor noise drawn by numpy, a numpy reference backend, ...) returns
:class:`NotCompiled` with the reason, and the agent runs through the Python loop.

The runtime chooses the compiled path when every component has a compiled form, the
initiation rules are the built-in ones, there is no place model and the features are not
trained during the task; ``Agent.compiled = "off"`` (the experiment key ``compiled: off``, or
the environment variable ``SOPTA_COMPILED=off``) forces the Python loop. :func:`episode_path`
says which path an agent takes and why.

The composed episode is generated as a small Python module (imports of the roles' functions
and one episode function) in ``$SOPTA_CACHE_DIR`` (default ``~/.cache/sopta``), named by the
hash of its source and of the source files of the functions it imports, and compiled with
``cache=True``: the first process on a machine pays the compile time, later ones load it.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from .._base.errors import SoptaError
from .causal_map import OptionTransitions
from .interfaces import FeatureLearner, FloatArray
from .options import (
    ControlLawOption,
    PrimitiveOption,
    RepeatLimit,
    SelfLoopBlocker,
)
from .places import ViewEpisode

if TYPE_CHECKING:
    from numpy.typing import NDArray

#: the runtime's Agent (sopta.Agent; not imported: the agent loop imports this module)
Agent = Any

__all__ = [
    "LOOK",
    "STOP",
    "V_COLLIDED",
    "V_STEPS",
    "V_UNIT",
    "V_WINNER",
    "CompiledFeatures",
    "CompiledLaw",
    "CompiledLearner",
    "CompiledWorld",
    "LawSetting",
    "NotCompiled",
    "compiled_episode",
    "episode_path",
    "transitions_of",
]

#: a law's ``next`` code: the law has terminated
STOP = -1
#: a law's ``next`` code: peek the wanted primitives, then ask again (see the module docstring)
LOOK = -2

#: indices of the int64 ``view`` array a law reads: the current winner, whether the last step
#: collided, the option's primitive steps so far; and the unit a LOOK asks about (the law sets it)
V_WINNER, V_COLLIDED, V_STEPS, V_UNIT = 0, 1, 2, 3
_VIEW_SIZE = 4

#: the longest episode the compiled path takes (its per-decision records are allocated for
#: the world's step cap: 80 bytes a step)
_MAX_RECORDED_STEPS = 1_000_000

#: bump when the generated episode changes in a way the hashed sources do not show
_TEMPLATE_VERSION = 1


@dataclass(frozen=True)
class NotCompiled:
    """A component has no compiled form for its current configuration; ``reason`` says why."""

    reason: str


@dataclass(frozen=True)
class CompiledWorld:
    """A world's task step, lookahead and pose as numba functions over ``state()``'s arrays.

    ``max_steps`` bounds an episode's primitive steps (its step cap): the runtime sizes the
    per-decision records by it. ``mark(ws) -> int`` says where the world's odometry log stands;
    the runtime notes it at the episode's start and after every option, and ``sync(ws, marks)``
    returns ``World.odometry`` at those marks, ``(decisions + 1, 3)``, read as the Python loop
    reads it (``marks`` None: nothing is read, the log is only handed on).
    """

    step: Any
    peek: Any
    pose: Any
    mark: Any
    state: Callable[[], tuple[Any, ...]]
    sync: Callable[[tuple[Any, ...], Any], Any]
    max_steps: int


@dataclass(frozen=True)
class CompiledFeatures:
    """A feature learner's winner, activation and prototype queries as numba functions."""

    winner: Any
    activation: Any
    prototype: Any
    state: Callable[[], tuple[Any, ...]]


@dataclass(frozen=True)
class CompiledLearner:
    """A learner's decisions and updates as numba functions; ``sync(state, learned)`` writes
    back the Python object's counters after an episode (``learned``: a training episode)."""

    begin: Any
    step: Any
    end: Any
    greedy: Any
    state: Callable[[], tuple[Any, ...]]
    sync: Callable[[tuple[Any, ...], bool], None]


@dataclass(frozen=True)
class CompiledLaw:
    """A control law's ``run`` as a resumable ``start``/``next`` pair (module docstring)."""

    start: Any
    next: Any
    state: Callable[[], tuple[Any, ...]]


@dataclass(frozen=True)
class LawSetting:
    """What a control law's compiled form may know when it is made: the world's primitives,
    the primitive that undoes each (None where there is none) and the feature learner (whose
    class decides, e.g., which form of the activation the Python law uses)."""

    n_actions: int
    inverse: tuple[int | None, ...]
    features: FeatureLearner


# -- choosing the path ------------------------------------------------------------------------
@dataclass
class _Plan:
    """An agent's compiled episode: the kernel, the component forms and the buffers."""

    kernel: Any
    world: CompiledWorld
    features: CompiledFeatures
    learner: CompiledLearner
    laws: list[list[CompiledLaw]]  # [law k][option]
    option_action: Any
    blocker: bool
    limit: int
    n_states: int
    buffers: dict[str, Any] = field(default_factory=dict)
    compile_s: float = 0.0


#: each agent's plan (made on its first episode), by id, with a weak reference to the agent
#: (kept out of the agent itself: a copy of an agent must make its own plan, since a plan's
#: forms read the components it was made from)
_PLANS: dict[int, tuple[weakref.ref[Any], _Plan | NotCompiled]] = {}


def _off(agent: Agent) -> str | None:
    setting = getattr(agent, "compiled", "auto")
    if setting not in ("auto", "off"):
        raise SoptaError(f"Agent.compiled must be 'auto' or 'off', got {setting!r}")
    if setting == "off":
        return "forced off (compiled: off)"
    if os.environ.get("SOPTA_COMPILED", "auto").lower() == "off":
        return "forced off (SOPTA_COMPILED=off)"
    return None


def _form(component: Any, what: str, *args: Any) -> Any:
    make = getattr(component, "compiled", None)
    if make is None:
        return NotCompiled(f"{what} {type(component).__name__} has no compiled form")
    form = make(*args)
    if isinstance(form, NotCompiled):
        return NotCompiled(f"{what} {type(component).__name__}: {form.reason}")
    return form


def _plan(agent: Agent) -> _Plan | NotCompiled:
    off = _off(agent)
    if off is not None:
        return NotCompiled(off)
    key = id(agent)
    cached = _PLANS.get(key)
    if cached is not None and cached[0]() is agent:
        return cached[1]
    plan = _make_plan(agent)
    _PLANS[key] = (weakref.ref(agent), plan)
    weakref.finalize(agent, _PLANS.pop, key, None)
    return plan


def _make_plan(agent: Agent) -> _Plan | NotCompiled:
    if agent.places is not None:
        return NotCompiled("a place model (agent.places) runs in Python")
    if agent.train_features:
        return NotCompiled("the features train during the task (train_features_during_task)")
    rules = agent.initiation
    kinds = [type(rule) for rule in rules]
    if any(k not in (SelfLoopBlocker, RepeatLimit) for k in kinds) or len(set(kinds)) < len(kinds):
        return NotCompiled("an initiation rule other than one SelfLoopBlocker and one RepeatLimit")
    options = agent.options
    if not options:
        return NotCompiled("no options")
    world = _form(agent.world, "world")
    if isinstance(world, NotCompiled):
        return world
    if world.max_steps > _MAX_RECORDED_STEPS:
        return NotCompiled(
            f"episodes of up to {world.max_steps} steps (the compiled path records at most "
            f"{_MAX_RECORDED_STEPS} decisions per episode)"
        )
    features = _form(agent.features, "feature learner")
    if isinstance(features, NotCompiled):
        return features
    if getattr(agent.learner, "needs_features", True):
        return NotCompiled("the learner needs the activations (State.features)")
    learner = _form(agent.learner, "learner")
    if isinstance(learner, NotCompiled):
        return learner
    laws: list[list[CompiledLaw]] = []
    if all(type(o) is PrimitiveOption for o in options):
        actions = [o.action for o in options]  # type: ignore[attr-defined]
    elif all(type(o) is ControlLawOption for o in options):
        law_options: list[ControlLawOption] = options  # type: ignore[assignment]
        n_laws = len(law_options[0].laws)
        if any(len(o.laws) != n_laws for o in law_options) or any(
            [type(a) for a in o.laws] != [type(a) for a in law_options[0].laws] for o in law_options
        ):
            return NotCompiled("the options do not all run the same control laws")
        world_ = agent.world
        setting = LawSetting(
            n_actions=world_.n_actions,
            inverse=tuple(world_.inverse_action(a) for a in range(world_.n_actions)),
            features=agent.features,
        )
        for k in range(n_laws):
            forms = []
            for option in law_options:
                form = _form(option.laws[k], "control law", setting)
                if isinstance(form, NotCompiled):
                    return form
                forms.append(form)
            laws.append(forms)
        actions = [o.action for o in law_options]
    else:
        return NotCompiled("an option other than PrimitiveOption and ControlLawOption")
    blocker = any(isinstance(r, SelfLoopBlocker) for r in rules)
    limit_rule = next((r for r in rules if isinstance(r, RepeatLimit)), None)
    start = time.perf_counter()
    kernel = _kernel(world, features, learner, [forms[0] for forms in laws])
    return _Plan(
        kernel=kernel,
        world=world,
        features=features,
        learner=learner,
        laws=laws,
        option_action=np.array(actions, dtype=np.int64),
        blocker=blocker,
        limit=limit_rule.limit if limit_rule is not None else 0,
        n_states=len(limit_rule._counts) if limit_rule is not None else 1,
        compile_s=time.perf_counter() - start,
    )


def episode_path(agent: Agent) -> dict[str, Any]:
    """Which path :func:`sopta.run_episode` takes for ``agent``'s training episodes:
    ``{"path": "compiled" | "interpreted", "reason": why not compiled or None}``."""
    plan = _plan(agent)
    if isinstance(plan, NotCompiled):
        return {"path": "interpreted", "reason": plan.reason}
    if agent.memory is not None:
        return {"path": "interpreted", "reason": _MEMORY_IN_PYTHON}
    return {"path": "compiled", "reason": None}


#: why a training episode that records the arrival memory takes the Python loop
_MEMORY_IN_PYTHON = (
    "the arrival memory (agent.memory: where, in odometry and view, options ended, for sopta "
    "plan) is recorded in Python; the greedy episodes run compiled"
)


# -- the generated episode --------------------------------------------------------------------
def _ref(function: Any) -> tuple[str, str]:
    """(module, name) of a module-level numba function, checked."""
    py = getattr(function, "py_func", None)
    if py is None:
        raise SoptaError(f"a compiled form's function {function!r} is not an @njit function")
    module, name = py.__module__, py.__qualname__
    if getattr(sys.modules.get(module), name, None) is not function:
        raise SoptaError(
            f"a compiled form's function {module}.{name} must be defined at its module's top "
            "level (the composed episode imports it by name)"
        )
    return module, name


def _cache_dir() -> Path:
    root = os.environ.get("SOPTA_CACHE_DIR")
    base = Path(root) if root else Path.home() / ".cache" / "sopta"
    return base / "compiled"


_KERNELS: dict[str, Any] = {}


def _kernel(
    world: CompiledWorld,
    features: CompiledFeatures,
    learner: CompiledLearner,
    laws: list[CompiledLaw],
) -> Any:
    roles: list[tuple[str, Any]] = [
        ("world_step", world.step),
        ("world_peek", world.peek),
        ("world_pose", world.pose),
        ("world_mark", world.mark),
        ("feat_winner", features.winner),
        ("feat_activation", features.activation),
        ("feat_prototype", features.prototype),
        ("learn_begin", learner.begin),
        ("learn_step", learner.step),
        ("learn_end", learner.end),
        ("learn_greedy", learner.greedy),
    ]
    for k, law in enumerate(laws):
        roles += [(f"law{k}_start", law.start), (f"law{k}_next", law.next)]
    refs = [(alias, *_ref(fn)) for alias, fn in roles]
    source = _episode_source(refs, len(laws))
    digest = hashlib.sha256(source.encode())
    for imported in sorted({m for _, m, _ in refs}):
        file = getattr(sys.modules[imported], "__file__", None)
        if file:
            digest.update(Path(file).read_bytes())
    key = digest.hexdigest()[:20]
    if key in _KERNELS:
        return _KERNELS[key]
    directory = _cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:  # no writable home: the cache goes to the temporary directory
        directory = Path(tempfile.gettempdir()) / "sopta-compiled"
        directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"episode_{key}.py"
    if not path.is_file() or path.read_text() != source:
        # atomic: processes that compile the same episode at once write the same text
        fd, tmp = tempfile.mkstemp(dir=directory, suffix=".tmp")
        with os.fdopen(fd, "w") as handle:
            handle.write(source)
        os.replace(tmp, path)
    name = f"sopta_compiled_episode_{key}"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module: ModuleType = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    _KERNELS[key] = module.episode
    return module.episode


def _episode_source(refs: list[tuple[str, str, str]], n_laws: int) -> str:
    imports = "\n".join(f"from {m} import {n} as {alias}" for alias, m, n in refs)
    law_args = "".join(f", laws{k}" for k in range(n_laws))
    if n_laws == 0:
        execute = """
        if _step(ws, fs, option_action[action], obs, view, si, sf):
            pass"""
    else:
        parts = []
        for k in range(n_laws):
            parts.append(
                f"""
        if si[S_DONE] == 0:
            st = laws{k}[action]
            law{k}_start(st, view, primitive)
            while True:
                code = law{k}_next(st, view, obs, rows, act, proto, want, primitive)
                if code == STOP:
                    break
                if code == LOOK:
                    _look(ws, fs, view, obs, rows, act, proto, want, si)
                    continue
                if code < 0 or code >= n_primitives:
                    si[S_ERROR] = 3
                    si[S_ERROR_AT] = code
                    return
                if _step(ws, fs, code, obs, view, si, sf):
                    break
                if si[S_ERROR] != 0:
                    return"""
            )
        execute = "\n        primitive = option_action[action]" + "".join(parts)
    # the snippets above are written one level deeper than _execute's body
    execute = "\n".join(
        line[4:] if line.startswith("    ") else line for line in execute.split("\n")
    )
    return f'''"""Generated by sopta._runtime.compiled (template {_TEMPLATE_VERSION}): one episode
of sopta.run_episode composed from the components' compiled forms. Do not edit."""
import math
import numpy as np
from numba import njit
{imports}

STOP = {STOP}
LOOK = {LOOK}
V_WINNER, V_COLLIDED, V_STEPS, V_UNIT = {V_WINNER}, {V_COLLIDED}, {V_STEPS}, {V_UNIT}
# si: episode counters; sf: the option's reward and discount, the episode's return, gamma
S_STEPS, S_COLLISIONS, S_TERMINATED, S_TRUNCATED, S_DONE, S_PEEKS, S_ERROR, S_ERROR_AT = (
    0, 1, 2, 3, 4, 5, 6, 7
)
S_DECISIONS = 8
F_REWARD, F_DISCOUNT, F_RETURN, F_GAMMA = 0, 1, 2, 3


@njit(cache=True)
def _step(ws, fs, action, obs, view, si, sf):
    """OptionContext.step: one primitive, the new winner, the option's discounted reward and
    the episode's totals; returns whether the episode ended."""
    reward, terminated, truncated, collided = world_step(ws, action, obs)
    winner = feat_winner(fs, obs)
    if winner < 0:
        si[S_ERROR] = 1
        si[S_ERROR_AT] = winner
        si[S_DONE] = 1
        return True
    view[V_WINNER] = winner
    sf[F_REWARD] += sf[F_DISCOUNT] * reward
    sf[F_DISCOUNT] *= sf[F_GAMMA]
    view[V_STEPS] += 1
    si[S_STEPS] += 1
    sf[F_RETURN] += reward
    view[V_COLLIDED] = 1 if collided else 0
    if collided:
        si[S_COLLISIONS] += 1
    si[S_TERMINATED] = 1 if terminated else 0
    si[S_TRUNCATED] = 1 if truncated else 0
    if terminated or truncated:
        si[S_DONE] = 1
        return True
    return False


@njit(cache=True)
def _look(ws, fs, view, obs, rows, act, proto, want, si):
    """A law's LOOK: the wanted lookaheads (counted), the activations of unit view[V_UNIT]
    there and here, and the unit's prototype."""
    unit = view[V_UNIT]
    n = rows.shape[0] - 1
    for a in range(n):
        if want[a]:
            world_peek(ws, a, rows[a])
            si[S_PEEKS] += 1
            act[a] = feat_activation(fs, rows[a], unit)
    act[n] = feat_activation(fs, obs, unit)
    feat_prototype(fs, unit, proto)


@njit(cache=True)
def _offered(here, offered, blocker, blocked, loop_state, limit, counts):
    """Agent.offered with SelfLoopBlocker and RepeatLimit: the options every rule offers
    (all of them when a rule offers none or together they offer none)."""
    n = offered.shape[0]
    for o in range(n):
        offered[o] = True
    masked = False
    if blocker and here == loop_state[0]:
        every = True
        for o in range(n):
            if not blocked[o]:
                every = False
        if not every:
            masked = True
            for o in range(n):
                offered[o] = not blocked[o]
    if limit > 0 and 0 <= here < counts.shape[0]:
        below = 0
        for o in range(n):
            if counts[here, o] < limit:
                below += 1
        if 0 < below < n:
            masked = True
            for o in range(n):
                offered[o] = offered[o] and counts[here, o] < limit
    if masked:
        some = False
        for o in range(n):
            if offered[o]:
                some = True
        if not some:
            for o in range(n):
                offered[o] = True


@njit(cache=True)
def _update_rules(before, option, here, blocker, blocked, loop_state, limit, counts):
    if blocker:
        if here != before:
            loop_state[0] = -1
            blocked[:] = False
        else:
            if loop_state[0] != here:
                blocked[:] = False
                loop_state[0] = here
            blocked[option] = True
    if limit > 0 and 0 <= before < counts.shape[0]:
        counts[before, option] += 1


@njit(cache=True)
def _execute(ws, fs, action, option_action, n_primitives, obs, rows, act, proto, want, view,
             si, sf{law_args}):
    view[V_STEPS] = 0
    sf[F_REWARD] = 0.0
    sf[F_DISCOUNT] = 1.0{execute}


@njit(cache=True)
def episode(ws, fs, ls, option_action, gamma, learn, blocker, limit, blocked, loop_state,
            counts, offered, record, o_option, o_end, o_steps, o_return, o_pose, o_winner,
            o_optsteps, o_marks, obs, rows, act, proto, want, view, si, sf{law_args}):
    """One episode from the sensation in obs (the world was reset in Python)."""
    n_primitives = rows.shape[0] - 1
    sf[F_GAMMA] = gamma
    winner = feat_winner(fs, obs)
    if winner < 0:
        si[S_ERROR] = 1
        si[S_ERROR_AT] = winner
        return
    view[V_WINNER] = winner
    view[V_COLLIDED] = 0
    here = winner
    blocked[:] = False
    loop_state[0] = -1
    if limit > 0:
        counts[:, :] = 0
    o_winner[0] = winner
    o_marks[0] = world_mark(ws)
    _offered(here, offered, blocker, blocked, loop_state, limit, counts)
    if learn:
        action = learn_begin(ls, here, offered)
    else:
        action = learn_greedy(ls, here, offered)
    decisions = 0
    while True:
        _execute(ws, fs, action, option_action, n_primitives, obs, rows, act, proto, want,
                 view, si, sf{law_args})
        if si[S_ERROR] != 0:
            return
        if view[V_STEPS] == 0:
            si[S_ERROR] = 2
            si[S_ERROR_AT] = action
            return
        before = here
        here = view[V_WINNER]
        o_option[decisions] = action
        o_end[decisions] = here
        o_steps[decisions] = si[S_STEPS]
        o_return[decisions] = sf[F_RETURN]
        if record:
            world_pose(ws, o_pose[decisions])
        decisions += 1
        o_winner[decisions] = here
        o_optsteps[decisions - 1] = view[V_STEPS]
        o_marks[decisions] = world_mark(ws)
        si[S_DECISIONS] = decisions
        _update_rules(before, action, here, blocker, blocked, loop_state, limit, counts)
        _offered(here, offered, blocker, blocked, loop_state, limit, counts)
        if si[S_DONE] != 0:
            if learn:
                learn_end(ls, sf[F_REWARD], view[V_STEPS], here, offered, si[S_TERMINATED] != 0)
            return
        if learn:
            action = learn_step(ls, sf[F_REWARD], view[V_STEPS], here, offered)
        else:
            action = learn_greedy(ls, here, offered)
'''


# -- running it -------------------------------------------------------------------------------
def transitions_of(
    first_state: int,
    options: NDArray[np.int64],
    ends: NDArray[np.int64],
    steps: NDArray[np.int64],
    returns: FloatArray,
    poses: FloatArray,
    *,
    terminated: bool,
    truncated: bool,
) -> OptionTransitions:
    """One episode's option executions from the running totals after each option (both
    episode paths hand the causal map this batch)."""
    n = len(options)
    if n == 0:
        return OptionTransitions.empty()
    starts = np.empty(n, dtype=np.int64)
    starts[0] = first_state
    starts[1:] = ends[:-1]
    last = np.zeros(n, dtype=bool)
    last[-1] = True
    return OptionTransitions(
        state=starts,
        option=np.array(options, dtype=np.int64),
        next_state=np.array(ends, dtype=np.int64),
        steps=np.diff(np.asarray(steps, dtype=np.int64), prepend=0).astype(np.int64),
        reward=np.diff(np.asarray(returns, dtype=np.float64), prepend=0.0),
        pose=np.array(poses, dtype=np.float64).reshape(n, 3),
        terminated=last & terminated,
        truncated=last & truncated,
    )


def compiled_episode(
    agent: Agent,
    observation: FloatArray,
    *,
    episode: int,
    learn: bool,
    views: bool,
    start: float,
) -> dict[str, Any] | None:
    """The episode after ``World.reset`` gave ``observation``, on the compiled path, as the
    fields of its ``EpisodeRecord``; None when the agent takes the Python loop (then nothing
    was changed)."""
    plan = _plan(agent)
    if isinstance(plan, NotCompiled):
        return None
    if learn and agent.memory is not None:  # the memory is recorded by the Python loop only
        return None

    n_options = len(agent.options)
    n_primitives = agent.world.n_actions
    cap = plan.world.max_steps + 1
    dim = len(observation)
    b = plan.buffers
    if not b or b["obs"].shape[0] != dim:
        b.update(
            obs=np.empty(dim),
            rows=np.empty((n_primitives + 1, dim)),
            act=np.empty(n_primitives + 1),
            proto=np.empty(dim),
            want=np.zeros(n_primitives, dtype=np.bool_),
            view=np.zeros(_VIEW_SIZE, dtype=np.int64),
            si=np.zeros(9, dtype=np.int64),
            sf=np.zeros(4),
            blocked=np.zeros(n_options, dtype=np.bool_),
            loop_state=np.full(1, -1, dtype=np.int64),
            counts=np.zeros((plan.n_states, n_options), dtype=np.int64),
            offered=np.ones(n_options, dtype=np.bool_),
            o_option=np.zeros(cap, dtype=np.int64),
            o_end=np.zeros(cap, dtype=np.int64),
            o_steps=np.zeros(cap, dtype=np.int64),
            o_return=np.zeros(cap),
            o_pose=np.zeros((cap, 3)),
            o_winner=np.zeros(cap + 1, dtype=np.int64),
            o_optsteps=np.zeros(cap, dtype=np.int64),
            o_marks=np.zeros(cap + 1, dtype=np.int64),
        )
    obs = b["obs"]
    obs[:] = observation
    si, sf = b["si"], b["sf"]
    si[:] = 0
    sf[:] = 0.0
    ws = plan.world.state()
    fs = plan.features.state()
    ls = plan.learner.state()
    law_states = [tuple(form.state() for form in forms) for forms in plan.laws]
    record = learn and agent.causal_map is not None
    plan.kernel(
        ws,
        fs,
        ls,
        plan.option_action,
        float(agent.learner.gamma),
        learn,
        plan.blocker,
        plan.limit,
        b["blocked"],
        b["loop_state"],
        b["counts"],
        b["offered"],
        record,
        b["o_option"],
        b["o_end"],
        b["o_steps"],
        b["o_return"],
        b["o_pose"],
        b["o_winner"],
        b["o_optsteps"],
        b["o_marks"],
        obs,
        b["rows"],
        b["act"],
        b["proto"],
        b["want"],
        b["view"],
        si,
        sf,
        *law_states,
    )
    decisions = int(si[8])
    odometry = plan.world.sync(ws, b["o_marks"][: decisions + 1].copy() if views else None)
    error = int(si[6])
    if error == 0:
        plan.learner.sync(ls, learn)
    else:
        _raise(agent, error, int(si[7]), obs)
    terminated, truncated = bool(si[2]), bool(si[3])
    if record and agent.causal_map is not None:
        agent.causal_map.record(
            transitions_of(
                int(b["o_winner"][0]),
                b["o_option"][:decisions],
                b["o_end"][:decisions],
                b["o_steps"][:decisions],
                b["o_return"][:decisions],
                b["o_pose"][:decisions],
                terminated=terminated,
                truncated=truncated,
            )
        )
    seen = None
    if views:
        winners = b["o_winner"][: decisions + 1].copy()
        seen = ViewEpisode(
            views=winners,
            options=b["o_option"][:decisions].copy(),
            steps=b["o_optsteps"][:decisions].copy(),
            observations=np.zeros((len(winners), 0)),
            odometry=odometry,
        )
    return {
        "episode": episode,
        "ret": float(sf[2]),
        "steps": int(si[0]),
        "decisions": decisions,
        "collisions": int(si[1]),
        "reached_goal": terminated,
        "wall_s": time.perf_counter() - start,
        "peeks": int(si[5]),
        "views": seen,
    }


def _raise(agent: Agent, error: int, at: int, obs: FloatArray) -> None:
    """The error the Python loop raises in the same place."""
    if error == 1:
        agent.features.winner(obs)  # raises the feature learner's own message
        raise SoptaError(f"feature learner could not give a winner (code {at})")
    if error == 2:
        raise SoptaError(f"option {agent.options[at].name!r} ended without taking a step")
    raise SoptaError(f"a compiled control law asked for primitive {at}, outside the world's")
