"""Assembling a run's components from its config: the world, the feature learner and its
explorer, the options, the learner and the causal map, through the registry.

Reading order follows the paper's method:
1. ``learn_features``: explore with primitives while a self-organizing map learns prototypes;
2. ``build_agent``: the options (one-step primitives, or TF-then-HC high-level actions) and a
   fresh learner over the learned features, ready for :func:`sopta.run_episode`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._base.errors import SoptaError
from .._config.registry import Registry
from .._runtime.agent import Agent
from .._runtime.causal_map import CausalMap
from .._runtime.experience import TransitionRecorder
from .._runtime.interfaces import BuildContext, ExplorationReport, FeatureLearner, World
from .._runtime.options import (
    ControlLawOption,
    Option,
    PrimitiveOption,
    RepeatLimit,
    SelfLoopBlocker,
    option_names,
)
from .._runtime.places import PlaceModel

__all__ = ["build_agent", "build_options", "build_world", "learn_features", "seeds_for"]


def seeds_for(base_seed: int, run: int) -> dict[str, int]:
    """Independent seeds for each phase of run ``run``; they depend only on (seed, run), so
    serial, parallel and resumed executions draw the same numbers."""
    # spawn(5)'s first four children are spawn(4)'s: adding "places" changed no other seed
    children = np.random.SeedSequence([base_seed, run]).spawn(5)
    names = ("features", "world", "learner", "evaluation", "places")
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
    places = None
    if getattr(agent_config, "places", None) is not None:
        view_ctx = BuildContext(
            config_dir=config_dir,
            seed=seeds["places"],
            observation_size=world.observation_size,
            n_actions=len(options),
            n_states=features.max_units,
            n_features=n_features,
        )
        places = registry.build("place_model", agent_config.places, view_ctx)
        if not isinstance(places, PlaceModel):
            raise SoptaError(
                f"place model {agent_config.places.type!r} did not build a sopta.PlaceModel"
            )
    # the learner's states are the places where there is a topological level
    n_states = places.n_places if places is not None else features.max_units
    ctx = BuildContext(
        config_dir=config_dir,
        seed=seeds["learner"],
        observation_size=world.observation_size,
        n_actions=len(options),
        n_states=n_states,
        n_features=n_features,
    )
    learner = registry.build("learner", agent_config.learner, ctx)
    causal_map = None
    if getattr(agent_config, "causal_map", None) is not None:
        causal_map = registry.build("causal_map", agent_config.causal_map, ctx)
        if not isinstance(causal_map, CausalMap):
            raise SoptaError(
                f"causal map {agent_config.causal_map.type!r} did not build a sopta.CausalMap"
            )
    return Agent(
        world=world,
        features=features,
        learner=learner,
        options=options,
        train_features=bool(agent_config.train_features_during_task),
        n_features=n_features,
        causal_map=causal_map,
        initiation=_initiation_rules(agent_config.actions, n_states, len(options)),
        places=places,
    )


def _initiation_rules(
    actions: Any, n_states: int, n_options: int
) -> tuple[SelfLoopBlocker | RepeatLimit, ...]:
    rules: list[SelfLoopBlocker | RepeatLimit] = []
    if getattr(actions, "block_self_loops", False):
        rules.append(SelfLoopBlocker(n_options))
    limit = getattr(actions, "max_repeats", None)
    if limit is not None:
        rules.append(RepeatLimit(n_states, n_options, limit))
    return tuple(rules)
