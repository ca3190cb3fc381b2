"""The jobs of an experiment: module-level functions, so they travel to worker processes and Ray
tasks, and depend only on the config and a seed.

1. feature jobs: one per (feature set, run) -- explore and train the feature learner, save it;
   conditions whose world, explorer and feature learner are identical share it (the paper used
   the same feature set for both conditions);
2. task jobs: one per (condition, run) -- load the features, learn the task for ``episodes``
   episodes, log every episode, evaluate greedily, save the policy, write result.json last.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._agent import build_agent, build_world, learn_features, run_episode, seeds_for
from ._config import build_models, config_hash
from ._diagnostics import feature_quality
from ._errors import SoptaError
from ._interfaces import FeatureLearner
from ._registry import Registry, get_registry
from ._store import EpisodeLog, ResultsStore, write_json

__all__ = [
    "FeatureJob",
    "TaskJob",
    "feature_hash",
    "feature_job",
    "feature_set_of",
    "load_features",
    "task_job",
]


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


def feature_job(job: FeatureJob) -> dict[str, Any]:
    registry, agent_config = _worker_setup(job.plugins, job.agent)
    store = ResultsStore(Path(job.out))
    seeds = seeds_for(job.seed, job.feature_set)
    start = time.perf_counter()
    features, report = learn_features(
        agent_config, registry, Path(job.config_dir), seeds["features"]
    )
    features.save(store.feature_file(job.feature_hash, job.feature_set))
    # the features as a map of the world's sensations, probed at random free poses (its own
    # stream: the probe changes nothing the task runs draw)
    world = build_world(agent_config, registry, Path(job.config_dir), seeds["features"])
    quality = feature_quality(
        world, features, np.random.default_rng([seeds["features"], _PROBE_STREAM])
    )
    info = {
        "feature_set": job.feature_set,
        "steps": report.steps,
        "restarts": report.restarts,
        "collisions": report.collisions,
        "coverage": report.coverage,
        "warnings": list(report.warnings),
        "units": features.n_units,
        "quantization_error": quality.quantization_error,
        "units_used": quality.units_used,
        "probe_samples": quality.samples,
        "wall_s": time.perf_counter() - start,
    }
    write_json(store.feature_report_file(job.feature_hash, job.feature_set), info)
    return info


def task_job(job: TaskJob) -> dict[str, Any]:
    registry, agent_config = _worker_setup(job.plugins, job.agent)
    store = ResultsStore(Path(job.out))
    seeds = seeds_for(job.seed, job.run)
    start = time.perf_counter()
    features = load_features(
        registry, agent_config, store.feature_file(job.feature_hash, job.feature_set)
    )
    agent = build_agent(
        agent_config, registry, features, config_dir=Path(job.config_dir), seeds=seeds
    )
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
        }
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
    suffix = getattr(agent.learner, "file_suffix", ".npz")
    agent.learner.save(run_dir / f"policy{suffix}")
    if agent.causal_map is not None:
        agent.causal_map.save(run_dir / "causal_map.npz")
    window = returns[-job.final_window :]
    result = {
        "condition": job.condition,
        "run": job.run,
        "episodes": job.episodes,
        "feature_set": job.feature_set,
        "final_return": float(np.mean(window)),
        "greedy": greedy,
        "wall_s": time.perf_counter() - start,
    }
    write_json(store.result_file(job.condition, job.run), result)
    return result
