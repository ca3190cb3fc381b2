"""Options: the paper's high-level actions, and the context they execute in.

A primitive action is an option of one step, and a high-level action runs a sequence of control
laws (trajectory following, then hill climbing) bound to one primitive. Both conditions of the
paper therefore go through the same code path: ``Option.execute(ctx)``.
"""

from __future__ import annotations

from collections.abc import Sequence

from ._errors import SoptaError
from ._interfaces import ControlLaw, FeatureLearner, FloatArray, Option, World

__all__ = ["ControlLawOption", "OptionContext", "PrimitiveOption"]


class OptionContext:
    """The running state of an episode as seen from inside an option.

    Every primitive step goes through :meth:`step`, which applies the action, finds the new
    winner, accumulates the option's discounted reward ``R = sum_i gamma^i r_i`` and checks the
    task's termination: the goal test belongs to every primitive step, inside options too.

    Attributes (read them, do not assign):
        world, features: the components.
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
        self.world = world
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
        result = self.world.step(action)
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
            self.trajectory.append(self.world.pose)
        return not (result.terminated or result.truncated)

    def peek(self, action: int) -> FloatArray:
        """The sensation ``action`` would produce, without moving.

        A look into the future that a real robot does not have (the simulator answers it for
        free), so every call is counted: ``peeks`` for the option, ``episode_peeks`` for the
        episode (the episode log's ``peeks`` column). Control laws must look ahead through
        this method, never through ``world.peek``, so that the count is honest.
        """
        self.peeks += 1
        self.episode_peeks += 1
        return self.world.peek(action)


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

    With laws (trajectory_following, hill_climbing) this is the paper's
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


def option_names(action_names: Sequence[str], law_names: Sequence[str]) -> list[str]:
    """Paper-style names, e.g. ``tf-ahead-then-hillclimb`` for laws (tf, hc)."""
    short = {"trajectory_following": "tf", "hill_climbing": "hillclimb"}
    names = []
    for action in action_names:
        parts = []
        for i, law in enumerate(law_names):
            tag = short.get(law, law)
            parts.append(f"{tag}-{action}" if i == 0 else tag)
        names.append("-then-".join(parts))
    return names
