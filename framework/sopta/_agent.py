"""The agent loop: explore to learn features, then learn the task over options.

Reading order follows the paper's method:
1. primitive actions come from the world (Table 1);
2. ``learn_features``: explore with primitives while a self-organizing map learns prototypes;
3. ``build_agent``: the options (one-step primitives, or TF-then-HC high-level actions);
4. ``run_episode``: SMDP SARSA(lambda) (or any Learner) picks an option in the winner's state,
   the option runs to termination, the learner sees its discounted reward and duration.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._errors import SoptaError
from ._experience import TransitionRecorder
from ._interfaces import (
    BuildContext,
    ExplorationReport,
    FeatureLearner,
    FloatArray,
    LearnedControlLaw,
    Learner,
    Option,
    State,
    World,
)
from ._options import ControlLawOption, OptionContext, PrimitiveOption, option_names
from ._registry import Registry

__all__ = [
    "Agent",
    "EpisodeRecord",
    "build_agent",
    "build_world",
    "learn_features",
    "learned_laws",
    "run_episode",
    "seeds_for",
]

_EMPTY = np.zeros(0)


def seeds_for(base_seed: int, run: int) -> dict[str, int]:
    """Independent seeds for each phase of run ``run``; they depend only on (seed, run), so
    serial, parallel and resumed executions draw the same numbers."""
    children = np.random.SeedSequence([base_seed, run]).spawn(4)
    names = ("features", "world", "learner", "evaluation")
    return {
        name: int(child.generate_state(1)[0]) for name, child in zip(names, children, strict=True)
    }


def build_world(agent_config: Any, registry: Registry, config_dir: Path, seed: int = 0) -> World:
    world = registry.build(
        "world", agent_config.world, BuildContext(config_dir=config_dir, seed=seed)
    )
    if not isinstance(world, World):
        raise SoptaError(f"world {agent_config.world.type!r} did not build a sopta.World")
    return world


def learn_features(
    agent_config: Any,
    registry: Registry,
    config_dir: Path,
    seed: int,
    *,
    recorder: TransitionRecorder | None = None,
) -> tuple[FeatureLearner, ExplorationReport]:
    """Phase 1: explore with primitive actions and train the feature learner.

    With a ``recorder``, the walk's primitive transitions are recorded too (for control laws
    that learn from them, ``LearnedControlLaw``); the walk itself is the same either way.
    """
    world = build_world(agent_config, registry, config_dir, seed)
    ctx = BuildContext(config_dir=config_dir, seed=seed, observation_size=world.observation_size)
    learner = registry.build("feature_learner", agent_config.feature_learner, ctx)
    explorer = registry.build("explorer", agent_config.explorer, ctx)
    walked = recorder.wrap(world) if recorder is not None else world
    report = explorer.explore(walked, learner, np.random.default_rng(seed))
    return learner, report


@dataclass
class Agent:
    """Everything one run of the task needs."""

    world: World
    features: FeatureLearner
    learner: Learner
    options: list[Option]
    train_features: bool = False
    n_features: int = 0

    def state(self, ctx: OptionContext) -> State:
        if not getattr(self.learner, "needs_features", True):
            return State(ctx.winner, _EMPTY)
        activations = self.features.activations(ctx.observation)
        n = self.n_features
        if len(activations) != n:  # the map grew or shrank during the task
            padded = np.full(n, activations.min() if len(activations) else 0.0)
            padded[: min(n, len(activations))] = activations[:n]
            activations = padded
        return State(ctx.winner, activations)


def build_options(
    agent_config: Any, registry: Registry, world: World, config_dir: Path
) -> list[Option]:
    actions = agent_config.actions
    names = world.action_names
    if actions.type == "primitive":
        return [PrimitiveOption(a, name) for a, name in enumerate(names)]
    law_types = [law.type for law in actions.laws]
    labels = option_names(names, law_types)
    ctx = BuildContext(config_dir=config_dir)
    return [
        ControlLawOption(
            a, labels[a], [registry.build("control_law", law, ctx) for law in actions.laws]
        )
        for a in range(len(names))
    ]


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


def build_agent(
    agent_config: Any,
    registry: Registry,
    features: FeatureLearner,
    *,
    config_dir: Path,
    seeds: dict[str, int],
) -> Agent:
    """Phase 2 set-up: the world, the options and a fresh learner over the learned features."""
    world = build_world(agent_config, registry, config_dir, seeds["world"])
    options = build_options(agent_config, registry, world, config_dir)
    n_features = features.n_units
    ctx = BuildContext(
        config_dir=config_dir,
        seed=seeds["learner"],
        observation_size=world.observation_size,
        n_actions=len(options),
        n_states=features.max_units,
        n_features=n_features,
    )
    learner = registry.build("learner", agent_config.learner, ctx)
    return Agent(
        world=world,
        features=features,
        learner=learner,
        options=options,
        train_features=bool(agent_config.train_features_during_task),
        n_features=n_features,
    )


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

    def row(self) -> dict[str, Any]:
        data = asdict(self)
        for key in ("trajectory", "option_starts", "option_names"):
            data.pop(key)
        return data


def run_episode(
    agent: Agent,
    rng: np.random.Generator,
    *,
    episode: int = 0,
    learn: bool = True,
    record: bool = False,
) -> EpisodeRecord:
    """One episode: choose an option in the winner's state, run it, learn from (R, k, s')."""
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
    state = agent.state(ctx)
    action = learner.begin_episode(state) if learn else learner.greedy(state)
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
        state = agent.state(ctx)
        if ctx.done:
            if learn:
                learner.end_episode(ctx.reward, ctx.steps, state, terminated=ctx.terminated)
            break
        action = learner.step(ctx.reward, ctx.steps, state) if learn else learner.greedy(state)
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
    )
