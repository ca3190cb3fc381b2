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

from ._agent import build_agent, learn_features, run_episode, seeds_for
from ._config import build_models, config_hash
from ._errors import SoptaError
from ._interfaces import FeatureLearner
from ._registry import Registry, get_registry
from ._store import EpisodeLog, ResultsStore, write_json

__all__ = ["FeatureJob", "TaskJob", "feature_hash", "feature_job", "load_features", "task_job"]


def feature_hash(agent: dict[str, Any]) -> str:
    """Identity of a feature set: the parts of an agent that learning the features depends on."""
    return config_hash({k: agent[k] for k in ("world", "explorer", "feature_learner")})


@dataclass(frozen=True)
class FeatureJob:
    out: str
    feature_hash: str
    run: int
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
    seeds = seeds_for(job.seed, job.run)
    start = time.perf_counter()
    features, report = learn_features(
        agent_config, registry, Path(job.config_dir), seeds["features"]
    )
    features.save(store.feature_file(job.feature_hash, job.run))
    info = {
        "run": job.run,
        "steps": report.steps,
        "restarts": report.restarts,
        "collisions": report.collisions,
        "coverage": report.coverage,
        "warnings": list(report.warnings),
        "units": features.n_units,
        "quantization_error": None,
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
        "wall_s": time.perf_counter() - start,
    }
    write_json(store.result_file(job.condition, job.run), result)
    return result
