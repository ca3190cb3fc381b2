"""``sopta run``: every condition x every run of an experiment, resumable, on any runner.

The driver checks the config by building what is cheap (``_preflight``), takes the results
directory's lock, plans the jobs (see ``_experiment_jobs``) that are not done -- redoing, and
naming, whatever does not verify -- hands them to the runner, commits each job's files as it
returns (``_store``), and writes the summary (``_summary``) and the figures
(``_results_figures``) at the end.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .._base.errors import SoptaError, Terminated
from .._base.state_io import atomic_write_bytes
from .._base.version import __version__
from .._config.models import ResolvedExperiment, config_hash, dump_yaml
from .._config.registry import Registry
from .._runtime.interfaces import BuildContext, Runner
from .budgets import warn_unreached_sizes
from .jobs import (
    FeatureJob,
    TaskJob,
    feature_hash,
    feature_job,
    feature_set_of,
    law_key,
    task_job,
)
from .preflight import check_experiment, input_digests
from .progress import Progress
from .results_figures import draw_figures
from .store import NOT_IDENTITY, ResultsStore, read_json, write_json
from .summary import summarize_store
from .tracking import build_trackers, feed_for

__all__ = ["run_experiment"]


def _plugin_versions(registry: Registry) -> dict[str, dict[str, str]]:
    return {
        name: {
            "distribution": registry.provider(name).distribution,
            "version": registry.provider(name).version,
        }
        for name in registry.plugin_names
    }


def _note(message: str) -> None:
    """What a resume repairs is always said (also with --quiet): results are being redone."""
    print(f"sopta: {message}", file=sys.stderr)


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM (``kill``, a batch system's time limit) and SIGHUP (the terminal closed) stop
    the run like Ctrl-C: the runner terminates its workers and the lock is released, instead
    of the process vanishing and leaving them (and half-written files) behind."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: object) -> None:
        raise Terminated(signum)

    signals = [signal.SIGTERM, *([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])]
    previous = {sig: signal.signal(sig, interrupt) for sig in signals}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _previous_wall(out: Path) -> float:
    path = out / "progress.json"
    if not path.is_file():
        return 0.0
    try:
        return float(read_json(path)["wall_s"])
    except (SoptaError, KeyError, TypeError, ValueError):
        _note(f"{path} is corrupted (a timing file): the wall time counts from this resume")
        return 0.0


def run_experiment(
    experiment: ResolvedExperiment,
    out: Path,
    *,
    resume: bool = False,
    quiet: bool = False,
    runner: Runner | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Run (or finish) the experiment into ``out`` and return the summary.

    ``resume`` finishes the experiment already in ``out`` (redoing whatever does not verify);
    ``overwrite`` moves what ``out`` holds aside and starts afresh."""
    registry = experiment.registry
    check_experiment(experiment)  # bad values are refused before the directory is touched
    trackers = build_trackers(experiment)  # so is a tracker that cannot be built
    resolved = experiment.resolved_dict()
    inputs = input_digests(experiment)
    # the runner and the free-text description change no result: they are not part of the
    # identity of the work (a resume after editing them goes on)
    identity = {k: v for k, v in resolved.items() if k not in NOT_IDENTITY}
    input_shas = {name: entry["sha256"] for name, entry in inputs.items()}
    meta = {
        "experiment": experiment.name,
        "sopta_version": __version__,
        "config_hash": config_hash({"config": identity, "inputs": input_shas}),
        "config_file": str(experiment.path) if experiment.path else None,
        # where relative input paths resolve: plan, plot and map rebuild the world from here
        "config_dir": str(experiment.config_dir.resolve()),
        "plugins": _plugin_versions(registry),
        "inputs": inputs,
        "config": resolved,
    }
    out = Path(out)
    created = not out.exists()
    store = ResultsStore(out)
    resuming = store.open(meta, resume=resume, overwrite=overwrite)  # holds the lock
    try:
        with _terminate_as_interrupt():
            return _run_locked(
                experiment,
                store,
                meta,
                inputs,
                resuming=resuming,
                quiet=quiet,
                runner=runner,
                trackers=trackers,
            )
    except BaseException:
        if not resuming and store.commits == 0 and store.lock.held:
            store.discard_unstarted(created)  # nothing done: the next run starts afresh
        raise
    finally:
        store.close()


def _run_locked(
    experiment: ResolvedExperiment,
    store: ResultsStore,
    meta: dict[str, Any],
    inputs: dict[str, dict[str, str]],
    *,
    resuming: bool,
    quiet: bool,
    runner: Runner | None,
    trackers: list[Any] | None = None,
) -> dict[str, Any]:
    config = experiment.config
    registry = experiment.registry
    out = store.root
    resolved = meta["config"]
    if resuming:
        for path in store.clean_leftovers():
            if not path.name.endswith(".tmp"):
                _note(f"discarded {path.relative_to(out)} (left by an interrupted run)")
    atomic_write_bytes(out / "config.yaml", dump_yaml(resolved).encode())  # replaces a link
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

    n_sets = config.feature_sets if config.feature_sets is not None else config.runs
    feature_jobs: list[FeatureJob] = []
    seen: set[tuple[str, int]] = set()
    for name, agent in agents.items():
        for feature_set in range(n_sets):
            key = (hashes[name], feature_set)
            if key in seen:
                continue
            seen.add(key)
            problem = store.features_problem(*key)
            if problem is not None:
                _note(f"redoing features/{key[0]}/set-{feature_set}: {problem}")
                store.discard_features(*key)
            if store.features_done(*key):
                continue
            users = tuple(n for n in agents if hashes[n] == key[0])
            feature_jobs.append(
                FeatureJob(
                    out=str(out),
                    feature_hash=hashes[name],
                    feature_set=feature_set,
                    seed=config.seed,
                    agent=agent,
                    config_dir=config_dir,
                    plugins=plugins,
                    attempt=uuid.uuid4().hex[:12],
                    inputs=inputs,
                    conditions=users,
                    laws=tuple(laws.get(hashes[name], {}).values()),
                )
            )
    task_jobs: list[TaskJob] = []
    for name, agent in agents.items():
        for run in range(config.runs):
            if store.result_file(name, run).is_file() or store.run_dir(name, run).is_dir():
                problem = store.run_problem(name, run)
                if problem is None:
                    continue
                if store.result_file(name, run).is_file():
                    _note(f"redoing conditions/{name}/run-{run}: {problem}")
                store.discard_run(name, run)
            task_jobs.append(
                TaskJob(
                    out=str(out),
                    condition=name,
                    feature_hash=hashes[name],
                    run=run,
                    seed=config.seed,
                    episodes=config.episodes,
                    final_window=config.evaluation.final_window,
                    greedy=config.evaluation.greedy,
                    greedy_every=config.evaluation.greedy_every,
                    greedy_episodes=config.evaluation.greedy_episodes,
                    greedy_starts=config.evaluation.greedy_starts,
                    keep_trajectories=tuple(config.evaluation.keep_trajectories),
                    feature_set=feature_set_of(run, config.runs, config.feature_sets),
                    agent=agent,
                    config_dir=config_dir,
                    plugins=plugins,
                    attempt=uuid.uuid4().hex[:12],
                    inputs=inputs,
                    compiled=config.compiled,
                )
            )
    if runner is None:
        runner = registry.build(
            "runner", config.runner, BuildContext(config_dir=experiment.config_dir)
        )
    total_runs = len(agents) * config.runs
    monitor = Progress(store, agents, config.runs, config.episodes, enabled=not quiet)
    start = time.perf_counter()
    previous_wall = _previous_wall(out)

    def checkpoint_wall() -> None:
        write_json(out / "progress.json", {"wall_s": previous_wall + time.perf_counter() - start})

    jobs_total = len(feature_jobs) + len(task_jobs)

    learned: dict[str, list[dict[str, Any]]] = {}

    def features_done(index: int, report: dict[str, Any]) -> None:
        job = feature_jobs[index]
        store.commit_features(job.feature_hash, job.feature_set, job.attempt, report)
        learned.setdefault(job.feature_hash, []).append(report)
        checkpoint_wall()
        monitor.finished(f"feature set {job.feature_set} learned ({job.feature_hash})", jobs_total)

    # trackers follow the task jobs' episode logs from this process (docs/tracking.md)
    feed = feed_for(experiment, store, trackers or [], task_jobs, resuming=resuming)

    def run_done(index: int, result: dict[str, Any]) -> None:
        job = task_jobs[index]
        store.commit_run(job.condition, job.run, job.attempt, result)
        if feed is not None:
            feed.committed(job.condition, job.run, result)
        checkpoint_wall()
        monitor.finished(f"{job.condition} run {job.run} done", jobs_total)

    monitor.start()
    if feed is not None:
        feed.start()
    try:
        if feature_jobs:
            monitor.phase(f"learning {len(feature_jobs)} feature set(s)")
            runner.map(feature_job, feature_jobs, features_done)
            sharing = {job.feature_hash: job.conditions for job in feature_jobs}
            warn_unreached_sizes(learned, sharing)
        monitor.phase(
            f"{total_runs - len(task_jobs)}/{total_runs} runs already complete" if resuming else ""
        )
        runner.map(task_job, task_jobs, run_done)
    except BaseException:
        if feed is not None:
            feed.abort()
        raise
    finally:
        monitor.stop()
        runner.close()
    wall = previous_wall + time.perf_counter() - start
    summary = summarize_store(
        store,
        experiment.name,
        list(agents),
        config.runs,
        config.evaluation.final_window,
        wall,
        feature_sets=config.feature_sets,
    )
    if experiment.grid is not None:
        summary["grid"] = experiment.grid  # what `sopta compare` draws as the grid's table
    write_json(out / "summary.json", summary)
    draw_figures(store, registry)
    if feed is not None:
        feed.finish(summary, sorted((out / "figures").glob("*.png")))
    return summary
