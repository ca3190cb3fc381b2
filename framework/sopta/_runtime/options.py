"""Options: the paper's high-level actions, and the context they execute in.

A primitive action is an option of one step, and a high-level action runs a sequence of control
laws (trajectory following, then hill climbing) bound to one primitive. Both conditions of the
paper therefore go through the same code path: ``Option.execute(ctx)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._base.errors import SoptaError
from .interfaces import FeatureLearner, FloatArray, PrimitiveTransitions, State, World

__all__ = [
    "ControlLaw",
    "ControlLawWorld",
    "ControlLawOption",
    "InitiationRule",
    "LearnedControlLaw",
    "Option",
    "OptionContext",
    "PrimitiveOption",
    "RepeatLimit",
    "SelfLoopBlocker",
]


class ControlLawWorld:
    """What a control law may know of the world through ``ctx.world``: its primitives and
    sensor, which primitive undoes which, and a look-ahead that is counted.

    A robot knows its own motion commands and sensor; it does not know its pose in the map,
    and a look into the future (``peek``) is a privilege of the simulator that the episode
    log counts. So the option context hands a control law this view, not the world:
    ``ctx.world.peek(a)`` is ``ctx.peek(a)`` (counted), and the pose, ``step``, ``move``,
    ``place`` and the rest are not there (a law acts through ``ctx.step``).
    """

    __slots__ = ("_ctx", "_world")

    def __init__(self, ctx: OptionContext, world: World) -> None:
        self._ctx = ctx
        self._world = world

    @property
    def action_names(self) -> tuple[str, ...]:
        return tuple(self._world.action_names)

    @property
    def n_actions(self) -> int:
        return self._world.n_actions

    @property
    def sensor(self) -> Any:
        return self._world.sensor

    def inverse_action(self, action: int) -> int | None:
        return self._world.inverse_action(action)

    def peek(self, action: int) -> FloatArray:
        """:meth:`OptionContext.peek`: counted like every look-ahead."""
        return self._ctx.peek(action)

    @property
    def odometry(self) -> FloatArray:
        """:attr:`OptionContext.odometry`: the robot's own dead reckoning."""
        return self._world.odometry

    def __getattr__(self, name: str) -> Any:
        raise AttributeError(
            f"ctx.world.{name}: a control law sees only the world's action_names, n_actions, "
            "sensor, inverse_action, odometry and peek (counted); it acts through ctx.step, "
            "and the "
            "simulator's pose and the rest of the world are not its to read"
        )


class OptionContext:
    """The running state of an episode as seen from inside an option.

    Every primitive step goes through :meth:`step`, which applies the action, finds the new
    winner, accumulates the option's discounted reward ``R = sum_i gamma^i r_i`` and checks the
    task's termination: the goal test belongs to every primitive step, inside options too.

    Attributes (read them, do not assign):
        world: what a control law may know of the world (:class:`ControlLawWorld`: its
            primitives, sensor, inverse actions and a counted ``peek``), never the world.
        features: the feature learner.
        observation: current sensation; winner: its winning unit.
        start_winner: the winner when the current option started.
        steps: primitive steps of the current option; reward: its discounted reward.
        peeks: lookahead calls (:meth:`peek`) of the current option.
        episode_steps, episode_return, collisions, episode_peeks: totals over the episode.
        terminated, truncated: the episode has ended (goal / step cap).
        collided: the last step collided.
        trajectory: list of poses after every step when recording, else None.
    """

    __slots__ = (
        "_discount",
        "_world",
        "collided",
        "collisions",
        "episode_peeks",
        "episode_return",
        "episode_steps",
        "features",
        "gamma",
        "observation",
        "peeks",
        "reward",
        "start_winner",
        "steps",
        "terminated",
        "train_features",
        "trajectory",
        "truncated",
        "winner",
        "world",
    )

    def __init__(
        self,
        world: World,
        features: FeatureLearner,
        gamma: float,
        observation: FloatArray,
        *,
        record: bool = False,
        train_features: bool = False,
    ) -> None:
        self._world = world
        self.world = ControlLawWorld(self, world)
        self.features = features
        self.gamma = float(gamma)
        self.train_features = train_features
        self.observation = observation
        if train_features:
            features.partial_fit(observation[None, :])
        self.winner = features.winner(observation)
        self.start_winner = self.winner
        self.steps = 0
        self.reward = 0.0
        self._discount = 1.0
        self.peeks = 0
        self.episode_peeks = 0
        self.episode_steps = 0
        self.episode_return = 0.0
        self.collisions = 0
        self.terminated = False
        self.truncated = False
        self.collided = False
        self.trajectory: list[FloatArray] | None = [world.pose] if record else None

    @property
    def done(self) -> bool:
        """The episode has ended (goal reached or step cap)."""
        return self.terminated or self.truncated

    def begin_option(self) -> None:
        """Reset the per-option counters before an option starts."""
        self.start_winner = self.winner
        self.steps = 0
        self.reward = 0.0
        self._discount = 1.0
        self.peeks = 0

    def step(self, action: int) -> bool:
        """Take one primitive step; return True while the episode goes on."""
        if self.terminated or self.truncated:
            raise SoptaError("an option stepped after the episode ended")
        result = self._world.step(action)
        observation = result.observation
        self.observation = observation
        if self.train_features:
            self.features.partial_fit(observation[None, :])
        self.winner = self.features.winner(observation)
        self.reward += self._discount * result.reward
        self._discount *= self.gamma
        self.steps += 1
        self.episode_steps += 1
        self.episode_return += result.reward
        self.collided = result.collided
        self.collisions += result.collided
        self.terminated = result.terminated
        self.truncated = result.truncated
        if self.trajectory is not None:
            self.trajectory.append(self._world.pose)
        return not (result.terminated or result.truncated)

    @property
    def odometry(self) -> FloatArray:
        """Where the robot believes it is: ``World.odometry``, its commanded motion integrated
        since the episode's start, (x, y, theta) in that start's frame. What a robot knows of
        its position (it drifts under motor noise); the pose is not (:attr:`true_pose`)."""
        return self._world.odometry

    def peek(self, action: int) -> FloatArray:
        """The sensation ``action`` would produce, without moving.

        A look into the future that a real robot does not have (the simulator answers it for
        free), so every call is counted: ``peeks`` for the option, ``episode_peeks`` for the
        episode (the episode log's ``peeks`` column). Control laws must look ahead through
        this method, never through ``world.peek``, so that the count is honest.
        """
        self.peeks += 1
        self.episode_peeks += 1
        return self._world.peek(action)

    def peek_path(self, actions: Sequence[int], inverse: Sequence[int]) -> FloatArray:
        """The sensation after the primitives ``actions`` in turn, without moving: a look
        along a path, counted as one peek per primitive (``peeks``, ``episode_peeks``).

        The simulator carries the robot along the path with its motor outside the task (no
        step, reward or clock), then back by ``inverse`` (the primitive that undoes each one,
        ``World.inverse_action``); a move that collided is not undone. Like :meth:`peek`, a
        privilege no robot has. The walk uses the world's motor: where the motor is noisy the
        way back does not end exactly where the look began, and the odometry counts it."""
        undo: list[int] = []
        for k, action in enumerate(actions):
            if k == len(actions) - 1:
                seen = self.peek(action)
            else:
                self.peek(action)  # what the robot would see on the way: counted too
                _, collided = self._world.move(action)
                if not collided:
                    undo.append(int(inverse[action]))
        for action in reversed(undo):
            self._world.move(action)
        return seen

    @property
    def true_pose(self) -> FloatArray:
        """The simulator's pose of the robot: a privilege for diagnostics and pictures (the
        causal map's positions of states, recorded trajectories), which no robot has. No
        control law or learner may read it; ``check_control_law`` fails a law that does."""
        return self._world.pose


class ControlLaw(ABC):
    """A closed-loop controller that issues primitive actions until its own termination."""

    @abstractmethod
    def run(self, ctx: OptionContext, action: int) -> None:
        """Drive the robot through ``ctx.step`` until the law terminates or ``ctx.done``.

        ``action`` is the primitive the enclosing option is built on (trajectory following
        repeats it; hill climbing ignores it).
        """


class LearnedControlLaw(ControlLaw):
    """A control law that learns from the agent's own experience before the task.

    The core records the primitive transitions of the exploration phase (the walk that trains
    the features; ``sopta.TransitionRecorder``), and once the features are learned it calls
    :meth:`fit` once per run and saves the law with :meth:`save` beside the features; every
    task run of a condition that uses the law restores it with :meth:`load` (so conditions that
    share a feature set share the fit). Nothing but the transitions and the learned features
    is given: a law learns what a robot could learn from its own walk.
    """

    #: the most transitions :meth:`fit` wants (the recorder keeps the first this many);
    #: None: all of them
    max_transitions: int | None = None

    @abstractmethod
    def fit(
        self, transitions: PrimitiveTransitions, features: FeatureLearner, rng: np.random.Generator
    ) -> dict[str, Any]:
        """Learn from ``transitions`` seen with ``features`` learned; return the fit report
        (JSON-able; at least the held-out error), which the core writes into the results
        store."""

    @abstractmethod
    def save(self, path: str | Path) -> None:
        """Write the fitted state to ``path`` in a safe format (no pickle)."""

    @abstractmethod
    def load(self, path: str | Path) -> None:
        """Restore the state written by ``save``; a foreign or corrupted file, or one fitted
        for other features, raises SoptaError."""


class Option(ABC):
    """A temporally extended action (Sutton, Precup & Singh, 1999): an initiation set, a policy
    and a termination condition. A primitive action is an option that lasts one step."""

    #: readable name, e.g. "tf-ahead-then-hillclimb"
    name: str

    def can_start(self, state: State) -> bool:
        """Initiation set: whether the option may be chosen in ``state`` (default: everywhere)."""
        return True

    @abstractmethod
    def execute(self, ctx: OptionContext) -> None:
        """Run the option's policy through ``ctx.step`` until it terminates or ``ctx.done``."""


class PrimitiveOption(Option):
    """One primitive action as an option that always lasts exactly one step."""

    __slots__ = ("action", "name")

    def __init__(self, action: int, name: str) -> None:
        self.action = action
        self.name = name

    def execute(self, ctx: OptionContext) -> None:
        ctx.step(self.action)


class ControlLawOption(Option):
    """A high-level action: control laws run in order, each bound to the option's primitive.

    With the paper's laws (trajectory following, then hill climbing) this is its
    ``tf-<action>-then-hillclimb``.
    """

    def __init__(self, action: int, name: str, laws: Sequence[ControlLaw]) -> None:
        if not laws:
            raise SoptaError(f"option {name!r} needs at least one control law")
        self.action = action
        self.name = name
        self.laws = tuple(laws)

    def execute(self, ctx: OptionContext) -> None:
        for law in self.laws:
            if ctx.done:
                return
            law.run(ctx, self.action)


def option_names(
    action_names: Sequence[str],
    law_names: Sequence[str],
    short_names: Mapping[str, str | None] | None = None,
) -> list[str]:
    """Paper-style names, ``<law 1>-<action>-then-<law 2>...``, each law by its short name
    when its plugin gives one (``ComponentSpec.short_name``): ``tf-ahead-then-hillclimb`` for
    the paper's laws."""
    short = short_names or {}
    names = []
    for action in action_names:
        parts = []
        for i, law in enumerate(law_names):
            tag = short.get(law) or law
            parts.append(f"{tag}-{action}" if i == 0 else tag)
        names.append("-then-".join(parts))
    return names


class InitiationRule(ABC):
    """An initiation set learned within an episode: which options a distinctive state offers.

    An option's initiation set is the set of states it may start in (Sutton, Precup & Singh,
    1999). A rule of this kind learns such sets while the episode runs, from what the options
    did: the agent tells it every option that ran (:meth:`update`) and asks it, before every
    decision, which options the state offers (:meth:`available`). The options a state offers
    are those every rule of ``Agent.initiation`` offers; if the rules together offer none, all
    are offered again (a rule never leaves the learner without a choice). The learner sees the
    result as ``State.available``.

    A rule sees only the distinctive states (winners) and the options, what the robot itself
    knows; it never sees the pose. The built-in rules are :class:`SelfLoopBlocker` and
    :class:`RepeatLimit` (a config names them with ``actions.block_self_loops`` and
    ``actions.max_repeats``); code that assembles its own ``sopta.Agent`` passes any rule.
    """

    @abstractmethod
    def reset(self) -> None:
        """A new episode begins: forget what was learned in the last one."""

    @abstractmethod
    def update(self, start: int, option: int, end: int) -> None:
        """Option ``option`` ran from distinctive state ``start`` and ended in ``end``."""

    @abstractmethod
    def available(self, state: int) -> NDArray[np.bool_] | None:
        """The options offered in ``state``: a boolean mask over the options, or None when
        this rule offers every option (the cheap common case: no mask is built)."""


class SelfLoopBlocker(InitiationRule):
    """Initiation sets learned within an episode: an option is not offered again in the
    distinctive state it just failed to leave.

    A high-level action should carry the robot "from one distinctive state to another" (the
    paper; the SSH). One that ends in the state it started from (trajectory following ran into
    a wall, or hill climbing climbed back) has not; in a deterministic world a memoryless
    policy that chooses it again from there repeats it for ever. So after option ``o`` from
    state ``s`` ends in ``s``, ``o`` leaves the initiation set of ``s`` until the robot reaches
    another state; if every option of ``s`` has looped, all are offered again.
    """

    __slots__ = ("_blocked", "_state")

    def __init__(self, n_options: int) -> None:
        self._blocked = np.zeros(n_options, dtype=bool)
        self._state = -1

    def reset(self) -> None:
        """A new episode: every option is offered everywhere."""
        self._blocked[:] = False
        self._state = -1

    def update(self, start: int, option: int, end: int) -> None:
        """Option ``option`` ran from state ``start`` and ended in ``end``."""
        if end != start:
            self._state = -1
            self._blocked[:] = False
            return
        if self._state != end:
            self._blocked[:] = False
            self._state = end
        self._blocked[option] = True

    def available(self, state: int) -> NDArray[np.bool_] | None:
        """The options offered in ``state``: a mask, or None when all are."""
        if state != self._state or self._blocked.all():
            return None
        return ~self._blocked


class RepeatLimit(InitiationRule):
    """Initiation sets learned within an episode: an option is offered at most ``limit`` times
    per episode in the same distinctive state.

    A deterministic world and a memoryless policy repeat a cycle of options (s1 -a-> s2 -b->
    s1 -a-> ...) for ever once they enter it; a cycle runs each of its (state, option) decisions
    again and again, so a cap on how often one decision may be taken in an episode ends every
    cycle after ``limit`` rounds, while a path that passes a look-alike place a few times with
    the same option stays possible. If every option of a state has reached the cap, all are
    offered again.
    """

    __slots__ = ("_counts", "limit")

    def __init__(self, n_states: int, n_options: int, limit: int) -> None:
        if limit < 1:
            raise SoptaError(f"max_repeats must be at least 1, got {limit}")
        self.limit = int(limit)
        self._counts = np.zeros((n_states, n_options), dtype=np.int64)

    def reset(self) -> None:
        """A new episode: nothing has been chosen yet."""
        self._counts[:] = 0

    def update(self, start: int, option: int, end: int) -> None:
        """Option ``option`` ran from state ``start`` (and ended in ``end``)."""
        if 0 <= start < len(self._counts):
            self._counts[start, option] += 1

    def available(self, state: int) -> NDArray[np.bool_] | None:
        """The options offered in ``state``: a mask, or None when all are."""
        if not 0 <= state < len(self._counts):
            return None
        offered = self._counts[state] < self.limit
        return None if offered.all() or not offered.any() else offered
