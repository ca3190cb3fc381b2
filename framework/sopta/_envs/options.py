"""sopta's options as a Gymnasium env: an SMDP over the learned state.

The paper's phase 2 seen from outside: the agent is in the state the self-organizing map gives
(its winner, or all its activations), chooses one of the options, the option runs to its own
termination through ``OptionContext.step`` (the goal test on every primitive step), and the
learner is told the option's discounted return ``R = sum_i gamma^i r_i`` and its duration ``k``
in primitive steps. Any Gymnasium learner then learns over sopta's features and options.
"""

from __future__ import annotations

import tempfile
import warnings
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from .._base.errors import ConfigError, SoptaError
from .._config.models import ResolvedExperiment, load_experiment
from .._config.registry import Registry
from .._experiment.assembly import Assembler, seeds_for
from .._experiment.jobs import feature_hash, feature_set_of, fit_places, law_key, learn_feature_set
from .._runtime.agent import Agent, learned_laws
from .._runtime.options import OptionContext
from .frames import can_draw, world_frame

__all__ = [
    "OBSERVATIONS",
    "ActivationsObservation",
    "OptionsEnv",
    "PlaceObservation",
    "StateObservation",
    "WinnerObservation",
]


class StateObservation(ABC):
    """What the env shows of the learned state after each option: a space and a value.

    The hook for further levels of the Spatial Semantic Hierarchy: the topological level's
    *place* is one more subclass (:class:`PlaceObservation`), and an instance of any subclass
    may be passed as ``OptionsEnv(..., observation=MyObservation())``.
    """

    #: the name ``OptionsEnv(observation=...)`` accepts
    name: str

    @abstractmethod
    def space(self, agent: Agent) -> spaces.Space[Any]:
        """The observation space, for ``agent``'s learned features."""

    @abstractmethod
    def observe(self, agent: Agent, ctx: OptionContext) -> Any:
        """The observation at ``ctx``'s current sensation (a fresh object each call)."""

    def observe_state(self, agent: Agent, ctx: OptionContext, state: int) -> Any:
        """The observation where the learner's state is ``state`` (the winner, or the place
        of the condition's place model). Default: :meth:`observe`."""
        return self.observe(agent, ctx)


class WinnerObservation(StateObservation):
    """The winning unit: the discrete state of the paper's tabular SARSA(lambda).

    ``Discrete(features.max_units)``, an ``np.int64``.
    """

    name = "winner"

    def space(self, agent: Agent) -> spaces.Space[Any]:
        return spaces.Discrete(agent.features.max_units)

    def observe(self, agent: Agent, ctx: OptionContext) -> Any:
        return np.int64(ctx.winner)


class ActivationsObservation(StateObservation):
    """The activation of every unit, ``-||x - w_i||``: the input of function approximators
    (``State.features``).

    ``Box(-d, 0, (n_features,), float32)`` where ``d`` is the diagonal of the sensor's reading
    box (no two readings are farther apart, nor is a prototype from a reading). A map that grew
    or shrank during the task is cut or padded to ``n_features`` by the agent loop's own
    :meth:`sopta.Agent.activations`.
    """

    name = "activations"

    def space(self, agent: Agent) -> spaces.Space[Any]:
        sensor = agent.world.sensor
        diagonal = (float(sensor.max_value) - float(sensor.min_value)) * np.sqrt(sensor.size)
        n = int(agent.n_features or 0)
        return spaces.Box(low=-np.float32(diagonal), high=0.0, shape=(n,), dtype=np.float32)

    def observe(self, agent: Agent, ctx: OptionContext) -> Any:
        return agent.activations(ctx.observation).astype(np.float32)


class PlaceObservation(StateObservation):
    """The place: the topological level's state (``agent.places``, the condition's place
    model, fitted as ``sopta run`` fits it), ``Discrete(n_places)``, an ``np.int64``. The
    default observation of a condition with a place model."""

    name = "place"

    def space(self, agent: Agent) -> spaces.Space[Any]:
        if agent.places is None:
            raise ConfigError(
                "options env: observation 'place' needs a condition with a place model "
                "(agent.places)"
            )
        return spaces.Discrete(agent.places.n_places)

    def observe(self, agent: Agent, ctx: OptionContext) -> Any:
        raise SoptaError("PlaceObservation: the place is the env's (observe_state)")

    def observe_state(self, agent: Agent, ctx: OptionContext, state: int) -> Any:
        return np.int64(state)


#: the observations ``OptionsEnv(observation=NAME)`` knows
OBSERVATIONS: dict[str, type[StateObservation]] = {
    WinnerObservation.name: WinnerObservation,
    ActivationsObservation.name: ActivationsObservation,
    PlaceObservation.name: PlaceObservation,
}


def _condition(experiment: ResolvedExperiment, condition: str | None, where: str) -> str:
    names = list(experiment.conditions)
    if condition is None:
        if len(names) == 1:
            return names[0]
        raise ConfigError(
            f"{where}: the experiment has conditions {', '.join(names)}; pass condition=NAME"
        )
    if condition not in experiment.conditions:
        raise ConfigError(
            f"{where}: no condition {condition!r}; the experiment has {', '.join(names)}"
        )
    return condition


class OptionsEnv(gymnasium.Env[Any, np.int64]):
    """One condition of an experiment as an SMDP: observation = the learned state, action =
    an option, reward = the option's discounted return, ``info["duration"]`` = its steps.

    Built from an experiment config (the YAML a user runs with ``sopta run``) and a seed, it
    is run ``run`` of that condition: the features are learned exactly as ``sopta run`` learns
    them for that run (the same exploration walk, the same prototypes; control laws that learn
    from the walk are fitted on it), and the options and their initiation rules are the
    condition's. The config's learner is built only for its ``gamma``, the discount per
    primitive step of the reward.

    Args:
        config: path of the experiment file.
        condition: which condition (needed when the file has more than one).
        seed: the experiment's seed (default: the config's ``seed``).
        run: which run's features (seeds depend on (seed, run) as in ``sopta run``).
        overrides: ``key=value`` overrides, as on ``sopta run``'s command line.
        observation: ``"winner"``, ``"activations"``, ``"place"`` or a
            :class:`StateObservation` (default: ``"place"`` where the condition has a place
            model, ``agent.places``, else ``"winner"``).
        render_mode: None or ``"rgb_array"`` (for worlds that implement ``World.draw``).
        registry: where the config's plugins are looked up (default: the installed ones).

    Each ``step(option)`` runs the option until it terminates or the episode ends:

    - reward: ``R = sum_{i<k} gamma^i r_i`` with the config learner's ``gamma``; an
      SMDP learner bootstraps with ``gamma**info["duration"]`` (sopta's SARSA(lambda) does).
    - ``terminated``: the goal was reached; ``truncated``: the world's step cap cut the episode.
    - info: ``duration`` (primitive steps ``k``), ``option`` (its name), ``available`` (whether
      the option was in the initiation set where it was chosen: an option outside it still
      runs, so that learners without masks can be used), ``action_mask`` (the options offered
      in the new state; also :meth:`action_masks`, the method masking learners call),
      ``episode_steps``, ``collisions``; and ``pose``, the simulator's pose: a privilege for
      diagnostics and pictures, not part of the observation.

    ``reset(seed=...)`` seeds the episode's draws; without a seed the episodes draw from one
    generator seeded as ``sopta run`` seeds the run's training episodes, so the same config
    and seed give the same numbers. ``options`` may hold ``random_start`` (bool). A causal map
    in the config is not recorded. A condition with a place model (``agent.places``) is
    honoured as ``sopta run`` runs it: the model is fitted on the same exploration of random
    options, the learner's state (the observation ``"place"``, the initiation rules and the
    action masks) is its place, and ``info`` adds ``place`` and ``view`` (the winner). With
    ``train_features_during_task`` the map keeps learning as the env runs, so an episode is not
    repeatable from its seed alone.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}  # noqa: RUF012 - Gymnasium's API

    def __init__(
        self,
        config: str | Path,
        *,
        condition: str | None = None,
        seed: int | None = None,
        run: int = 0,
        overrides: tuple[str, ...] | list[str] = (),
        observation: str | StateObservation | None = None,
        render_mode: str | None = None,
        registry: Registry | None = None,
    ) -> None:
        where = f"options env {config}"
        experiment = load_experiment(config, tuple(overrides), registry=registry)
        self.condition = _condition(experiment, condition, where)
        if not isinstance(run, int) or isinstance(run, bool) or run < 0:
            raise ConfigError(f"{where}: run must be a non-negative int, got {run!r}")
        base_seed = int(experiment.config.seed if seed is None else seed)
        #: the run's seeds, as ``sopta run`` draws them (``features``, ``world``, ``learner``,
        #: ``evaluation``)
        self.seeds = seeds = seeds_for(base_seed, run)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self.agent = self._assemble(experiment, self.condition, base_seed, run, seeds)
        _warn_about_config(caught, experiment, self.condition)
        if observation is None:
            observation = "place" if self.agent.places is not None else "winner"
        self.observation_kind = _observation(observation, where)
        self.metadata = {
            **type(self).metadata,
            "render_modes": ["rgb_array"] if can_draw(self.agent.world) else [],
        }
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(
                f"{where}: render_mode must be one of {[None, *self.metadata['render_modes']]}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.option_names = tuple(option.name for option in self.agent.options)
        self.observation_space = self.observation_kind.space(self.agent)
        self.action_space = spaces.Discrete(len(self.agent.options))
        self.gamma = float(self.agent.learner.gamma)
        # the run's training episodes draw from this generator in ``sopta run``
        self._np_random = np.random.default_rng(seeds["world"])
        self._where = where
        self._ctx: OptionContext | None = None
        #: the learner's state now: the winner, or the place model's place
        self._here = 0

    @staticmethod
    def _assemble(
        experiment: ResolvedExperiment,
        condition: str,
        seed: int,
        run: int,
        seeds: dict[str, int],
    ) -> Agent:
        registry, config_dir = experiment.registry, experiment.config_dir
        agent_config = experiment.conditions[condition]
        config = experiment.config
        feature_set = feature_set_of(run, config.runs, config.feature_sets)
        feature_seed = seeds_for(seed, feature_set)["features"]
        # the laws fitted beside this feature set: those of every condition that shares it
        own = feature_hash(agent_config.model_dump(mode="json"))
        shared: dict[str, dict[str, Any]] = {}
        for other in experiment.conditions.values():
            dumped = other.model_dump(mode="json")
            if feature_hash(dumped) == own:
                for law in dumped["actions"].get("laws", []):
                    shared[law_key(law)] = law
        assembler = Assembler(
            agent_config,
            registry,
            config_dir,
            sources=experiment.sources.get(condition, {}),
            origin=experiment.origin,
        )
        learned_set = learn_feature_set(assembler, tuple(shared.values()), feature_seed)
        features = learned_set.features
        agent = assembler.agent(features, seeds)
        learned = learned_laws(agent.options)
        if learned:
            laws = agent_config.model_dump(mode="json")["actions"]["laws"]
            with tempfile.TemporaryDirectory(prefix="sopta-options-env-") as tmp:
                saved: dict[str, Path] = {}
                for index, law in learned:
                    key = law_key(laws[index])
                    if key not in saved:
                        saved[key] = Path(tmp) / f"law-{key}.npz"
                        learned_set.laws[key].save(saved[key])
                    law.load(saved[key])
        # the topological level, fitted as the run's task job fits it (same seeds)
        fit_places(agent, agent_config, seeds)
        return agent

    # -- the SMDP --------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        random_start = bool(options.pop("random_start", False))
        if options:
            raise SoptaError(f"{self._where}: unknown reset options {sorted(options)}")
        agent = self.agent
        if random_start:
            first = agent.world.reset(self.np_random, random_start=True)
        else:
            first = agent.world.reset(self.np_random)
        self._ctx = ctx = OptionContext(
            agent.world, agent.features, self.gamma, first, train_features=agent.train_features
        )
        for rule in agent.initiation:
            rule.reset()
        self._here = agent.locate(ctx)
        info: dict[str, Any] = {"action_mask": self.action_masks(), "pose": agent.world.pose}
        if agent.places is not None:
            info.update(place=self._here, view=ctx.winner)
        return self.observation_kind.observe_state(agent, ctx, self._here), info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        ctx = self._ctx
        if ctx is None or ctx.done:
            raise SoptaError(f"{self._where}: the episode is over (or not begun); call reset()")
        option = int(action)
        if not 0 <= option < len(self.agent.options):
            raise SoptaError(
                f"{self._where}: action must be an option 0..{len(self.agent.options) - 1}, "
                f"got {action!r}"
            )
        available = bool(self.action_masks()[option])
        ctx.begin_option()
        self.agent.options[option].execute(ctx)
        if ctx.steps == 0:
            raise SoptaError(f"option {self.option_names[option]!r} ended without taking a step")
        before, self._here = self._here, self.agent.locate(ctx, option)
        for rule in self.agent.initiation:
            rule.update(before, option, self._here)
        info = {
            "duration": ctx.steps,
            "option": self.option_names[option],
            "available": available,
            "action_mask": self.action_masks(),
            "episode_steps": ctx.episode_steps,
            "collisions": ctx.collisions,
            "pose": self.agent.world.pose,
        }
        if self.agent.places is not None:
            info.update(place=self._here, view=ctx.winner)
        return (
            self.observation_kind.observe_state(self.agent, ctx, self._here),
            float(ctx.reward),
            bool(ctx.terminated),
            bool(ctx.truncated),
            info,
        )

    def action_masks(self) -> np.ndarray:
        """The options offered in the current state (its initiation sets): a bool array."""
        n = len(self.agent.options)
        if self._ctx is None:
            return np.ones(n, dtype=bool)
        offered = self.agent.offered(self._here)
        return np.ones(n, dtype=bool) if offered is None else offered.astype(bool, copy=True)

    def render(self) -> np.ndarray | None:  # type: ignore[override]
        if self.render_mode != "rgb_array":
            return None
        return world_frame(self.agent.world)


def _warn_about_config(
    caught: list[warnings.WarningMessage], experiment: ResolvedExperiment, condition: str
) -> None:
    """Warnings raised while the env learned its features and built its agent (low
    exploration coverage, say) are about the config: shown at the config's ``agent`` line,
    not at a line of sopta or of a plugin (the command line does the same)."""
    where = experiment.sources.get(condition, {}).get(("agent",)) or ""
    file, _, line = where.rpartition(":")
    if not file or not line.isdigit():
        file, line = str(experiment.path or experiment.origin or "<config>"), "1"
    for warning in caught:
        warnings.warn_explicit(
            warning.message, warning.category, filename=file, lineno=int(line), module="sopta"
        )


def _observation(observation: str | StateObservation, where: str) -> StateObservation:
    if isinstance(observation, StateObservation):
        return observation
    if observation not in OBSERVATIONS:
        raise ConfigError(
            f"{where}: observation must be one of {', '.join(OBSERVATIONS)} or a "
            f"sopta.envs.StateObservation, got {observation!r}"
        )
    return OBSERVATIONS[observation]()
