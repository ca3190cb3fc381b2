"""The jobs of an experiment: module-level functions, so they travel to worker processes and Ray
tasks, and depend only on the config and a seed.

1. feature jobs: one per (feature set, run) -- explore and train the feature learner, save it;
   conditions whose world, explorer and feature learner are identical share it (the paper used
   the same feature set for both conditions). When a condition's options use a control law
   that learns from the walk (``LearnedControlLaw``), the walk's transitions are recorded, the
   law is fitted on them once the features are learned, and saved beside the features:
   ``features/<hash>/run-<r>.law-<key>.npz`` with its fit report ``run-<r>.law-<key>.json``
   (``key``: the hash of the law's config), both written before the feature report, so a
   feature set counts as done only with its laws;
2. task jobs: one per (condition, run) -- load the features (and fitted laws), learn the task
   for ``episodes`` episodes, log every episode, evaluate greedily, save the policy, write
   result.json last.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._agent import build_agent, learn_features, learned_laws, run_episode, seeds_for
from ._config import build_models, config_hash
from ._errors import SoptaError
from ._experience import TransitionRecorder
from ._interfaces import BuildContext, FeatureLearner, LearnedControlLaw
from ._registry import Registry, get_registry
from ._store import EpisodeLog, ResultsStore, read_json, write_json

__all__ = [
    "FeatureJob",
    "TaskJob",
    "feature_hash",
    "feature_job",
    "law_file",
    "law_key",
    "law_report_file",
    "load_features",
    "task_job",
]


def feature_hash(agent: dict[str, Any]) -> str:
    """Identity of a feature set: the parts of an agent that learning the features depends on."""
    return config_hash({k: agent[k] for k in ("world", "explorer", "feature_learner")})


def law_key(law: dict[str, Any]) -> str:
    """Identity of a fitted control law within a feature set: the hash of its config."""
    return config_hash(law)


def law_file(store: ResultsStore, feature_hash: str, run: int, key: str) -> Path:
    return store.feature_file(feature_hash, run).with_name(f"run-{run}.law-{key}.npz")


def law_report_file(store: ResultsStore, feature_hash: str, run: int, key: str) -> Path:
    return store.feature_file(feature_hash, run).with_name(f"run-{run}.law-{key}.json")


@dataclass(frozen=True)
class FeatureJob:
    out: str
    feature_hash: str
    run: int
    seed: int
    agent: dict[str, Any]
    config_dir: str
    plugins: list[str] | None
    #: control-law configs of every condition sharing this feature set (those that learn from
    #: the walk are fitted here)
    laws: tuple[dict[str, Any], ...] = ()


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
    agent: dict[str, Any]
    config_dir: str
    plugins: list[str] | None


def _worker_setup(plugins: list[str] | None, agent: dict[str, Any]) -> tuple[Registry, Any]:
    registry = get_registry(plugins)
    agent_config = build_models(registry).agent.model_validate(agent)
    return registry, agent_config


def load_features(registry: Registry, agent_config: Any, path: Path) -> FeatureLearner:
    component = registry.get("feature_learner", agent_config.feature_learner.type)
    if component.spec.load is None:
        raise SoptaError(f"feature learner {component.name!r} cannot load saved features")
    features = component.spec.load(path)
    if not isinstance(features, FeatureLearner):
        raise SoptaError(f"{path}: loading did not give a FeatureLearner")
    return features


def _laws_to_fit(
    registry: Registry, laws: tuple[dict[str, Any], ...], config_dir: Path, seed: int
) -> dict[str, LearnedControlLaw]:
    """The learned control laws among ``laws``, built, by key."""
    learned: dict[str, LearnedControlLaw] = {}
    for law in laws:
        model = registry.get("control_law", law["type"]).spec.config_model.model_validate(law)
        built = registry.build("control_law", model, BuildContext(config_dir=config_dir, seed=seed))
        if isinstance(built, LearnedControlLaw):
            learned[law_key(law)] = built
    return learned


def _recorder_for(laws: dict[str, LearnedControlLaw]) -> TransitionRecorder | None:
    if not laws:
        return None
    wanted = [law.max_transitions for law in laws.values()]
    return TransitionRecorder(None if None in wanted else max(w for w in wanted if w))


def feature_job(job: FeatureJob) -> dict[str, Any]:
    registry, agent_config = _worker_setup(job.plugins, job.agent)
    store = ResultsStore(Path(job.out))
    seeds = seeds_for(job.seed, job.run)
    start = time.perf_counter()
    laws = _laws_to_fit(registry, job.laws, Path(job.config_dir), seeds["features"])
    recorder = _recorder_for(laws)
    features, report = learn_features(
        agent_config, registry, Path(job.config_dir), seeds["features"], recorder=recorder
    )
    features.save(store.feature_file(job.feature_hash, job.run))
    fits: dict[str, Any] = {}
    for key, law in laws.items():
        assert recorder is not None
        fit_start = time.perf_counter()
        # a generator of its own per law: fitting one law never changes another's numbers
        rng = np.random.default_rng([seeds["features"], int(key[:8], 16)])
        fit = law.fit(recorder.transitions(), features, rng)
        law.save(law_file(store, job.feature_hash, job.run, key))
        fits[key] = {**fit, "fit_wall_s": time.perf_counter() - fit_start}
        write_json(law_report_file(store, job.feature_hash, job.run, key), fits[key])
    info = {
        "run": job.run,
        "steps": report.steps,
        "restarts": report.restarts,
        "collisions": report.collisions,
        "coverage": report.coverage,
        "warnings": list(report.warnings),
        "units": features.n_units,
        "quantization_error": None,
        "control_law_fits": fits,
        "wall_s": time.perf_counter() - start,
    }
    write_json(store.feature_report_file(job.feature_hash, job.run), info)
    return info


def task_job(job: TaskJob) -> dict[str, Any]:
    registry, agent_config = _worker_setup(job.plugins, job.agent)
    store = ResultsStore(Path(job.out))
    seeds = seeds_for(job.seed, job.run)
    start = time.perf_counter()
    features = load_features(registry, agent_config, store.feature_file(job.feature_hash, job.run))
    agent = build_agent(
        agent_config, registry, features, config_dir=Path(job.config_dir), seeds=seeds
    )
    fits = _load_laws(store, job, agent.options)
    run_dir = store.reset_run(job.condition, job.run)
    rng = np.random.default_rng(seeds["world"])
    returns = []
    with EpisodeLog(store.episodes_file(job.condition, job.run)) as log:
        for episode in range(job.episodes):
            record = run_episode(agent, rng, episode=episode)
            returns.append(record.ret)
            log.append(record.row())
    greedy: dict[str, Any] | None = None
    if job.greedy:
        record = run_episode(
            agent, np.random.default_rng(seeds["evaluation"]), learn=False, record=True
        )
        greedy = {
            "ret": record.ret,
            "reached_goal": record.reached_goal,
            "decisions": record.decisions,
            "steps": record.steps,
            "collisions": record.collisions,
            "peeks": record.peeks,
        }
        write_json(
            run_dir / "greedy.json",
            {
                **greedy,
                "trajectory": record.trajectory,
                "option_starts": record.option_starts,
                "options": record.option_names,
            },
        )
    suffix = getattr(agent.learner, "file_suffix", ".npz")
    agent.learner.save(run_dir / f"policy{suffix}")
    window = returns[-job.final_window :]
    result = {
        "condition": job.condition,
        "run": job.run,
        "episodes": job.episodes,
        "final_return": float(np.mean(window)),
        "greedy": greedy,
        "control_law_fits": fits,
        "wall_s": time.perf_counter() - start,
    }
    write_json(store.result_file(job.condition, job.run), result)
    return result


def _load_laws(store: ResultsStore, job: TaskJob, options: list[Any]) -> dict[str, Any]:
    """Restore every learned control law of the options from the feature set's fitted file;
    return their fit reports by key."""
    fits: dict[str, Any] = {}
    laws = job.agent["actions"].get("laws", [])
    for index, law in learned_laws(options):
        key = law_key(laws[index])
        path = law_file(store, job.feature_hash, job.run, key)
        if not path.is_file():
            raise SoptaError(
                f"{path}: control law {laws[index]['type']!r} of condition {job.condition!r} "
                "was not fitted with the features of this run (the feature set was learned "
                "without it); rerun into a new --out"
            )
        law.load(path)
        if key not in fits:
            fits[key] = read_json(law_report_file(store, job.feature_hash, job.run, key))
    return fits
