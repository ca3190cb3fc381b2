"""The jobs of an experiment: module-level functions, so they travel to worker processes and Ray
tasks, and depend only on the config and a seed.

1. feature jobs: one per feature set -- explore and train the feature learner, save it;
   conditions whose world, explorer and feature learner are identical share it (the paper used
   the same feature set for both conditions). When a condition's options use a control law
   that learns from the walk (``LearnedControlLaw``), the walk's transitions are recorded, the
   law is fitted on them once the features are learned, and saved beside the features:
   ``features/<hash>/set-<k>.law-<key>.npz`` (``key``: the hash of the law's config), its fit
   report inside the feature set's report;
2. task jobs: one per (condition, run) -- load the features (and fitted laws), learn the task
   for ``episodes`` episodes, log every episode, evaluate greedily, save the policy.

A job writes only into its own attempt (temporary feature and law files, an attempt directory)
and returns the sha256 of what it wrote; the driver, which holds the results directory's lock,
checks and commits it (see ``_store``). A failing job says which job it was.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._analysis.diagnostics import feature_quality
from .._analysis.places import place_quality, split_held_out
from .._base.errors import SoptaError
from .._config.models import build_models, config_hash
from .._config.registry import Registry, get_registry
from .._runtime.agent import explore_views, learned_laws, run_episode
from .._runtime.compiled import episode_path
from .._runtime.experience import TransitionRecorder
from .._runtime.interfaces import BuildContext, ExplorationReport, FeatureLearner, World
from .._runtime.memory import ArrivalMemory
from .._runtime.options import LearnedControlLaw
from .._runtime.places import PlaceModel, ViewEpisode
from .assembly import Assembler, seeds_for
from .preflight import verify_input_digests
from .store import EpisodeLog, ResultsStore, file_sha256, read_json, write_json
from .trajectories import save_trajectory, trajectory_name

__all__ = [
    "MEMORY_FILE",
    "PLACES_FILE",
    "FeatureJob",
    "FeatureSet",
    "TaskJob",
    "feature_hash",
    "feature_job",
    "feature_set_of",
    "fit_places",
    "fit_law",
    "law_file",
    "law_key",
    "learn_feature_set",
    "load_features",
    "load_fitted_laws",
    "load_memory",
    "load_places",
    "saves_places",
    "laws_to_fit",
    "recorder_for",
    "task_job",
]


#: a run's arrival memory (``ArrivalMemory``) and fitted place model, beside its causal map
MEMORY_FILE = "memory.npz"
PLACES_FILE = "places.npz"

#: mixed into the feature seed for the feature-quality probe
_PROBE_STREAM = 0x9B0BE


def feature_hash(agent: dict[str, Any]) -> str:
    """Identity of a feature set: the parts of an agent that learning the features depends on."""
    return config_hash({k: agent[k] for k in ("world", "explorer", "feature_learner")})


def feature_set_of(run: int, runs: int, feature_sets: int | None) -> int:
    """The feature set task run ``run`` uses: runs are spread over the sets in contiguous
    blocks of ``runs / feature_sets`` (set k serves runs k*b .. k*b+b-1); with one feature set
    per run (``feature_sets`` None) run r uses set r."""
    if feature_sets is None:
        return run
    return run // (runs // feature_sets)


def law_key(law: dict[str, Any]) -> str:
    """Identity of a fitted control law within a feature set: the hash of its config."""
    return config_hash(law)


def law_name(key: str) -> str:
    """The suffix of a fitted law's file beside its feature set's (``set-<k>.<suffix>``)."""
    return f"law-{key}.npz"


def law_file(store: ResultsStore, feature_hash: str, feature_set: int, key: str) -> Path:
    return store.feature_companion_file(feature_hash, feature_set, law_name(key))


@dataclass(frozen=True)
class FeatureJob:
    """Learn feature set ``feature_set``: its seeds are those of run ``feature_set``, so that with
    one feature set per run the numbers are those of the run's own features."""

    out: str
    feature_hash: str
    feature_set: int
    seed: int
    agent: dict[str, Any]
    config_dir: str
    plugins: list[str] | None
    #: names this try's temporary feature file; committed by the driver
    attempt: str = ""
    #: sha256 of the input files (maps, ...), re-checked before the job reads them
    inputs: dict[str, dict[str, str]] = field(default_factory=dict)
    #: the conditions that use this feature set (for messages)
    conditions: tuple[str, ...] = ()
    #: control-law configs of every condition sharing this feature set (those that learn from
    #: the walk are fitted here)
    laws: tuple[dict[str, Any], ...] = ()

    @property
    def label(self) -> str:
        used = f", used by {', '.join(self.conditions)}" if self.conditions else ""
        return f"feature job (features {self.feature_hash}, feature set {self.feature_set}{used})"


@dataclass(frozen=True)
class TaskJob:
    out: str
    condition: str
    feature_hash: str
    run: int
    seed: int
    episodes: int
    final_window: int
    greedy: bool
    feature_set: int
    agent: dict[str, Any]
    config_dir: str
    plugins: list[str] | None
    #: names this try's attempt directory; committed by the driver
    attempt: str = ""
    inputs: dict[str, dict[str, str]] = field(default_factory=dict)
    #: a greedy episode after every this many training episodes (None: only at the end)
    greedy_every: int | None = None
    #: greedy episodes after training, and where they start ("start" or "random")
    greedy_episodes: int = 1
    greedy_starts: str = "start"
    #: the episode loop (the experiment's ``compiled``: "auto" or "off"; the same numbers)
    compiled: str = "auto"
    #: the episodes whose every step is kept (``greedy`` and training episode numbers)
    keep_trajectories: tuple[int | str, ...] = ()

    @property
    def label(self) -> str:
        return f"task job (condition {self.condition!r}, run {self.run})"


def _worker_setup(job: FeatureJob | TaskJob) -> tuple[Registry, Any]:
    verify_input_digests(job.inputs, "while the experiment was running")
    registry = get_registry(job.plugins)
    agent_config = build_models(registry).agent.model_validate(job.agent)
    return registry, agent_config


def _named(job: FeatureJob | TaskJob, run: Any) -> dict[str, Any]:
    """Run a job; any failure says which job it was (every runner shows this message)."""
    try:
        return dict(run(job))
    except SoptaError as exc:
        raise SoptaError(f"{job.label}: {exc}") from exc
    except Exception as exc:
        raise SoptaError(f"{job.label}: {type(exc).__name__}: {exc}") from exc


def load_features(registry: Registry, agent_config: Any, path: Path) -> FeatureLearner:
    component = registry.get("feature_learner", agent_config.feature_learner.type)
    if component.spec.load is None:
        raise SoptaError(f"feature learner {component.name!r} cannot load saved features")
    features = component.spec.load(path)
    if not isinstance(features, FeatureLearner):
        raise SoptaError(f"{path}: loading did not give a FeatureLearner")
    return features


def laws_to_fit(
    registry: Registry, laws: tuple[dict[str, Any], ...], config_dir: Path, seed: int
) -> dict[str, LearnedControlLaw]:
    """The learned control laws among ``laws`` (control-law configs as dicts), built, by key."""
    learned: dict[str, LearnedControlLaw] = {}
    for law in laws:
        model = registry.get("control_law", law["type"]).spec.config_model.model_validate(law)
        ctx = BuildContext(config_dir=config_dir, seed=seed)
        built = Assembler(None, registry, config_dir).build(
            "control_law", model, ("agent", "actions", "laws"), ctx
        )
        if isinstance(built, LearnedControlLaw):
            learned[law_key(law)] = built
    return learned


def recorder_for(laws: dict[str, LearnedControlLaw]) -> TransitionRecorder | None:
    """A recorder of the exploration walk long enough for every law (None: no law learns)."""
    if not laws:
        return None
    wanted = [law.max_transitions for law in laws.values()]
    return TransitionRecorder(None if None in wanted else max(w for w in wanted if w))


def fit_law(
    law: LearnedControlLaw,
    key: str,
    recorder: TransitionRecorder,
    features: FeatureLearner,
    seed: int,
) -> dict[str, Any]:
    """Fit ``law`` (key ``key``) on the recorded walk; return its fit report."""
    # a generator of its own per law: fitting one law never changes another's numbers
    rng = np.random.default_rng([seed, int(key[:8], 16)])
    return law.fit(recorder.transitions(), features, rng)


def feature_job(job: FeatureJob) -> dict[str, Any]:
    """Explore and train the feature learner; save it to this attempt's file."""
    return _named(job, _feature_job)


@dataclass
class FeatureSet:
    """A learned feature set: the features, the explorer's report, the world it walked, and
    every control law that learns from the walk, fitted on it (by key, with its fit report)."""

    features: FeatureLearner
    report: ExplorationReport
    world: World
    laws: dict[str, LearnedControlLaw]
    fits: dict[str, dict[str, Any]]


def learn_feature_set(
    assembler: Assembler, laws: tuple[dict[str, Any], ...], seed: int
) -> FeatureSet:
    """Explore and train the assembler's feature learner (seed ``seed``), recording the walk
    for the learned control laws among ``laws`` and fitting them on it: what a feature job
    does, and what ``sopta.envs.OptionsEnv`` does for its run."""
    fitting = laws_to_fit(assembler.registry, laws, assembler.config_dir, seed)
    recorder = recorder_for(fitting)
    features, report, world = assembler.learn_features(seed, recorder=recorder)
    fits: dict[str, dict[str, Any]] = {}
    for key, law in fitting.items():
        assert recorder is not None
        fit_start = time.perf_counter()
        fit = fit_law(law, key, recorder, features, seed)
        fits[key] = {**fit, "fit_wall_s": time.perf_counter() - fit_start}
    return FeatureSet(features, report, world, fitting, fits)


def _feature_job(job: FeatureJob) -> dict[str, Any]:
    registry, agent_config = _worker_setup(job)
    store = ResultsStore(Path(job.out))
    seeds = seeds_for(job.seed, job.feature_set)
    start = time.perf_counter()
    assembler = Assembler(agent_config, registry, Path(job.config_dir))
    learned = learn_feature_set(assembler, job.laws, seeds["features"])
    features, report = learned.features, learned.report
    if job.attempt:
        target = store.feature_attempt_file(job.feature_hash, job.feature_set, job.attempt)
    else:
        target = store.feature_file(job.feature_hash, job.feature_set)
    features.save(target)
    companions: dict[str, str] = {}
    for key, law in learned.laws.items():
        path = store.feature_companion_file(
            job.feature_hash, job.feature_set, law_name(key), attempt=job.attempt
        )
        law.save(path)
        companions[law_name(key)] = file_sha256(path)
    # the features as a map of the world's sensations, probed at random free poses of the
    # world the walk explored (its own stream, the world's noise reseeded from it too: the
    # probe changes nothing the task runs draw, and the walk changes nothing the probe draws)
    probe = np.random.default_rng([seeds["features"], _PROBE_STREAM])
    learned.world.reset(probe)
    quality = feature_quality(learned.world, features, probe)
    info = {
        "feature_set": job.feature_set,
        "steps": report.steps,
        "restarts": report.restarts,
        "collisions": report.collisions,
        "coverage": report.coverage,
        "warnings": list(report.warnings),
        "units": features.n_units,
        "max_units": features.max_units,
        "quantization_error": quality.quantization_error,
        "units_used": quality.units_used,
        "probe_samples": quality.samples,
        "control_law_fits": learned.fits,
        "companions": companions,
        "wall_s": time.perf_counter() - start,
        "sha256": file_sha256(target),
    }
    if not job.attempt:
        write_json(store.feature_report_file(job.feature_hash, job.feature_set), info)
    return info


def task_job(job: TaskJob) -> dict[str, Any]:
    """Learn the task over the run's features; log, evaluate and save into this attempt's
    directory, and return the result with the sha256 of every file written."""
    return _named(job, _task_job)


def _task_job(job: TaskJob) -> dict[str, Any]:
    registry, agent_config = _worker_setup(job)
    store = ResultsStore(Path(job.out))
    seeds = seeds_for(job.seed, job.run)
    start = time.perf_counter()
    features = load_features(
        registry, agent_config, store.feature_file(job.feature_hash, job.feature_set)
    )
    agent = Assembler(agent_config, registry, Path(job.config_dir)).agent(features, seeds)
    agent.compiled = job.compiled
    fits = _load_laws(store, job, agent.options)
    explored, places_fit = fit_places(agent, agent_config, seeds)
    with_views = agent_config.actions.type == "options"
    if with_views:  # what the robot remembers of its states: sopta plan navigates by it
        n_states = agent.places.n_places if agent.places is not None else features.max_units
        agent.memory = ArrivalMemory(n_states, len(agent.options), seed=seeds["evaluation"])
    views: list[Any] = []
    refits: list[dict[str, Any]] = []
    refit_every = agent_config.places_refit_every if agent.places is not None else None
    attempt = job.attempt or "direct"
    run_dir = store.begin_run(job.condition, job.run, attempt)
    rng = np.random.default_rng(seeds["world"])
    returns = []
    files: dict[str, str] = {}
    curve = _GreedyCurve(job.greedy_every, seeds["evaluation"], start)
    # recording an episode's steps changes none of its numbers (the same draws, in order)
    kept = {k for k in job.keep_trajectories if k != "greedy"}
    with EpisodeLog(run_dir / "episodes.csv") as log:
        for episode in range(job.episodes):
            keep = episode in kept
            record = run_episode(agent, rng, episode=episode, views=with_views, record=keep)
            if keep:
                save_trajectory(run_dir / trajectory_name(episode), record, episode)
                files[trajectory_name(episode)] = file_sha256(run_dir / trajectory_name(episode))
            if record.views is not None:
                views.append(record.views)
            returns.append(record.ret)
            log.append(record.row())
            if refit_every and (episode + 1) % refit_every == 0 and episode + 1 < job.episodes:
                refits.append(_refit_places(agent, explored, views, seeds["places"], episode + 1))
            curve.after(episode + 1, agent)
    files["episodes.csv"] = log.sha256
    greedy: dict[str, Any] | None = None
    evaluation: dict[str, Any] | None = None
    if job.greedy:
        random_start = job.greedy_starts == "random"
        record = run_episode(
            agent,
            np.random.default_rng(seeds["evaluation"]),
            learn=False,
            record=True,
            random_start=random_start,
        )
        greedy = _greedy_outcome(record)
        write_json(
            run_dir / "greedy.json",
            {
                **greedy,
                "trajectory": record.trajectory,
                "option_starts": record.option_starts,
                "options": record.option_names,
                "winners": record.winners,
            },
        )
        files["greedy.json"] = file_sha256(run_dir / "greedy.json")
        if "greedy" in job.keep_trajectories:
            save_trajectory(run_dir / trajectory_name("greedy"), record, "greedy")
            files[trajectory_name("greedy")] = file_sha256(run_dir / trajectory_name("greedy"))
        evaluation = {
            "starts": job.greedy_starts,
            "episodes": [
                greedy,
                *_more_greedy_episodes(
                    agent, seeds["evaluation"], job.greedy_episodes, random_start
                ),
            ],
        }
    suffix = getattr(agent.learner, "file_suffix", ".npz")
    agent.learner.save(run_dir / f"policy{suffix}")
    files[f"policy{suffix}"] = file_sha256(run_dir / f"policy{suffix}")
    if agent.causal_map is not None:
        agent.causal_map.save(run_dir / "causal_map.npz")
        files["causal_map.npz"] = file_sha256(run_dir / "causal_map.npz")
    if agent.memory is not None:
        agent.memory.save(run_dir / MEMORY_FILE)
        files[MEMORY_FILE] = file_sha256(run_dir / MEMORY_FILE)
    if agent.places is not None and saves_places(agent.places):
        # the fitted place model: the saved policy and map are indexed by its places
        agent.places.save(run_dir / PLACES_FILE)
        files[PLACES_FILE] = file_sha256(run_dir / PLACES_FILE)
    quality = None
    if with_views:
        quality = place_quality(
            agent.causal_map,
            views,
            n_views=agent.features.max_units,
            n_options=len(agent.options),
            places=agent.places,
            explored=explored,
        )
    if places_fit is not None and refits:
        places_fit["refits"] = refits
    window = returns[-job.final_window :]
    result = {
        "condition": job.condition,
        "run": job.run,
        "episodes": job.episodes,
        "feature_set": job.feature_set,
        "final_return": float(np.mean(window)),
        "greedy": greedy,
        "greedy_episodes": evaluation,
        "control_law_fits": fits,
        "places_fit": places_fit,
        "place_quality": quality,
        "greedy_curve": curve.as_dict(),
        "episode_path": episode_path(agent),
        "wall_s": time.perf_counter() - start,
        "episodes_rows": log.rows,
        "files": files,
    }
    if not job.attempt:
        store.commit_run(job.condition, job.run, attempt, result)
    return result


def _refit_places(
    agent: Any, explored: list[Any], views: list[Any], seed: int, episodes: int
) -> dict[str, Any]:
    """The place model refits after ``episodes`` task episodes, on the exploration and the
    task episodes the place-quality measure does not hold out (its own stream per refit)."""
    start = time.perf_counter()
    task, _ = split_held_out(views)
    report = agent.places.refit(explored, task, np.random.default_rng([seed, episodes]))
    return {
        "episode": episodes,
        "report": report,
        "task_episodes": len(task),
        "wall_s": time.perf_counter() - start,
    }


#: the stream of the greedy episodes after the first (a list of three seeds: no greedy-curve
#: evaluation, seeded [evaluation, episodes], draws the same numbers)
_GREEDY_STREAM = 0


def _greedy_outcome(record: Any) -> dict[str, Any]:
    return {
        "ret": record.ret,
        "reached_goal": record.reached_goal,
        "decisions": record.decisions,
        "steps": record.steps,
        "collisions": record.collisions,
        "peeks": record.peeks,
    }


def _more_greedy_episodes(
    agent: Any, seed: int, episodes: int, random_start: bool
) -> list[dict[str, Any]]:
    """Greedy episodes 1 .. episodes-1 (the first is recorded apart), each from a generator of
    its own: from the world's start they differ only where the world or the learner draws from
    it (sensor noise, ties); from random starts each starts at its own random free pose."""
    return [
        _greedy_outcome(
            run_episode(
                agent,
                np.random.default_rng([seed, _GREEDY_STREAM, i]),
                learn=False,
                random_start=random_start,
            )
        )
        for i in range(1, episodes)
    ]


class _GreedyCurve:
    """Greedy episodes during training: after every ``every`` training episodes one episode
    of the greedy policy, from a generator of its own per evaluation (so it changes no
    training number: it learns nothing, records nothing in the causal map, and the training
    episodes re-seed the world at their own reset); when it first reached the goal, in
    training episodes and wall-clock seconds since the task job started."""

    def __init__(self, every: int | None, seed: int, start: float) -> None:
        self.every, self.seed, self.start = every, seed, start
        self.points: list[dict[str, Any]] = []
        self.first_episode: int | None = None
        self.first_wall_s: float | None = None

    def after(self, episodes: int, agent: Any) -> None:
        if self.every is None or episodes % self.every:
            return
        record = run_episode(agent, np.random.default_rng([self.seed, episodes]), learn=False)
        self.points.append(
            {
                "episodes": episodes,
                "reached_goal": record.reached_goal,
                "decisions": record.decisions,
                "steps": record.steps,
            }
        )
        if record.reached_goal and self.first_episode is None:
            self.first_episode = episodes
            self.first_wall_s = time.perf_counter() - self.start

    def as_dict(self) -> dict[str, Any] | None:
        if self.every is None:
            return None
        return {
            "every": self.every,
            "points": self.points,
            "first_goal_episode": self.first_episode,
            "first_goal_wall_s": self.first_wall_s,
        }


def _load_laws(store: ResultsStore, job: TaskJob, options: list[Any]) -> dict[str, Any]:
    return load_fitted_laws(
        store, job.agent, job.feature_hash, job.feature_set, options, job.condition
    )


def load_causal_map(registry: Registry, path: Path) -> Any:
    """Load a saved causal map with the loader of the plugin that wrote it."""
    from .._base.state_io import state_component
    from .._runtime.causal_map import CausalMap

    name = state_component(path, kind="causal_map")  # the header only: the loader reads once
    component = registry.get("causal_map", name)
    if component.spec.load is None:
        raise SoptaError(f"{path}: causal map {name!r} cannot be loaded (its plugin has no loader)")
    causal_map = component.spec.load(path)
    if not isinstance(causal_map, CausalMap):
        raise SoptaError(f"{path}: loading did not give a sopta.CausalMap")
    return causal_map


def load_fitted_laws(
    store: ResultsStore,
    agent: dict[str, Any],
    feature_hash: str,
    feature_set: int,
    options: list[Any],
    condition: str,
) -> dict[str, Any]:
    """Restore every learned control law of the options from the feature set's fitted file;
    return their fit reports (from the feature set's report) by key."""
    fits: dict[str, Any] = {}
    laws = agent["actions"].get("laws", [])
    learned = learned_laws(options)
    if not learned:
        return fits
    report = read_json(store.feature_report_file(feature_hash, feature_set))
    for index, law in learned:
        key = law_key(laws[index])
        path = law_file(store, feature_hash, feature_set, key)
        if not path.is_file():
            raise SoptaError(
                f"{path}: control law {laws[index]['type']!r} of condition {condition!r} "
                "was not fitted with the features of this run (the feature set was learned "
                "without it); rerun into a new --out"
            )
        law.load(path)
        if key not in fits:
            fits[key] = (report.get("control_law_fits") or {}).get(key)
    return fits


def fit_places(
    agent: Any, agent_config: Any, seeds: dict[str, int]
) -> tuple[list[ViewEpisode], dict[str, Any] | None]:
    """The topological level learns before the task: random options from the world's start
    (``agent.place_exploration_episodes``, the run's ``places`` stream), then the place
    model's fit. Returns the explored episodes and the fit report (None without a place
    model)."""
    if agent.places is None:
        return [], None
    fit_start = time.perf_counter()
    explore_rng = np.random.default_rng(seeds["places"])
    explored = explore_views(agent, explore_rng, agent_config.place_exploration_episodes)
    report = {
        **agent.places.fit(explored, explore_rng),
        "episodes": len(explored),
        "executions": int(sum(e.executions for e in explored)),
        "steps": int(sum(int(e.steps.sum()) for e in explored)),
        "wall_s": time.perf_counter() - fit_start,
    }
    return explored, report


def saves_places(places: PlaceModel) -> bool:
    """Whether the place model can be saved (it overrides ``PlaceModel.save``)."""
    return type(places).save is not PlaceModel.save


def load_places(registry: Registry, name: str, path: Path) -> PlaceModel:
    """Load a run's saved place model with the loader of plugin ``name`` (the config's
    ``agent.places.type``)."""
    component = registry.get("place_model", name)
    if component.spec.load is None:
        raise SoptaError(
            f"{path}: place model {name!r} cannot be loaded (its plugin has no loader)"
        )
    places = component.spec.load(path)
    if not isinstance(places, PlaceModel):
        raise SoptaError(f"{path}: loading did not give a sopta.PlaceModel")
    return places


def load_memory(path: Path) -> ArrivalMemory:
    """A run's arrival memory (``memory.npz``)."""
    return ArrivalMemory.load(path)
