"""The jobs of an experiment: module-level functions, so they travel to worker processes and Ray
tasks, and depend only on the config and a seed.

1. feature jobs: one per feature set -- explore and train the feature learner, save it;
   conditions whose world, explorer and feature learner are identical share it (the paper used
   the same feature set for both conditions);
2. task jobs: one per (condition, run) -- load the features, learn the task for ``episodes``
   episodes, log every episode, evaluate greedily, save the policy.

A job writes only into its own attempt (a temporary feature file, an attempt directory) and
returns the sha256 of what it wrote; the driver, which holds the results directory's lock,
checks and commits it (see ``_store``). A failing job says which job it was.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._agent import build_agent, build_world, learn_features, run_episode, seeds_for
from ._config import build_models, config_hash
from ._diagnostics import feature_quality
from ._errors import SoptaError
from ._interfaces import FeatureLearner
from ._preflight import verify_input_digests
from ._registry import Registry, get_registry
from ._store import EpisodeLog, ResultsStore, file_sha256, write_json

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
    #: names this try's temporary feature file; committed by the driver
    attempt: str = ""
    #: sha256 of the input files (maps, ...), re-checked before the job reads them
    inputs: dict[str, dict[str, str]] = field(default_factory=dict)
    #: the conditions that use this feature set (for messages)
    conditions: tuple[str, ...] = ()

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


def feature_job(job: FeatureJob) -> dict[str, Any]:
    """Explore and train the feature learner; save it to this attempt's file."""
    return _named(job, _feature_job)


def _feature_job(job: FeatureJob) -> dict[str, Any]:
    registry, agent_config = _worker_setup(job)
    store = ResultsStore(Path(job.out))
    seeds = seeds_for(job.seed, job.feature_set)
    start = time.perf_counter()
    features, report = learn_features(
        agent_config, registry, Path(job.config_dir), seeds["features"]
    )
    if job.attempt:
        target = store.feature_attempt_file(job.feature_hash, job.feature_set, job.attempt)
    else:
        target = store.feature_file(job.feature_hash, job.feature_set)
    features.save(target)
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
    agent = build_agent(
        agent_config, registry, features, config_dir=Path(job.config_dir), seeds=seeds
    )
    attempt = job.attempt or "direct"
    run_dir = store.begin_run(job.condition, job.run, attempt)
    rng = np.random.default_rng(seeds["world"])
    returns = []
    files: dict[str, str] = {}
    with EpisodeLog(run_dir / "episodes.csv") as log:
        for episode in range(job.episodes):
            record = run_episode(agent, rng, episode=episode)
            returns.append(record.ret)
            log.append(record.row())
    files["episodes.csv"] = log.sha256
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
        files["greedy.json"] = file_sha256(run_dir / "greedy.json")
    suffix = getattr(agent.learner, "file_suffix", ".npz")
    agent.learner.save(run_dir / f"policy{suffix}")
    files[f"policy{suffix}"] = file_sha256(run_dir / f"policy{suffix}")
    if agent.causal_map is not None:
        agent.causal_map.save(run_dir / "causal_map.npz")
        files["causal_map.npz"] = file_sha256(run_dir / "causal_map.npz")
    window = returns[-job.final_window :]
    result = {
        "condition": job.condition,
        "run": job.run,
        "episodes": job.episodes,
        "feature_set": job.feature_set,
        "final_return": float(np.mean(window)),
        "greedy": greedy,
        "wall_s": time.perf_counter() - start,
        "episodes_rows": log.rows,
        "files": files,
    }
    if not job.attempt:
        store.commit_run(job.condition, job.run, attempt, result)
    return result
