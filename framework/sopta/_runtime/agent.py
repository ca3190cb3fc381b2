"""The agent loop: learn the task over options.

``run_episode``: SMDP SARSA(lambda) (or any Learner) picks an option in the winner's state,
the option runs to termination, the learner sees its discounted reward and duration. The
components come assembled from a config (``sopta._experiment.assembly``) or by hand.
"""

from __future__ import annotations

import time
from array import array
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
    InitiationRule,
    LearnedControlLaw,
    Option,
    OptionContext,
)
from .places import PlaceModel, ViewEpisode

__all__ = ["Agent", "EpisodeRecord", "explore_views", "learned_laws", "run_episode"]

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
    #: initiation sets learned within the episode (``sopta.InitiationRule``: SelfLoopBlocker,
    #: RepeatLimit, or a rule of one's own); the options offered in a state are those every
    #: rule offers
    initiation: tuple[InitiationRule, ...] = ()
    #: the topological level: the learner's state is its place instead of the raw winner
    #: (None: the winner, the paper's state)
    places: PlaceModel | None = None

    def __post_init__(self) -> None:
        if self.n_features is None:
            self.n_features = self.features.n_units

    def locate(self, ctx: OptionContext, option: int | None = None) -> int:
        """The learner's state index at the current distinctive state: the winner, or the
        place model's estimate (``option=None``: the episode's first state)."""
        if self.places is None:
            return ctx.winner
        motion = (ctx.odometry,) if self.places.uses_odometry else ()
        if option is None:
            return int(self.places.reset(ctx.winner, ctx.observation, *motion))
        return int(self.places.step(option, ctx.winner, ctx.observation, *motion))

    def state(self, ctx: OptionContext, here: int | None = None) -> State:
        """The learner's view of the current sensation: the state index ``here`` (default:
        the winner), the activations unless the learner says ``needs_features = False``, and
        the options available there."""
        here = ctx.winner if here is None else here
        # no rules, no mask: the primitive condition decides every step, so skip the call
        available = self.offered(here) if self.initiation else None
        if not getattr(self.learner, "needs_features", True):
            return State(here, _EMPTY, available)
        activations = self.features.activations(ctx.observation)
        n = int(self.n_features or 0)
        if len(activations) != n:  # the map grew or shrank during the task
            padded = np.full(n, activations.min() if len(activations) else 0.0)
            padded[: min(n, len(activations))] = activations[:n]
            activations = padded
        return State(here, activations, available)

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
    #: the episode at the causal level (``run_episode(..., views=True)``), without sensations
    views: ViewEpisode | None = field(default=None, repr=False)

    def row(self) -> dict[str, Any]:
        data = asdict(self)
        for key in ("trajectory", "option_starts", "option_names", "winners", "views"):
            data.pop(key)
        return data


class _TransitionBuffer:
    """One episode's option executions, handed to the causal map in one batch at its end.

    The primitive condition decides on every step, so what a decision costs here is paid on
    every step. A decision therefore records only what cannot be derived afterwards: the
    option, the state it ended in, the episode's step count and return so far (typed arrays,
    no Python objects to convert later) and the pose array ``World.pose`` returns. The rest
    follows from the loop: an option starts where the last one ended (the first where the
    episode began), its steps and reward are the differences of the running totals (the same
    float subtraction as ``return_now - return_before``), and only the episode's last option
    can end at the goal or at the step cap.
    """

    __slots__ = ("ends", "first_state", "options", "poses", "returns", "steps")

    def __init__(self, first_state: int) -> None:
        self.first_state = first_state
        self.options = array("q")
        self.ends = array("q")
        self.steps = array("q")  # episode steps after each option
        self.returns = array("d")  # episode return after each option
        self.poses: list[FloatArray] = []

    def add(self, option: int, next_state: int, ctx: OptionContext) -> None:
        self.options.append(option)
        self.ends.append(next_state)
        self.steps.append(ctx.episode_steps)
        self.returns.append(ctx.episode_return)
        self.poses.append(ctx.true_pose)  # a diagnostic: where the option ended

    def transitions(self, *, terminated: bool, truncated: bool) -> OptionTransitions:
        n = len(self.options)
        if n == 0:
            return OptionTransitions.empty()
        ends = np.array(self.ends, dtype=np.int64)
        starts = np.empty(n, dtype=np.int64)
        starts[0] = self.first_state
        starts[1:] = ends[:-1]
        last = np.zeros(n, dtype=bool)
        last[-1] = True
        return OptionTransitions(
            state=starts,
            option=np.array(self.options, dtype=np.int64),
            next_state=ends,
            steps=np.diff(np.array(self.steps, dtype=np.int64), prepend=0).astype(np.int64),
            reward=np.diff(np.array(self.returns, dtype=np.float64), prepend=0.0),
            pose=np.concatenate(self.poses).astype(np.float64, copy=False).reshape(n, 3),
            terminated=last & terminated,
            truncated=last & truncated,
        )


def run_episode(
    agent: Agent,
    rng: np.random.Generator,
    *,
    episode: int = 0,
    learn: bool = True,
    record: bool = False,
    views: bool = False,
    random_start: bool = False,
) -> EpisodeRecord:
    """One episode: choose an option in the winner's state, run it, learn from (R, k, s').

    The world is reset with ``rng``; with ``learn=False`` the learner is only asked for
    ``greedy`` decisions (an evaluation episode: nothing is learned). ``record=True`` keeps the
    trajectory, the pose where each option started and its name; ``views=True`` the
    episode's views and options (``EpisodeRecord.views``; with a place model, the sensations
    at the distinctive states too). ``random_start=True`` starts at a random free pose
    (``World.reset(rng, random_start=True)``: a teleport, a privilege of an evaluation, not
    something the robot does). Raises SoptaError when an option ends without taking a
    primitive step (it would loop forever).
    """
    start = time.perf_counter()
    world, learner, options = agent.world, agent.learner, agent.options
    # the keyword only when asked: a world written before random starts still runs episodes
    observation: FloatArray = (
        world.reset(rng, random_start=True) if random_start else world.reset(rng)
    )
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
    # a place model is scored on the sensations too (the paper's state needs none)
    seen = _ViewRecorder(ctx, sensations=agent.places is not None) if views else None
    places = agent.places
    here = agent.locate(ctx)
    buffer = _TransitionBuffer(here) if learn and agent.causal_map is not None else None
    rules = agent.initiation
    for rule in rules:
        rule.reset()
    state = agent.state(ctx, here)
    action = learner.begin_episode(state) if learn else learner.greedy(state)
    action = _decision(learner, "begin_episode" if learn else "greedy", action, state, options)
    decisions = 0
    while True:
        if starts is not None and chosen is not None:
            starts.append(world.pose.tolist())
            chosen.append(options[action].name)
        ctx.begin_option()
        options[action].execute(ctx)
        if ctx.steps == 0:
            raise SoptaError(f"option {options[action].name!r} ended without taking a step")
        decisions += 1
        # the winner unless a place model says where the robot is (no call per step then)
        before, here = here, ctx.winner if places is None else agent.locate(ctx, action)
        if buffer is not None:
            buffer.add(action, here, ctx)
        if winners is not None:
            winners.append(ctx.winner)
        if seen is not None:
            seen.add(action, ctx)
        if rules:
            for rule in rules:
                rule.update(before, action, here)
        state = agent.state(ctx, here)
        if ctx.done:
            if learn:
                learner.end_episode(ctx.reward, ctx.steps, state, terminated=ctx.terminated)
            break
        action = learner.step(ctx.reward, ctx.steps, state) if learn else learner.greedy(state)
        action = _decision(learner, "step" if learn else "greedy", action, state, options)
    if buffer is not None and agent.causal_map is not None:
        agent.causal_map.record(
            buffer.transitions(terminated=ctx.terminated, truncated=ctx.truncated)
        )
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
        views=seen.episode() if seen is not None else None,
    )


class _ViewRecorder:
    """One episode at the causal level as it runs: the view at each distinctive state, the
    option taken from it and its steps, the odometry there and (``sensations=True``) the
    sensation."""

    __slots__ = ("observations", "odometry", "options", "steps", "views")

    def __init__(self, ctx: OptionContext, *, sensations: bool) -> None:
        self.views = [ctx.winner]
        self.options: list[int] = []
        self.steps: list[int] = []
        self.observations = [ctx.observation.copy()] if sensations else None
        self.odometry = [ctx.odometry]

    def add(self, option: int, ctx: OptionContext) -> None:
        """``option`` just ended at the current distinctive state."""
        self.views.append(ctx.winner)
        self.options.append(option)
        self.steps.append(ctx.steps)
        if self.observations is not None:
            self.observations.append(ctx.observation.copy())
        self.odometry.append(ctx.odometry)

    def episode(self) -> ViewEpisode:
        observations = self.observations
        return ViewEpisode(
            views=np.array(self.views, dtype=np.int64),
            options=np.array(self.options, dtype=np.int64),
            steps=np.array(self.steps, dtype=np.int64),
            observations=np.stack(observations) if observations else np.zeros((len(self.views), 0)),
            odometry=np.stack(self.odometry),
        )


def explore_views(agent: Agent, rng: np.random.Generator, episodes: int) -> list[ViewEpisode]:
    """The place model's exploration: ``episodes`` episodes from the world's start, each
    option chosen uniformly at random, nothing learned; returns them at the causal level,
    with the sensation at every distinctive state.

    Only the robot's own experience: no teleport, no pose (an episode starts where the task's
    episodes start)."""
    world, options = agent.world, agent.options
    found: list[ViewEpisode] = []
    for _ in range(episodes):
        observation = world.reset(rng)
        ctx = OptionContext(world, agent.features, agent.learner.gamma, observation)
        seen = _ViewRecorder(ctx, sensations=True)
        while not ctx.done:
            action = int(rng.integers(len(options)))
            ctx.begin_option()
            options[action].execute(ctx)
            if ctx.steps == 0:
                raise SoptaError(f"option {options[action].name!r} ended without taking a step")
            seen.add(action, ctx)
        found.append(seen.episode())
    return found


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
