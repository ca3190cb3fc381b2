"""Trackers fed from the results directory while an experiment runs (``tracking:``).

Where the events come from: task jobs run in worker processes (the local runner's pool, Ray
tasks) or in this process (``workers: 1``), and every one of them already writes its episode
log row by row, flushed, into its attempt directory. The feed reads those logs from the
process that runs ``sopta run`` -- as the progress display does -- so every runner feeds every
tracker without a tracker ever running in a worker, without a channel of its own to each
worker, and without a tracker being able to touch a job: a job knows nothing of the trackers
(the same job runs with or without them, so the numbers cannot differ), and what a tracker
receives is what the results directory holds. A poll thread sends each complete new row as an
:class:`~sopta.tracking.EpisodeLogged` within ``poll_s`` of its being written; when the driver
commits a run, the feed sends the rows still unsent from the committed log, then the run's
final figures (:class:`~sopta.tracking.RunFinished`).

Every call to a tracker goes through :class:`_Guarded`: the first exception warns once, names
the tracker, closes it and sends it nothing more; the experiment and its files go on.
"""

from __future__ import annotations

import csv
import functools
import io
import json
import queue
import threading
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._base.errors import SoptaError
from ..tracking import (
    Artifact,
    EpisodeLogged,
    ExperimentFinished,
    ExperimentStarted,
    ParamValue,
    RunFinished,
    RunStarted,
    Tracker,
)
from .store import ResultsStore

__all__ = [
    "TrackingFeed",
    "build_trackers",
    "condition_overrides",
    "feed_for",
    "flat_params",
    "run_metrics",
]

#: experiment keys that are not parameters of a run (its conditions are sent per run, the
#: runner and the trackers change no result)
_NOT_PARAMS = ("conditions", "conditions_resolved", "sweep", "tracking", "runner", "plugins")


class TrackerWarning(UserWarning):
    """A tracker failed; it is switched off, the experiment goes on."""


def build_trackers(experiment: Any) -> list[tuple[str, Tracker]]:
    """The experiment's trackers (``tracking:``), built through the registry, with labels
    (``tensorboard``, ``mlflow``; ``mlflow#2`` for a second one of a type)."""
    from .._runtime.interfaces import BuildContext

    built: list[tuple[str, Tracker]] = []
    seen: dict[str, int] = {}
    for config in experiment.config.tracking:
        tracker = experiment.registry.build(
            "tracker", config, BuildContext(config_dir=experiment.config_dir)
        )
        if not isinstance(tracker, Tracker):
            raise SoptaError(
                f"tracking: {config.type!r}: its factory gave {type(tracker).__name__}, not a "
                "sopta.tracking.Tracker"
            )
        seen[config.type] = seen.get(config.type, 0) + 1
        label = config.type if seen[config.type] == 1 else f"{config.type}#{seen[config.type]}"
        built.append((label, tracker))
    return built


def _value(value: Any) -> ParamValue:
    if value is None:
        return "null"
    if isinstance(value, (bool, int, float, str)):
        return value
    return json.dumps(value, sort_keys=True)


def flat_params(data: Any, prefix: str = "") -> dict[str, ParamValue]:
    """Dotted keys -> plain values (list items by index: ``agent.actions.laws.0.type``); an
    empty mapping or list keeps its key (``{}``, ``[]``)."""
    if isinstance(data, dict) and data:
        flat: dict[str, ParamValue] = {}
        for key, value in data.items():
            flat.update(flat_params(value, f"{prefix}{key}."))
        return flat
    if isinstance(data, list) and data:
        flat = {}
        for index, value in enumerate(data):
            flat.update(flat_params(value, f"{prefix}{index}."))
        return flat
    return {prefix[:-1]: _value(data)} if prefix else {}


def _numbers(data: Any, prefix: str) -> dict[str, float]:
    """The finite numbers among the leaves of ``data`` (booleans as 1.0 / 0.0)."""
    flat = flat_params(data, prefix)
    return {
        key: float(value)
        for key, value in flat.items()
        if isinstance(value, (bool, int, float))
        and float(value) == float(value)
        and abs(float(value)) != float("inf")
    }


def run_metrics(result: Mapping[str, Any]) -> dict[str, float]:
    """A committed run's final figures (``RunFinished.metrics``) from its result.json."""
    metrics = {"final_return": float(result["final_return"])}
    greedy = result.get("greedy")
    if isinstance(greedy, dict):
        metrics["greedy_return"] = float(greedy["ret"])
        metrics["greedy_reached_goal"] = float(bool(greedy["reached_goal"]))
        for key in ("decisions", "steps", "collisions", "peeks"):
            if isinstance(greedy.get(key), (int, float)):
                metrics[f"greedy_{key}"] = float(greedy[key])
    evaluation = result.get("greedy_episodes")
    if isinstance(evaluation, dict) and evaluation.get("episodes"):
        episodes = evaluation["episodes"]
        metrics["greedy_success"] = sum(bool(e["reached_goal"]) for e in episodes) / len(episodes)
    if isinstance(result.get("place_quality"), dict):
        metrics.update(_numbers(result["place_quality"], "place_quality."))
    return metrics


class _Guarded:
    """One tracker behind a guard: its first failure warns once and switches it off."""

    def __init__(self, label: str, tracker: Tracker) -> None:
        self.label, self.tracker = label, tracker
        self.failed = False

    def call(self, what: str, fn: Callable[[], None]) -> None:
        if self.failed:
            return
        try:
            fn()
        except Exception as exc:
            self.failed = True
            warnings.warn(
                f"tracker {self.label!r} failed in {what} ({type(exc).__name__}: {exc}); it is "
                "switched off for the rest of this experiment, which goes on: its results "
                "directory is complete without it",
                TrackerWarning,
                stacklevel=2,
            )
            try:
                self.tracker.close()
            except Exception:  # already reported once; a broken tracker may fail to close
                pass


@dataclass
class _Followed:
    """A run the feed follows: where its log is, how far it was read, whether it started."""

    condition: str
    run: int
    attempt_log: Path
    committed_log: Path
    started: RunStarted
    offset: int = 0
    header: list[str] | None = None
    sent_start: bool = False
    committed: bool = False
    done: bool = False


class TrackingFeed:
    """Feeds the trackers of one ``sopta run`` from the logs its jobs write.

    The driver calls :meth:`follow` for each task job before the runner starts, then
    :meth:`start`, :meth:`committed` as each run is committed, and :meth:`finish` at the end
    (:meth:`abort` when the experiment stops with an error)."""

    def __init__(
        self,
        trackers: Sequence[tuple[str, Tracker]],
        store: ResultsStore,
        experiment: ExperimentStarted,
        *,
        poll_s: float = 0.5,
    ) -> None:
        self.guards = [_Guarded(label, tracker) for label, tracker in trackers]
        self.store = store
        self.experiment = experiment
        self.poll_s = poll_s
        self._runs: dict[tuple[str, int], _Followed] = {}
        self._commits: queue.Queue[tuple[str, int, dict[str, Any]]] = queue.Queue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()  # one tracker call at a time
        self._pictures_failed = False

    def __bool__(self) -> bool:
        return bool(self.guards)

    # -- what the driver calls -------------------------------------------------------------
    def follow(self, condition: str, run: int, attempt: str, started: RunStarted) -> None:
        self._runs[(condition, run)] = _Followed(
            condition,
            run,
            self.store.attempt_dir(condition, run, attempt) / "episodes.csv",
            self.store.episodes_file(condition, run),
            started,
        )

    def start(self) -> None:
        self._send("start_experiment", lambda t: t.start_experiment(self.experiment))
        self._thread = threading.Thread(target=self._loop, name="sopta-tracking", daemon=True)
        self._thread.start()

    def committed(self, condition: str, run: int, result: dict[str, Any]) -> None:
        """A run was committed (its attempt directory is now ``run-<r>``)."""
        self._commits.put((condition, run, result))

    def finish(self, summary: Mapping[str, Any], figures: Sequence[Path]) -> None:
        """Every run is committed: send what is left, the experiment's end, and close."""
        self._stop_thread()
        self._drain()
        metrics = {
            name: _numbers(entry, "") for name, entry in (summary.get("conditions") or {}).items()
        }
        artifacts = tuple(
            Artifact(path, f"figures/{path.name}", "figure") for path in sorted(figures)
        )
        end = ExperimentFinished(self.experiment.experiment, metrics, artifacts)
        self._send("end_experiment", lambda t: t.end_experiment(end))
        self._close()

    def abort(self) -> None:
        """The experiment stopped early (an error, Ctrl-C): send the episodes that reached the
        logs (a resume redoes the unfinished runs, and their trackers replace them) and
        close."""
        self._stop_thread()
        try:
            self._drain()
        finally:
            self._close()

    # -- the poll thread ---------------------------------------------------------------------
    def _loop(self) -> None:
        while not self._stop.wait(self.poll_s):
            try:
                self._drain()
            except Exception as exc:  # a bug here must not end the feed without a word
                warnings.warn(
                    f"tracking: reading the episode logs failed ({type(exc).__name__}: {exc}); "
                    "the trackers get the rest at each run's commit",
                    TrackerWarning,
                    stacklevel=2,
                )

    def _stop_thread(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def _drain(self) -> None:
        """Send the commits that arrived (with the rows before them), then the new rows."""
        while True:
            try:
                condition, run, result = self._commits.get_nowait()
            except queue.Empty:
                break
            followed = self._runs.get((condition, run))
            if followed is None or followed.done:
                continue
            followed.committed = True
            self._read(followed)
            self._end_run(followed, result)
        for followed in self._runs.values():
            if not followed.done:
                self._read(followed)

    def _read(self, followed: _Followed) -> None:
        """Send the complete rows written since the last read."""
        path = followed.committed_log if followed.committed else followed.attempt_log
        try:
            with path.open("rb") as handle:
                handle.seek(followed.offset)
                chunk = handle.read()
        except OSError:
            return  # not written yet, or just renamed by a commit: the next read finds it
        end = chunk.rfind(b"\n")
        if end < 0:
            return
        followed.offset += end + 1
        lines = chunk[: end + 1].decode("utf-8").splitlines()
        if followed.header is None:
            followed.header = next(csv.reader([lines[0]]))
            lines = lines[1:]
        if lines and not followed.sent_start:
            self._start_run(followed)
        for row in csv.DictReader(io.StringIO("\n".join(lines)), fieldnames=followed.header):
            episode = _episode(followed, row)
            if episode is not None:
                self._send("log_episode", functools.partial(_log_episode, episode=episode))

    def _start_run(self, followed: _Followed) -> None:
        followed.sent_start = True
        self._send("start_run", lambda t: t.start_run(followed.started))

    def _end_run(self, followed: _Followed, result: dict[str, Any]) -> None:
        if not followed.sent_start:
            self._start_run(followed)
        artifacts = tuple(self._run_artifacts(followed))
        finished = RunFinished(followed.condition, followed.run, run_metrics(result), artifacts)
        self._send("end_run", lambda t: t.end_run(finished))
        followed.done = True

    def _run_artifacts(self, followed: _Followed) -> list[Artifact]:
        if self._pictures_failed:
            return []
        try:
            picture = causal_map_picture(self.store, followed.condition, followed.run)
        except Exception as exc:  # a picture is a tracker's extra: it never stops the feed
            self._pictures_failed = True
            warnings.warn(
                f"tracking: cannot draw the causal map of {followed.condition} run "
                f"{followed.run} ({type(exc).__name__}: {exc}); the trackers get no causal "
                "map pictures in this experiment",
                TrackerWarning,
                stacklevel=2,
            )
            return []
        return [Artifact(picture, "causal_map.png", "causal_map")] if picture else []

    def _send(self, what: str, call: Callable[[Tracker], None]) -> None:
        with self._lock:
            for guard in self.guards:
                guard.call(what, functools.partial(call, guard.tracker))

    def _close(self) -> None:
        for guard in self.guards:
            guard.call("close", guard.tracker.close)


def _log_episode(tracker: Tracker, *, episode: EpisodeLogged) -> None:
    tracker.log_episode(episode)


def _episode(followed: _Followed, row: Mapping[str, str | None]) -> EpisodeLogged | None:
    try:
        return EpisodeLogged(
            condition=followed.condition,
            run=followed.run,
            episode=int(str(row["episode"])),
            ret=float(str(row["ret"])),
            steps=int(str(row["steps"])),
            decisions=int(str(row["decisions"])),
            collisions=int(str(row["collisions"])),
            peeks=int(str(row.get("peeks") or 0)),
            reached_goal=str(row["reached_goal"]) == "True",
        )
    except (KeyError, TypeError, ValueError):
        return None  # the store's own checks judge a damaged log; a tracker skips the row


#: where the feed draws each run's causal map picture (beside the results, not inside them)
PICTURES = Path("tracking") / "causal_maps"


def causal_map_picture(store: ResultsStore, condition: str, run: int) -> Path | None:
    """The option graph of a committed run's causal map on its world's map (what ``sopta
    map`` draws), written to ``DIR/tracking/causal_maps/<condition>/run-<r>/causal_map.png``
    (its name is the artifact's name); None when the run has no
    causal map or its world cannot draw."""
    from .._analysis.option_graph import plot_option_graph
    from .._config.models import build_models
    from .._config.registry import get_registry
    from .._runtime.options import option_names
    from .assembly import build_world
    from .jobs import load_causal_map
    from .recorded import recorded_config_dir

    map_file = store.run_dir(condition, run) / "causal_map.npz"
    if not map_file.is_file():
        return None
    meta = store.read_experiment()
    agent = meta["config"]["conditions_resolved"][condition]
    if agent["actions"]["type"] == "primitive":
        return None
    registry = get_registry(meta["config"].get("plugins"))
    world = build_world(
        build_models(registry).agent.model_validate(agent), registry, recorded_config_dir(meta)
    )
    laws = [law["type"] for law in agent["actions"].get("laws", [])]
    names = option_names(world.action_names, laws) if laws else list(world.action_names)
    greedy = store.read_greedy(condition, run)
    target = store.root / PICTURES / condition / f"run-{run}" / "causal_map.png"
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        plot_option_graph(
            world,
            load_causal_map(registry, map_file),
            names,
            target,
            title=f"{condition} (run {run}): causal map; greedy route in gold",
            route=greedy.get("winners") if greedy is not None else None,
        )
    except NotImplementedError:
        return None
    return target


def feed_for(
    experiment: Any,
    store: ResultsStore,
    trackers: Sequence[tuple[str, Tracker]],
    jobs: Sequence[Any],
    *,
    resuming: bool,
    poll_s: float = 0.5,
) -> TrackingFeed | None:
    """The feed of ``trackers`` following the task ``jobs`` (None without trackers)."""
    if not trackers:
        return None
    config = experiment.config
    started = ExperimentStarted(
        experiment=str(experiment.name),
        results_dir=store.root,
        conditions=tuple(experiment.conditions),
        runs=int(config.runs),
        episodes=int(config.episodes),
        resuming=resuming,
    )
    feed = TrackingFeed(trackers, store, started, poll_s=poll_s)
    resolved = experiment.resolved_dict()
    common = flat_params({k: v for k, v in resolved.items() if k not in _NOT_PARAMS})
    for job in jobs:
        overrides = condition_overrides(experiment, job.condition)
        params = {
            **common,
            **flat_params(job.agent, "agent."),
            "condition": job.condition,
            "run": job.run,
            "feature_set": job.feature_set,
            "feature_hash": job.feature_hash,
        }
        feed.follow(
            job.condition,
            job.run,
            job.attempt,
            RunStarted(
                experiment=started.experiment,
                condition=job.condition,
                run=job.run,
                params=params,
                overrides=overrides,
                feature_set=job.feature_set,
                feature_hash=job.feature_hash,
            ),
        )
    return feed


def condition_overrides(experiment: Any, condition: str) -> dict[str, ParamValue]:
    """What ``condition`` changes of the base agent, as dotted keys (``agent.learner.alpha``):
    its ``conditions:`` entry, and a grid condition's values over its base condition's."""
    raw = experiment.raw.get("conditions") or {}
    grid = (experiment.grid or {}).get("conditions", {}).get(condition)
    base = grid.get("condition") if grid is not None else condition
    overrides = flat_params(raw.get(base) or {}) if base is not None else {}
    if grid is not None:
        overrides.update(flat_params(grid.get("values") or {}))
    return overrides
