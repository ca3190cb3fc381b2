"""Assembling a run's components from its config: the world, the feature learner and its
explorer, the control laws and options, the place model, the learner and the causal map,
through the registry.

One path builds them: :class:`Assembler`. ``sopta run``'s jobs, the preflight of ``sopta
run`` and ``sopta validate`` (``preflight.check_experiment``), the envs (``sopta.envs``),
``sopta plan`` and ``sopta bench agent`` all get their components from it, so a component
is checked exactly where and how it is built: a value only the component can judge (a start
pose inside a wall, ``qnet``'s ``device: cuda`` on a machine without CUDA) is refused by the
same construction the run makes, and every refusal is one located line,

    config-file:line: agent.world.start: detail

wherever the config's sources are known (a worker, which has only the resolved config, says
``agent.world.start: detail``).

Reading order follows the paper's method:
1. :meth:`Assembler.learn_features`: explore with primitives while a self-organizing map
   learns prototypes (the walk recorded for control laws that learn from it);
2. :meth:`Assembler.agent`: the options (one-step primitives, or TF-then-HC high-level
   actions) and a fresh learner over the learned features, ready for :func:`sopta.run_episode`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .._base.errors import ConfigError, ConfigFieldError, SoptaError
from .._config.registry import Registry
from .._config.safe_yaml import SourceMap
from .._runtime.agent import Agent
from .._runtime.causal_map import CausalMap
from .._runtime.experience import TransitionRecorder
from .._runtime.interfaces import BuildContext, ExplorationReport, FeatureLearner, World
from .._runtime.options import (
    ControlLaw,
    ControlLawOption,
    InitiationRule,
    Option,
    PrimitiveOption,
    RepeatLimit,
    SelfLoopBlocker,
    option_names,
)
from .._runtime.places import PlaceModel

__all__ = [
    "Assembler",
    "AssemblyError",
    "build_agent",
    "build_options",
    "build_world",
    "dotted",
    "law_short_names",
    "learn_features",
    "seeds_for",
]

KeyPath = tuple[str | int, ...]


def seeds_for(base_seed: int, run: int) -> dict[str, int]:
    """Independent seeds for each phase of run ``run``; they depend only on (seed, run), so
    serial, parallel and resumed executions draw the same numbers."""
    # spawn(5)'s first four children are spawn(4)'s: adding "places" changed no other seed
    children = np.random.SeedSequence([base_seed, run]).spawn(5)
    names = ("features", "world", "learner", "evaluation", "places")
    return {
        name: int(child.generate_state(1)[0]) for name, child in zip(names, children, strict=True)
    }


def dotted(path: KeyPath) -> str:
    return ".".join(str(p) for p in path)


def _where(sources: SourceMap, path: KeyPath, fallback: str) -> str:
    """The file:line of the deepest key of ``path`` that the sources know."""
    for n in range(len(path), -1, -1):
        if tuple(path[:n]) in sources:
            return sources[tuple(path[:n])]
    return fallback


class AssemblyError(ConfigError):
    """A component refused its config section: the message is located, ``path`` is the
    section's key path (``("agent", "world")``, ...)."""

    def __init__(self, message: str, path: KeyPath) -> None:
        super().__init__(message)
        self.path = path


def law_short_names(registry: Registry, law_types: list[str]) -> dict[str, str | None]:
    """Each law's label in option names, as its plugin gives it (``ComponentSpec.short_name``)."""
    known = registry.components("control_law")
    return {t: known[t].spec.short_name if t in known else None for t in law_types}


class Assembler:
    """Builds one condition's components (``agent_config``) through ``registry``.

    Every construction goes through :meth:`build`, which turns a component's refusal into a
    :class:`sopta.ConfigError` naming its key in the config (with ``sources``, the file and
    line too) and checks that the factory built the interface it is named for.

    Args:
        agent_config: the condition's validated agent config.
        registry: where its plugins are looked up.
        config_dir: where relative paths in the config resolve.
        sources: where each key of the agent came from (``ResolvedExperiment.sources``).
        origin: where the config came from, for errors that no key explains.
        cache: with a dict, a section built before with the same context is handed back
            instead of built again (the preflight's: each distinct section is checked once,
            however many conditions share it); None (a run): every call builds.
        errors: with a list, a component that refuses its section is recorded there and
            :meth:`build` gives None, so that the rest is still checked (the preflight reports
            every error of a file); None: the error is raised.
    """

    def __init__(
        self,
        agent_config: Any,
        registry: Registry,
        config_dir: Path,
        *,
        sources: SourceMap | None = None,
        origin: str = "",
        cache: dict[tuple[Any, ...], Any] | None = None,
        errors: list[AssemblyError] | None = None,
    ) -> None:
        self.config = agent_config
        self.registry = registry
        self.config_dir = Path(config_dir)
        self.sources: SourceMap = sources or {}
        self.origin = origin
        self.cache = cache
        self.errors = errors

    # -- one construction --------------------------------------------------------------------
    def build(
        self,
        kind: str,
        section: Any,
        path: KeyPath,
        ctx: BuildContext,
        interface: type | None = None,
    ) -> Any:
        """``registry.build(kind, section, ctx)`` with its errors located at ``path``; with
        ``interface``, a factory that builds something else is refused too."""
        try:
            return self._build(kind, section, path, ctx, interface)
        except AssemblyError as exc:
            if self.errors is None:
                raise
            self.errors.append(exc)
            return None

    def _build(
        self, kind: str, section: Any, path: KeyPath, ctx: BuildContext, interface: type | None
    ) -> Any:
        key = None
        if self.cache is not None:
            key = (kind, section.model_dump_json(), repr(ctx))
            if key in self.cache:
                return self.cache[key]
        fallback = self.sources.get((), self.origin)
        where = _where(self.sources, path, fallback)
        prefix = f"{where}: " if where else ""
        try:
            component = self.registry.build(kind, section, ctx)
        except ConfigFieldError as exc:
            field = (*path, *exc.field.split("."))
            where = _where(self.sources, field, fallback)
            prefix = f"{where}: " if where else ""
            raise AssemblyError(f"{prefix}{dotted(field)}: {exc.detail}", path) from None
        except SoptaError as exc:
            raise AssemblyError(f"{prefix}{dotted(path)}: {exc}", path) from None
        except Exception as exc:  # a plugin's bug: still one clear line, naming the section
            raise AssemblyError(
                f"{prefix}{dotted(path)}: building the {kind} "
                f"{getattr(section, 'type', '?')!r} failed: {type(exc).__name__}: {exc}",
                path,
            ) from exc
        if interface is not None and not isinstance(component, interface):
            raise AssemblyError(
                f"{prefix}{dotted(path)}: {kind} {getattr(section, 'type', '?')!r} did not "
                f"build a sopta.{interface.__name__}",
                path,
            )
        if key is not None and self.cache is not None:
            self.cache[key] = component
        return component

    # -- phase 1 -----------------------------------------------------------------------------
    def world(self, seed: int = 0) -> World:
        ctx = BuildContext(config_dir=self.config_dir, seed=seed)
        return self.build("world", self.config.world, ("agent", "world"), ctx, World)  # type: ignore[no-any-return]

    def _sized(self, world: World, seed: int) -> BuildContext:
        return BuildContext(
            config_dir=self.config_dir, seed=seed, observation_size=world.observation_size
        )

    def feature_learner(self, world: World, seed: int = 0) -> FeatureLearner:
        section = self.config.feature_learner
        ctx = self._sized(world, seed)
        path = ("agent", "feature_learner")
        return self.build("feature_learner", section, path, ctx, FeatureLearner)  # type: ignore[no-any-return]

    def explorer(self, world: World, seed: int = 0) -> Any:
        ctx = self._sized(world, seed)
        return self.build("explorer", self.config.explorer, ("agent", "explorer"), ctx)

    def learn_features(
        self, seed: int, *, recorder: TransitionRecorder | None = None
    ) -> tuple[FeatureLearner, ExplorationReport, World]:
        """Phase 1: explore with primitive actions and train the feature learner; returns the
        features, the explorer's report and the world it walked (built once, here).

        With a ``recorder``, the walk's primitive transitions are recorded too (for control
        laws that learn from them, ``LearnedControlLaw``); the walk itself is the same either
        way."""
        world = self.world(seed)
        learner = self.feature_learner(world, seed)
        explorer = self.explorer(world, seed)
        walked = recorder.wrap(world) if recorder is not None else world
        report = explorer.explore(walked, learner, np.random.default_rng(seed))
        return learner, report, world

    # -- phase 2 -----------------------------------------------------------------------------
    def laws(self, seed: int = 0) -> list[ControlLaw]:
        """The condition's control laws, one instance of each, in order (none: primitives)."""
        actions = self.config.actions
        if actions.type == "primitive":
            return []
        ctx = BuildContext(config_dir=self.config_dir, seed=seed)
        return [
            self.build("control_law", law, ("agent", "actions", "laws", index), ctx, ControlLaw)
            for index, law in enumerate(actions.laws)
        ]

    def options(self, world: World) -> list[Option]:
        """The options over ``world``'s primitives: each primitive alone, or a high-level
        action per primitive running the condition's control laws (each option its own
        instances of them)."""
        actions = self.config.actions
        names = world.action_names
        if actions.type == "primitive":
            return [PrimitiveOption(a, name) for a, name in enumerate(names)]
        law_types = [law.type for law in actions.laws]
        labels = option_names(names, law_types, law_short_names(self.registry, law_types))
        return [ControlLawOption(a, labels[a], self.laws()) for a in range(len(names))]

    def agent(
        self,
        features: FeatureLearner,
        seeds: dict[str, int],
        *,
        world: World | None = None,
        n_features: int | None = None,
        n_states: int | None = None,
    ) -> Agent:
        """Phase 2 set-up: the world (unless given), the options and a fresh learner (and
        place model and causal map) over the learned features.

        ``n_features`` and ``n_states`` default to the features' units now and their largest
        number; the preflight, which has not learned the features, passes the largest for
        both."""
        config = self.config
        if world is None:
            world = self.world(seeds["world"])
        options = self.options(world)
        n_features = features.n_units if n_features is None else n_features
        max_states = features.max_units if n_states is None else n_states

        def sized(seed: int, n_states: int) -> BuildContext:
            return BuildContext(
                config_dir=self.config_dir,
                seed=seed,
                observation_size=world.observation_size,
                n_actions=len(options),
                n_states=n_states,
                n_features=n_features,
            )

        places = None
        if getattr(config, "places", None) is not None:
            view_ctx = sized(seeds["places"], max_states)
            places = self.build(
                "place_model", config.places, ("agent", "places"), view_ctx, PlaceModel
            )
        # the learner's states are the places where there is a topological level
        learner_states = places.n_places if places is not None else max_states
        ctx = sized(seeds["learner"], learner_states)
        learner = self.build("learner", config.learner, ("agent", "learner"), ctx)
        causal_map = None
        if getattr(config, "causal_map", None) is not None:
            causal_map = self.build(
                "causal_map", config.causal_map, ("agent", "causal_map"), ctx, CausalMap
            )
        return Agent(
            world=world,
            features=features,
            learner=learner,
            options=options,
            train_features=bool(config.train_features_during_task),
            n_features=n_features,
            causal_map=causal_map,
            initiation=_initiation_rules(config.actions, learner_states, len(options)),
            places=places,
        )


# -- the same path as functions (tests, plan, bench) -------------------------------------------
def build_world(agent_config: Any, registry: Registry, config_dir: Path, seed: int = 0) -> World:
    return Assembler(agent_config, registry, config_dir).world(seed)


def learn_features(
    agent_config: Any,
    registry: Registry,
    config_dir: Path,
    seed: int,
    *,
    recorder: TransitionRecorder | None = None,
) -> tuple[FeatureLearner, ExplorationReport]:
    """:meth:`Assembler.learn_features` without the walked world."""
    features, report, _ = Assembler(agent_config, registry, config_dir).learn_features(
        seed, recorder=recorder
    )
    return features, report


def build_options(
    agent_config: Any, registry: Registry, world: World, config_dir: Path
) -> list[Option]:
    return Assembler(agent_config, registry, config_dir).options(world)


def build_agent(
    agent_config: Any,
    registry: Registry,
    features: FeatureLearner,
    *,
    config_dir: Path,
    seeds: dict[str, int],
) -> Agent:
    """:meth:`Assembler.agent`: the world, the options and a fresh learner over the features."""
    return Assembler(agent_config, registry, config_dir).agent(features, seeds)


def _initiation_rules(actions: Any, n_states: int, n_options: int) -> tuple[InitiationRule, ...]:
    rules: list[InitiationRule] = []
    if getattr(actions, "block_self_loops", False):
        rules.append(SelfLoopBlocker(n_options))
    limit = getattr(actions, "max_repeats", None)
    if limit is not None:
        rules.append(RepeatLimit(n_states, n_options, limit))
    return tuple(rules)
