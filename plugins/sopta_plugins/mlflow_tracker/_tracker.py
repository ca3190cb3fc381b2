"""The MLflow tracker: a parent run per condition, a nested run per (condition, run)."""

from __future__ import annotations

import contextlib
import functools
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from mlflow.entities import Metric, Param
from mlflow.tracking import MlflowClient

from sopta.tracking import (
    EpisodeLogged,
    ExperimentFinished,
    ExperimentStarted,
    RunFinished,
    RunStarted,
    Tracker,
)

if TYPE_CHECKING:
    from . import MlflowConfig

__all__ = ["EPISODE_METRICS", "MlflowTracker"]

#: the metrics of every episode: key -> field of EpisodeLogged
EPISODE_METRICS = {
    "episode/return": "ret",
    "episode/steps": "steps",
    "episode/decisions": "decisions",
    "episode/collisions": "collisions",
    "episode/peeks": "peeks",
    "episode/reached_goal": "reached_goal",
}
#: what MLflow takes in one log_batch call, and the longest parameter value it stores
_BATCH_METRICS, _BATCH_PARAMS, _PARAM_LENGTH = 1000, 100, 6000
#: the tags that find a run again (a resume replaces the run, never adds one beside it)
TAG_DIR, TAG_CONDITION, TAG_RUN, TAG_KIND = (
    "sopta/results_dir",
    "sopta/condition",
    "sopta/run",
    "sopta/kind",
)


F = TypeVar("F", bound=Callable[..., Any])


@contextlib.contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    saved = {name: os.environ.get(name) for name in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _sending(method: F) -> F:
    """Run a tracker method with this tracker's retries and timeout: MLflow reads them from
    the environment per request, so a server that is gone fails in seconds, not minutes, and
    two mlflow trackers each keep their own (sopta calls trackers one at a time)."""

    @functools.wraps(method)
    def wrapper(self: MlflowTracker, *args: Any, **kwargs: Any) -> Any:
        settings = {
            "MLFLOW_HTTP_REQUEST_MAX_RETRIES": str(self.config.max_retries),
            "MLFLOW_HTTP_REQUEST_TIMEOUT": str(self.config.timeout_s),
        }
        with _environment(settings):
            return method(self, *args, **kwargs)

    return wrapper  # type: ignore[return-value]


class MlflowTracker(Tracker):
    def __init__(self, config: MlflowConfig) -> None:
        self.config = config
        self.client: MlflowClient | None = None
        self.experiment_id = ""
        self.results_dir = ""
        self.episodes = 0
        self._parents: dict[str, str] = {}
        self._runs: dict[tuple[str, int], str] = {}
        self._pending: dict[str, list[Metric]] = {}
        self._last_flush = time.monotonic()

    # -- the Tracker interface -------------------------------------------------------------
    @_sending
    def start_experiment(self, experiment: ExperimentStarted) -> None:
        uri = self.config.tracking_uri or os.environ.get("MLFLOW_TRACKING_URI")
        local = uri is None
        if uri is None:
            store = experiment.results_dir / "tracking"
            store.mkdir(parents=True, exist_ok=True)
            uri = f"sqlite:///{(store / 'mlflow.db').resolve()}"
        self.client = MlflowClient(tracking_uri=uri)
        self.results_dir = str(Path(experiment.results_dir).resolve())
        self.episodes = experiment.episodes
        name = self.config.experiment_name or experiment.experiment
        found = self.client.get_experiment_by_name(name)
        if found is not None:
            if found.lifecycle_stage == "deleted":
                self.client.restore_experiment(found.experiment_id)
            self.experiment_id = found.experiment_id
        else:
            artifacts = (
                (experiment.results_dir / "tracking" / "mlflow-artifacts").resolve().as_uri()
                if local
                else None
            )
            self.experiment_id = self.client.create_experiment(name, artifact_location=artifacts)

    @_sending
    def start_run(self, run: RunStarted) -> None:
        client = self._client()
        parent = self._parent(run.condition)
        for old in self._find(kind="run", condition=run.condition, run=run.run):
            client.delete_run(old)  # an interrupted attempt's run: replaced by this one
        created = client.create_run(
            self.experiment_id,
            run_name=run.name,
            tags={
                "mlflow.parentRunId": parent,
                TAG_DIR: self.results_dir,
                TAG_CONDITION: run.condition,
                TAG_RUN: str(run.run),
                TAG_KIND: "run",
            },
        )
        run_id = created.info.run_id
        self._runs[(run.condition, run.run)] = run_id
        params = {**run.params, **{f"override.{k}": v for k, v in run.overrides.items()}}
        items = [Param(key, str(value)[:_PARAM_LENGTH]) for key, value in params.items()]
        for i in range(0, len(items), _BATCH_PARAMS):
            client.log_batch(run_id, params=items[i : i + _BATCH_PARAMS])

    @_sending
    def log_episode(self, episode: EpisodeLogged) -> None:
        run_id = self._runs[(episode.condition, episode.run)]
        stamp = int(time.time() * 1000)
        self._pending.setdefault(run_id, []).extend(
            Metric(key, float(getattr(episode, name)), stamp, episode.episode)
            for key, name in EPISODE_METRICS.items()
        )
        if time.monotonic() - self._last_flush >= self.config.flush_s:
            self._flush()

    @_sending
    def end_run(self, run: RunFinished) -> None:
        client = self._client()
        run_id = self._runs.pop((run.condition, run.run))
        self._flush()
        stamp, step = int(time.time() * 1000), max(self.episodes - 1, 0)
        self._log_metrics(
            run_id, [Metric(k, float(v), stamp, step) for k, v in run.metrics.items()]
        )
        for artifact in run.artifacts:
            client.log_artifact(run_id, str(artifact.path))
        client.set_terminated(run_id, "FINISHED")

    @_sending
    def end_experiment(self, experiment: ExperimentFinished) -> None:
        client = self._client()
        stamp = int(time.time() * 1000)
        for condition, parent in self._parents.items():
            metrics = experiment.metrics.get(condition, {})
            self._log_metrics(
                parent, [Metric(f"summary.{k}", float(v), stamp, 0) for k, v in metrics.items()]
            )
            for artifact in experiment.artifacts:
                client.log_artifact(parent, str(artifact.path), artifact_path="figures")
            client.set_terminated(parent, "FINISHED")
        self._parents.clear()

    @_sending
    def close(self) -> None:
        """Runs still open (the experiment stopped early) are marked KILLED; a resume
        replaces them."""
        if self.client is None:
            return
        client, self.client = self.client, None
        try:
            self._flush(client)
        finally:
            for run_id in [*self._runs.values(), *self._parents.values()]:
                client.set_terminated(run_id, "KILLED")
            self._runs.clear()
            self._parents.clear()

    # -- helpers -----------------------------------------------------------------------------
    def _client(self) -> MlflowClient:
        if self.client is None:
            raise RuntimeError("the mlflow tracker is not started (or already closed)")
        return self.client

    def _parent(self, condition: str) -> str:
        """The condition's parent run: found again by its tags, else created."""
        if condition in self._parents:
            return self._parents[condition]
        client = self._client()
        found = self._find(kind="condition", condition=condition)
        if found:
            parent = found[0]
            client.update_run(parent, status="RUNNING")
        else:
            parent = client.create_run(
                self.experiment_id,
                run_name=condition,
                tags={TAG_DIR: self.results_dir, TAG_CONDITION: condition, TAG_KIND: "condition"},
            ).info.run_id
        self._parents[condition] = parent
        return parent

    def _find(self, *, kind: str, condition: str, run: int | None = None) -> list[str]:
        def quoted(value: str) -> str:
            return "'" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"

        terms = [
            f"tags.`{TAG_DIR}` = {quoted(self.results_dir)}",
            f"tags.`{TAG_CONDITION}` = {quoted(condition)}",
            f"tags.`{TAG_KIND}` = {quoted(kind)}",
        ]
        if run is not None:
            terms.append(f"tags.`{TAG_RUN}` = {quoted(str(run))}")
        runs = self._client().search_runs(
            [self.experiment_id], filter_string=" and ".join(terms), max_results=1000
        )
        return [r.info.run_id for r in runs]

    def _flush(self, client: Any = None) -> None:
        pending, self._pending = self._pending, {}
        self._last_flush = time.monotonic()
        for run_id, metrics in pending.items():
            self._log_metrics(run_id, metrics, client)

    def _log_metrics(self, run_id: str, metrics: list[Metric], client: Any = None) -> None:
        client = client or self._client()
        for i in range(0, len(metrics), _BATCH_METRICS):
            client.log_batch(run_id, metrics=metrics[i : i + _BATCH_METRICS])
