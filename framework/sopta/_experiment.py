"""``sopta run``: every condition x every run of an experiment, resumable, on any runner.

The driver plans the jobs (see ``_experiment_jobs``) that are not done yet, hands them to the
runner, and writes the summary (``_summary``) and the figures (``_results_figures``) at the end.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from ._config import ResolvedExperiment, config_hash, dump_yaml
from ._experiment_jobs import (
    FeatureJob,
    TaskJob,
    feature_hash,
    feature_job,
    law_key,
    task_job,
)
from ._interfaces import BuildContext, Runner
from ._progress import Progress
from ._registry import Registry
from ._results_figures import draw_figures
from ._store import ResultsStore, read_json, write_json
from ._summary import summarize_store
from ._version import __version__

__all__ = ["run_experiment"]


def _plugin_versions(registry: Registry) -> dict[str, dict[str, str]]:
    return {
        name: {
            "distribution": registry.provider(name).distribution,
            "version": registry.provider(name).version,
        }
        for name in registry.plugin_names
    }


def run_experiment(
    experiment: ResolvedExperiment,
    out: Path,
    *,
    resume: bool = False,
    quiet: bool = False,
    runner: Runner | None = None,
) -> dict[str, Any]:
    """Run (or finish) the experiment into ``out`` and return the summary."""
    config = experiment.config
    registry = experiment.registry
    resolved = experiment.resolved_dict()
    # the runner does not change any result, so it is not part of the identity of the work
    identity = {k: v for k, v in resolved.items() if k != "runner"}
    meta = {
        "experiment": experiment.name,
        "sopta_version": __version__,
        "config_hash": config_hash(identity),
        "config_file": str(experiment.path) if experiment.path else None,
        "plugins": _plugin_versions(registry),
        "config": resolved,
    }
    store = ResultsStore(out)
    resuming = store.open(meta, resume=resume)
    if not resuming:
        (out / "config.yaml").write_text(dump_yaml(resolved), encoding="utf-8")
    plugins = list(config.plugins) if config.plugins is not None else None
    config_dir = str(experiment.config_dir.resolve())
    agents = {name: agent.model_dump(mode="json") for name, agent in experiment.conditions.items()}
    hashes = {name: feature_hash(agent) for name, agent in agents.items()}
    # the control laws of every condition sharing a feature set: those that learn from the
    # exploration walk are fitted by the feature job, beside the features
    laws: dict[str, dict[str, dict[str, Any]]] = {}
    for name, agent in agents.items():
        for law in agent["actions"].get("laws", []):
            laws.setdefault(hashes[name], {})[law_key(law)] = law

    feature_jobs: list[FeatureJob] = []
    seen: set[tuple[str, int]] = set()
    for name, agent in agents.items():
        for run in range(config.runs):
            key = (hashes[name], run)
            if key in seen or store.features_done(*key):
                seen.add(key)
                continue
            seen.add(key)
            feature_jobs.append(
                FeatureJob(
                    str(out),
                    hashes[name],
                    run,
                    config.seed,
                    agent,
                    config_dir,
                    plugins,
                    laws=tuple(laws.get(hashes[name], {}).values()),
                )
            )
    task_jobs = [
        TaskJob(
            str(out),
            name,
            hashes[name],
            run,
            config.seed,
            config.episodes,
            config.evaluation.final_window,
            config.evaluation.greedy,
            agent,
            config_dir,
            plugins,
        )
        for name, agent in agents.items()
        for run in range(config.runs)
        if not store.run_done(name, run)
    ]
    if runner is None:
        runner = registry.build(
            "runner", config.runner, BuildContext(config_dir=experiment.config_dir)
        )
    total_runs = len(agents) * config.runs
    monitor = Progress(store, agents, config.runs, config.episodes, enabled=not quiet)
    start = time.perf_counter()
    previous_wall = (
        read_json(out / "progress.json")["wall_s"] if (out / "progress.json").is_file() else 0.0
    )

    def checkpoint_wall() -> None:
        write_json(out / "progress.json", {"wall_s": previous_wall + time.perf_counter() - start})

    monitor.start()
    try:
        if feature_jobs:
            monitor.phase(f"learning {len(feature_jobs)} feature set(s)")
            runner.map(feature_job, feature_jobs, lambda i, r: checkpoint_wall())
        monitor.phase(
            f"{total_runs - len(task_jobs)}/{total_runs} runs already complete" if resuming else ""
        )
        runner.map(task_job, task_jobs, lambda i, r: checkpoint_wall())
    finally:
        monitor.stop()
        runner.close()
    wall = previous_wall + time.perf_counter() - start
    summary = summarize_store(
        store, experiment.name, list(agents), config.runs, config.evaluation.final_window, wall
    )
    write_json(out / "summary.json", summary)
    draw_figures(store, registry)
    return summary
