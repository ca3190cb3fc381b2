"""The agent loop: learn the task over options.

``run_episode``: SMDP SARSA(lambda) (or any Learner) picks an option in the winner's state,
the option runs to termination, the learner sees its discounted reward and duration. The
components come assembled from a config (``sopta._experiment.assembly``) or by hand.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._base.errors import SoptaError
from .causal_map import CausalMap, OptionTransitions
from .interfaces import (
    FeatureLearner,
    FloatArray,
    Learner,
    State,
    World,
)
from .options import (
    ControlLawOption,
    LearnedControlLaw,
    Option,
    OptionContext,
    RepeatLimit,
    SelfLoopBlocker,
)

__all__ = ["Agent", "EpisodeRecord", "learned_laws", "run_episode"]

_EMPTY = np.zeros(0)


@dataclass
class Agent:
    """Everything one run of the task needs: what :func:`run_episode` runs.

    Attributes:
        world, features, learner: the components (the feature learner already trained).
        options: what the learner's decisions index: e.g.
            ``[sopta.PrimitiveOption(a, name) for a, name in enumerate(world.action_names)]``.
        train_features: keep training the feature learner on every sensation of the task.
        n_features: length of ``State.features`` (default: the feature learner's units now);
            activations of a map that grew or shrank are cut or padded to it.
    """

    world: World
    features: FeatureLearner
    learner: Learner
    options: list[Option]
    train_features: bool = False
    n_features: int | None = None
    #: records every option executed while learning (None: nothing is recorded)
    causal_map: CausalMap | None = None
    #: initiation sets learned within the episode (SelfLoopBlocker, RepeatLimit, ...); the
    #: options offered in a state are those every rule offers
    initiation: tuple[SelfLoopBlocker | RepeatLimit, ...] = ()

    def __post_init__(self) -> None:
        if self.n_features is None:
            self.n_features = self.features.n_units

    def state(self, ctx: OptionContext) -> State:
        """The learner's view of the current sensation: the winner, the activations unless
        the learner says ``needs_features = False``, and the options available there."""
        available = self.offered(ctx.winner)
        if not getattr(self.learner, "needs_features", True):
            return State(ctx.winner, _EMPTY, available)
        activations = self.features.activations(ctx.observation)
        n = int(self.n_features or 0)
        if len(activations) != n:  # the map grew or shrank during the task
            padded = np.full(n, activations.min() if len(activations) else 0.0)
            padded[: min(n, len(activations))] = activations[:n]
            activations = padded
        return State(ctx.winner, activations, available)

    def offered(self, state: int) -> NDArray[np.bool_] | None:
        """The options every initiation rule offers in ``state`` (None: all); if the rules
        together offer none, every option is offered again."""
        mask: NDArray[np.bool_] | None = None
        for rule in self.initiation:
            offered = rule.available(state)
            if offered is not None:
                mask = offered if mask is None else mask & offered
        if mask is not None and not mask.any():
            return None
        return mask


def learned_laws(options: list[Option]) -> list[tuple[int, LearnedControlLaw]]:
    """``(index in the option's laws, law)`` of every control law that learns from experience,
    over all options (each option holds its own instances)."""
    return [
        (index, law)
        for option in options
        if isinstance(option, ControlLawOption)
        for index, law in enumerate(option.laws)
        if isinstance(law, LearnedControlLaw)
    ]


@dataclass
class EpisodeRecord:
    """One row of the episode log."""

    episode: int
    ret: float
    steps: int
    decisions: int
    collisions: int
    reached_goal: bool
    wall_s: float
    #: lookahead calls (``OptionContext.peek``) in the episode: free looks into the future
    peeks: int = 0
    trajectory: list[list[float]] | None = field(default=None, repr=False)
    option_starts: list[list[float]] | None = field(default=None, repr=False)
    option_names: list[str] | None = field(default=None, repr=False)
    #: the winner where each option started, then the winner at the end (decisions + 1)
    winners: list[int] | None = field(default=None, repr=False)

    def row(self) -> dict[str, Any]:
        data = asdict(self)
        for key in ("trajectory", "option_starts", "option_names", "winners"):
            data.pop(key)
        return data


class _TransitionBuffer:
    """One episode's option executions, handed to the causal map in one batch at its end
    (a list append per decision keeps the primitive condition's per-step cost low)."""

    __slots__ = ("rows",)

    def __init__(self) -> None:
        self.rows: list[tuple[int, int, int, int, float, float, float, float, bool, bool]] = []

    def add(self, state: int, option: int, ctx: OptionContext, reward: float) -> None:
        x, y, theta = ctx.true_pose.tolist()  # a diagnostic: where the option ended
        self.rows.append(
            (
                state,
                option,
                ctx.winner,
                ctx.steps,
                reward,
                x,
                y,
                theta,
                ctx.terminated,
                ctx.truncated,
            )
        )

    def transitions(self) -> OptionTransitions:
        if not self.rows:
            return OptionTransitions.empty()
        columns = list(zip(*self.rows, strict=True))
        return OptionTransitions(
            state=np.array(columns[0], dtype=np.int64),
            option=np.array(columns[1], dtype=np.int64),
            next_state=np.array(columns[2], dtype=np.int64),
            steps=np.array(columns[3], dtype=np.int64),
            reward=np.array(columns[4], dtype=np.float64),
            pose=np.stack([np.array(columns[i], dtype=np.float64) for i in (5, 6, 7)], axis=1),
            terminated=np.array(columns[8], dtype=bool),
            truncated=np.array(columns[9], dtype=bool),
        )


def run_episode(
    agent: Agent,
    rng: np.random.Generator,
    *,
    episode: int = 0,
    learn: bool = True,
    record: bool = False,
) -> EpisodeRecord:
    """One episode: choose an option in the winner's state, run it, learn from (R, k, s').

    The world is reset with ``rng``; with ``learn=False`` the learner is only asked for
    ``greedy`` decisions (an evaluation episode: nothing is learned). ``record=True`` keeps the
    trajectory, the pose where each option started and its name. Raises SoptaError when an
    option ends without taking a primitive step (it would loop forever).
    """
    start = time.perf_counter()
    world, learner, options = agent.world, agent.learner, agent.options
    observation: FloatArray = world.reset(rng)
    ctx = OptionContext(
        world,
        agent.features,
        learner.gamma,
        observation,
        record=record,
        train_features=agent.train_features and learn,
    )
    starts: list[list[float]] | None = [] if record else None
    chosen: list[str] | None = [] if record else None
    winners: list[int] | None = [ctx.winner] if record else None
    buffer = _TransitionBuffer() if learn and agent.causal_map is not None else None
    for rule in agent.initiation:
        rule.reset()
    state = agent.state(ctx)
    action = learner.begin_episode(state) if learn else learner.greedy(state)
    action = _decision(learner, "begin_episode" if learn else "greedy", action, state, options)
    decisions = 0
    while True:
        if starts is not None and chosen is not None:
            starts.append(world.pose.tolist())
            chosen.append(options[action].name)
        ctx.begin_option()
        return_before = ctx.episode_return
        options[action].execute(ctx)
        if ctx.steps == 0:
            raise SoptaError(f"option {options[action].name!r} ended without taking a step")
        decisions += 1
        if buffer is not None:
            buffer.add(ctx.start_winner, action, ctx, ctx.episode_return - return_before)
        if winners is not None:
            winners.append(ctx.winner)
        for rule in agent.initiation:
            rule.update(ctx.start_winner, action, ctx.winner)
        state = agent.state(ctx)
        if ctx.done:
            if learn:
                learner.end_episode(ctx.reward, ctx.steps, state, terminated=ctx.terminated)
            break
        action = learner.step(ctx.reward, ctx.steps, state) if learn else learner.greedy(state)
        action = _decision(learner, "step" if learn else "greedy", action, state, options)
    if buffer is not None and agent.causal_map is not None:
        agent.causal_map.record(buffer.transitions())
    return EpisodeRecord(
        episode=episode,
        ret=float(ctx.episode_return),
        steps=ctx.episode_steps,
        decisions=decisions,
        collisions=ctx.collisions,
        reached_goal=bool(ctx.terminated),
        wall_s=time.perf_counter() - start,
        peeks=ctx.episode_peeks,
        trajectory=[p.tolist() for p in ctx.trajectory] if ctx.trajectory is not None else None,
        option_starts=starts,
        option_names=chosen,
        winners=winners,
    )


def _decision(
    learner: Learner, call: str, action: object, state: State, options: list[Option]
) -> int:
    """The learner's decision, checked: an option index that the state offers. A learner that
    chooses an option outside ``State.available`` (or no option at all) is refused, naming it,
    instead of executing an option the initiation sets rule out."""
    where = f"learner {type(learner).__name__}.{call}"
    if isinstance(action, bool) or not isinstance(action, (int, np.integer)):
        raise SoptaError(f"{where} returned {action!r}: expected an option index (an int)")
    index = int(action)
    if not 0 <= index < len(options):
        raise SoptaError(
            f"{where} chose option {index}, but there are {len(options)} options "
            f"(0..{len(options) - 1})"
        )
    if state.available is not None and not state.available[index]:
        offered = ", ".join(str(i) for i in np.flatnonzero(state.available))
        raise SoptaError(
            f"{where} chose option {index} ({options[index].name!r}), which state "
            f"{state.winner} does not offer (State.available: {offered}); a learner chooses "
            "only among the available options"
        )
    return index
