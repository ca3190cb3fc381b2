"""Trackers (``tracking:``) against the real tools, and ``sopta replay``.

One small experiment of the paper's config (the real laser world, GNG, SARSA(lambda), the local
runner; with trackers, two worker processes running both conditions at once) runs three times:
without trackers (the reference); with a TensorBoard tracker, an MLflow tracker sending to an
MLflow server this module starts on 127.0.0.1 (SQLite backend in a temporary directory) and an
MLflow tracker pointing at a port where no server listens; and once more with ``--resume``
after one run is made to look interrupted. TensorBoard's own event reader and MLflow's client
then read back what arrived. It is one test (its checks are the functions below) so that
pytest-xdist runs the experiments and the server once, not once per worker.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

import sopta
from sopta._cli.main import main
from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment
from sopta._experiment.store import EpisodeLog, ResultsStore
from sopta._experiment.tracking import TrackerWarning, TrackingFeed, flat_params
from sopta.tracking import (
    EpisodeLogged,
    ExperimentFinished,
    ExperimentStarted,
    RunFinished,
    RunStarted,
    Tracker,
)

tensorboard = pytest.importorskip("tensorboard")
mlflow = pytest.importorskip("mlflow")

from mlflow.entities import ViewType  # noqa: E402
from mlflow.tracking import MlflowClient  # noqa: E402
from tensorboard.backend.event_processing.event_accumulator import (  # noqa: E402
    EventAccumulator,
)
from tensorboard.plugins.hparams import plugin_data_pb2  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore:random_walk. exploration covered")

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
RUNS, EPISODES = 1, 4
SMALL = [
    f"runs={RUNS}",
    f"episodes={EPISODES}",
    "agent.explorer.steps=1500",
    "agent.world.max_steps=150",
]
CONDITIONS = ("primitive", "options")
#: the run made to look interrupted before the resume
REDONE = ("options", 0)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Server:
    """``mlflow server`` on 127.0.0.1, started now; :meth:`wait` until it answers."""

    def __init__(self, root: Path) -> None:
        self.port = _free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        self.log = (root / "server.log").open("w")
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "mlflow",
                "server",
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
                "--backend-store-uri",
                f"sqlite:///{root / 'mlflow.db'}",
                "--artifacts-destination",
                str(root / "artifacts"),
                "--workers",
                "1",
            ],
            stdout=self.log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # its workers are stopped with it, by its group
        )

    def wait(self, timeout_s: float = 300.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"mlflow server exited: {self.process.returncode}")
            try:
                with urllib.request.urlopen(f"{self.uri}/health", timeout=5) as answer:
                    if answer.status == 200:
                        return
            except OSError:
                time.sleep(1.0)
        raise RuntimeError("mlflow server did not answer")

    def stop(self) -> None:
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, signal.SIGKILL)
                self.process.wait()
        self.log.close()


def _tracking(server: str, dead: str) -> str:
    return (
        f"tracking=[{{type: tensorboard, flush_s: 0.5}}, {{type: mlflow, tracking_uri: "
        f"'{server}', flush_s: 0.5}}, {{type: mlflow, tracking_uri: '{dead}', max_retries: 0, "
        "timeout_s: 5}]"
    )


@contextlib.contextmanager
def _sweep(root: Path) -> Iterator[dict[str, Any]]:
    server = _Server(root)  # boots while the reference runs
    try:
        reference_dir = root / "reference"
        reference = run_experiment(
            load_experiment(PAPER, [*SMALL, "runner.workers=1"]), reference_dir, quiet=True
        )
        server.wait()
        dead = f"http://127.0.0.1:{_free_port()}"
        overrides = [
            *SMALL,
            "runner.workers=2",
            "evaluation.keep_trajectories=[greedy, 1]",
            _tracking(server.uri, dead),
        ]
        tracked_dir = root / "tracked"
        experiment = load_experiment(PAPER, overrides)
        with warnings.catch_warnings(record=True) as first:
            warnings.simplefilter("always")
            run_experiment(experiment, tracked_dir, quiet=True)
        # as if the experiment were killed in the middle of options run 1
        run_dir = tracked_dir / "conditions" / REDONE[0] / f"run-{REDONE[1]}"
        (run_dir / "result.json").unlink()
        log = run_dir / "episodes.csv"
        log.write_text(log.read_text()[: len(log.read_text()) // 2])
        (tracked_dir / "summary.json").unlink()
        with warnings.catch_warnings(record=True) as second:
            warnings.simplefilter("always")
            tracked = run_experiment(experiment, tracked_dir, resume=True, quiet=True)
        yield {
            "reference": reference,
            "reference_dir": reference_dir,
            "tracked": tracked,
            "tracked_dir": tracked_dir,
            "client": MlflowClient(tracking_uri=server.uri),
            "warnings": (first, second),
            "dead": dead,
        }
    finally:
        server.stop()


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(handle)]


def _numbers(result: dict[str, Any]) -> dict[str, Any]:
    """A result.json without what differs between any two runs (times, the files a run
    keeps, the seal over them)."""
    drop = ("wall_s", "files", "record_sha256", "experiment_hash")
    return {k: v for k, v in result.items() if k not in drop}


def _result(out: Path, condition: str, run: int) -> dict[str, Any]:
    return json.loads((out / "conditions" / condition / f"run-{run}" / "result.json").read_text())


def _check_a_tracker_changes_no_number(sweep: dict[str, Any]) -> None:
    reference, tracked = sweep["reference"], sweep["tracked"]
    for condition in CONDITIONS:
        assert (
            tracked["conditions"][condition]["final_returns"]
            == reference["conditions"][condition]["final_returns"]
        )
        for run in range(RUNS):
            for out in ("reference_dir", "tracked_dir"):
                assert (sweep[out] / "conditions" / condition / f"run-{run}").is_dir()
            path = Path("conditions") / condition / f"run-{run}" / "episodes.csv"
            assert _rows(sweep["tracked_dir"] / path) == _rows(sweep["reference_dir"] / path)
            assert _numbers(_result(sweep["tracked_dir"], condition, run)) == _numbers(
                _result(sweep["reference_dir"], condition, run)
            )


def _accumulator(path: Path) -> EventAccumulator:
    accumulator = EventAccumulator(str(path), size_guidance={"scalars": 0, "images": 0})
    accumulator.Reload()
    return accumulator


def _check_tensorboard_reads_every_episode_the_hparams_and_the_final_figures(
    sweep: dict[str, Any],
) -> None:
    out = sweep["tracked_dir"]
    root = out / "tracking" / "tensorboard"
    config = json.loads((out / "experiment.json").read_text())["config"]
    for condition in CONDITIONS:
        for run in range(RUNS):
            run_dir = root / condition / f"run-{run}"
            # one event file per run, the redone run's too (replaced, not added beside)
            assert len(list(run_dir.glob("events.out.tfevents.*"))) == 1
            events = _accumulator(run_dir)
            rows = _rows(out / "conditions" / condition / f"run-{run}" / "episodes.csv")
            returns = events.Scalars("episode/return")
            assert [e.step for e in returns] == list(range(EPISODES))
            assert [e.value for e in returns] == pytest.approx(
                [float(r["ret"]) for r in rows], rel=1e-6
            )
            assert [e.value for e in events.Scalars("episode/steps")] == [
                float(r["steps"]) for r in rows
            ]
            assert [e.value for e in events.Scalars("episode/reached_goal")] == [
                float(r["reached_goal"] == "True") for r in rows
            ]
            result = _result(out, condition, run)
            assert events.Scalars("final/final_return")[0].value == pytest.approx(
                result["final_return"], rel=1e-6
            )
            content = events.PluginTagToContent("hparams")
            start = plugin_data_pb2.HParamsPluginData.FromString(
                content["_hparams_/session_start_info"]
            ).session_start_info
            assert start.hparams["condition"].string_value == condition
            assert start.hparams["run"].number_value == run
            assert start.hparams["episodes"].number_value == EPISODES
            learner = config["conditions_resolved"][condition]["learner"]
            assert start.hparams["agent.learner.type"].string_value == learner["type"]
            assert start.hparams["agent.learner.alpha"].number_value == learner["alpha"]
            if condition == "primitive":  # the condition's override, beside the config
                assert start.hparams["override.agent.actions.type"].string_value == "primitive"
            assert "_hparams_/session_end_info" in content
    # the options runs carry their causal map picture; the experiment its figures
    assert _accumulator(root / "options" / "run-0").Images("causal_map")
    figures = _accumulator(root / "experiment").Tags()["images"]
    assert "figures/figure4_learning_curves" in figures


def _mlflow_runs(client: MlflowClient, view: int = ViewType.ACTIVE_ONLY) -> list[Any]:
    experiment = client.get_experiment_by_name("paper")
    assert experiment is not None
    return list(client.search_runs([experiment.experiment_id], run_view_type=view))


def _check_mlflow_server_gets_every_run_nested_with_params_and_metrics(
    sweep: dict[str, Any],
) -> None:
    client, out = sweep["client"], sweep["tracked_dir"]
    runs = _mlflow_runs(client)
    parents = {r.info.run_name: r for r in runs if r.data.tags.get("sopta/kind") == "condition"}
    children = [r for r in runs if r.data.tags.get("sopta/kind") == "run"]
    assert set(parents) == set(CONDITIONS)
    # one MLflow run per (condition, run): the redone run is there once
    assert sorted(r.info.run_name for r in children) == sorted(
        f"{c}/run-{r}" for c in CONDITIONS for r in range(RUNS)
    )
    agents = json.loads((out / "experiment.json").read_text())["config"]["conditions_resolved"]
    for child in children:
        condition, run = child.data.tags["sopta/condition"], int(child.data.tags["sopta/run"])
        assert child.data.tags["mlflow.parentRunId"] == parents[condition].info.run_id
        assert child.info.status == "FINISHED"
        params = child.data.params
        assert params["condition"] == condition and params["run"] == str(run)
        expected = flat_params(agents[condition], "agent.")
        assert {k: params[k] for k in expected} == {k: str(v) for k, v in expected.items()}
        history = client.get_metric_history(child.info.run_id, "episode/return")
        rows = _rows(out / "conditions" / condition / f"run-{run}" / "episodes.csv")
        assert sorted((m.step, m.value) for m in history) == [
            (i, pytest.approx(float(r["ret"]))) for i, r in enumerate(rows)
        ]
        result = _result(out, condition, run)
        assert child.data.metrics["final_return"] == pytest.approx(result["final_return"])
        if condition == "options":
            artifacts = [a.path for a in client.list_artifacts(child.info.run_id)]
            assert "causal_map.png" in artifacts
    for parent in parents.values():
        assert "summary.final_return.mean" in parent.data.metrics
        figures = [a.path for a in client.list_artifacts(parent.info.run_id, "figures")]
        assert "figures/figure4_learning_curves.png" in figures
    # what the interrupted attempt logged of the redone run was replaced (deleted), not kept
    deleted = [
        r
        for r in _mlflow_runs(client, ViewType.DELETED_ONLY)
        if r.info.run_name == f"{REDONE[0]}/run-{REDONE[1]}"
    ]
    assert len(deleted) == 1


def _check_a_failing_tracker_warns_once_and_the_run_finishes_intact(sweep: dict[str, Any]) -> None:
    for caught in sweep["warnings"]:
        failures = [w for w in caught if issubclass(w.category, TrackerWarning)]
        assert len(failures) == 1, [str(w.message) for w in failures]
        assert "'mlflow#2'" in str(failures[0].message)
    out = sweep["tracked_dir"]
    store = ResultsStore(out)
    assert all(store.run_done(c, r) for c in CONDITIONS for r in range(RUNS))
    assert (out / "summary.json").is_file()


def _check_replay_animates_a_kept_episode(sweep: dict[str, Any], tmp_path: Path) -> None:
    from PIL import Image

    tmp_path.mkdir()
    out = sweep["tracked_dir"]
    gif = tmp_path / "greedy.gif"
    replay = ["replay", str(out), "--condition", "options", "--max-frames", "6", "--out", str(gif)]
    assert main(replay) == 0
    with Image.open(gif) as image:
        assert image.n_frames > 1
    episode = tmp_path / "episode.gif"
    code = main(
        ["replay", str(out), "--run", "0", "--episode", "1", "--max-frames", "5", "--out",
         str(episode)]
    )  # fmt: skip
    assert code == 0
    with Image.open(episode) as image:
        assert 1 < image.n_frames <= 5
    png = tmp_path / "frame.png"
    assert main(["replay", str(out), "--frame", "3", "--out", str(png)]) == 0
    with Image.open(png) as image:
        assert image.format == "PNG"


def _check_replay_of_a_run_that_kept_nothing_says_how_to_keep_it(
    sweep: dict[str, Any], capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    out = sweep["reference_dir"]
    assert main(["replay", str(out), "--out", str(out.parent / "x.gif")]) == 2
    error = capsys.readouterr().err
    assert "kept no trajectory of the greedy episode (kept: none)" in error
    assert "keep_trajectories: [greedy]" in error
    assert not (out.parent / "x.gif").exists()


def test_a_sweep_followed_by_tensorboard_and_a_local_mlflow_server(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with _sweep(tmp_path) as sweep:
        _check_a_tracker_changes_no_number(sweep)
        _check_tensorboard_reads_every_episode_the_hparams_and_the_final_figures(sweep)
        _check_mlflow_server_gets_every_run_nested_with_params_and_metrics(sweep)
        _check_a_failing_tracker_warns_once_and_the_run_finishes_intact(sweep)
        _check_replay_animates_a_kept_episode(sweep, tmp_path / "replays")
        _check_replay_of_a_run_that_kept_nothing_says_how_to_keep_it(sweep, capsys)


def test_tracking_config_errors_say_where(tmp_path: Path) -> None:
    with pytest.raises(
        sopta.ConfigError,
        match=r"tracking\.0\.type: unknown tracker type 'tensorbord'; did you mean 'tensorboard'",
    ):
        load_experiment(PAPER, ["tracking=[{type: tensorbord}]"])
    with pytest.raises(sopta.ConfigError, match="flush_s"):
        load_experiment(PAPER, ["tracking=[{type: tensorboard, flush_s: 0}]"])
    with pytest.raises(
        sopta.ConfigError, match=r"episode 9 is not a training episode \(episodes: 4"
    ):
        load_experiment(PAPER, ["episodes=4", "evaluation.keep_trajectories=[greedy, 9]"])


def test_a_grid_condition_sends_its_values_as_overrides() -> None:
    from sopta._experiment.tracking import condition_overrides

    experiment = load_experiment(ROOT / "configs" / "ablations" / "feature_grid.yaml")
    for name, point in experiment.grid["conditions"].items():
        overrides = condition_overrides(experiment, name)
        for key, value in point["values"].items():
            assert overrides[key] == value


class _Recorder(Tracker):
    """Writes down every call it receives, in order."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, Any]] = []

    def start_experiment(self, experiment: ExperimentStarted) -> None:
        self.calls.append(("start_experiment", experiment.experiment))

    def start_run(self, run: RunStarted) -> None:
        self.calls.append(("start_run", run.name))

    def log_episode(self, episode: EpisodeLogged) -> None:
        self.calls.append(("log_episode", episode.episode))

    def end_run(self, run: RunFinished) -> None:
        self.calls.append(("end_run", run.metrics["final_return"]))

    def end_experiment(self, experiment: ExperimentFinished) -> None:
        self.calls.append(("end_experiment", experiment.experiment))


def test_the_feed_sends_each_episode_as_its_row_is_written_before_the_run_commits(
    tmp_path: Path,
) -> None:
    store = ResultsStore(tmp_path)
    attempt = store.begin_run("c", 0, "a1")
    started = ExperimentStarted("demo", tmp_path, ("c",), 1, 3, False)
    recorder = _Recorder()
    feed = TrackingFeed([("recorder", recorder)], store, started)
    run = RunStarted("demo", "c", 0, {"seed": 0}, {}, 0, "h")
    feed.follow("c", 0, "a1", run)
    feed.start()
    feed._stop_thread()  # the test drains by hand: no timing in it

    def row(episode: int) -> dict[str, Any]:
        return {
            "episode": episode, "ret": float(episode), "steps": 5, "decisions": 2,
            "collisions": 0, "reached_goal": False, "wall_s": 0.1, "peeks": 0,
        }  # fmt: skip

    with EpisodeLog(attempt / "episodes.csv") as log:
        feed._drain()  # only the header: the run has not started for the trackers yet
        assert recorder.calls == [("start_experiment", "demo")]
        log.append(row(0))
        log.append(row(1))
        feed._drain()
        assert recorder.calls[1:] == [
            ("start_run", "c/run-0"),
            ("log_episode", 0),
            ("log_episode", 1),
        ]
        log._handle.write("2,2.0,5,")  # a row half-written: not sent until it is whole
        log._handle.flush()
        feed._drain()
        assert len(recorder.calls) == 4
    with (attempt / "episodes.csv").open("ab") as handle:
        handle.write(b"2,0,False,0.1,0\r\n")  # the row made whole
    attempt.rename(store.run_dir("c", 0))  # what the driver's commit does
    feed.committed("c", 0, {"final_return": 1.5})
    feed.finish({"conditions": {}}, [])
    assert recorder.calls[4:] == [("log_episode", 2), ("end_run", 1.5), ("end_experiment", "demo")]


def test_a_tracker_that_cannot_write_warns_once_and_is_switched_off(tmp_path: Path) -> None:
    from sopta_plugins.tensorboard_tracker import TensorBoardConfig
    from sopta_plugins.tensorboard_tracker._tracker import TensorBoardTracker

    blocked = tmp_path / "a-file"
    blocked.write_text("not a directory")  # as a full or read-only disk: writing fails
    tracker = TensorBoardTracker(TensorBoardConfig(log_dir=str(blocked / "tb")))
    store = ResultsStore(tmp_path / "results")
    started = ExperimentStarted("demo", store.root, ("c",), 1, 3, False)
    feed = TrackingFeed([("tensorboard", tracker)], store, started)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        feed.start()
        feed.committed("c", 0, {"final_return": 0.0})
        feed.finish({"conditions": {}}, [])
    messages = [str(w.message) for w in caught if issubclass(w.category, TrackerWarning)]
    assert len(messages) == 1
    assert "tracker 'tensorboard' failed in start_experiment" in messages[0]


def test_validate_refuses_a_tracker_it_cannot_build(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import builtins

    real_import = builtins.__import__

    def no_tensorboard(name: str, *args: Any, **kwargs: Any) -> Any:
        if name.startswith("tensorboard"):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_tensorboard)
    for module in [m for m in sys.modules if m.startswith("sopta_plugins.tensorboard_tracker.")]:
        monkeypatch.delitem(sys.modules, module)
    code = main(["validate", str(PAPER), "--set", "tracking=[{type: tensorboard}]"])
    assert code == 2
    assert "install it with pip install 'sopta[tensorboard]'" in capsys.readouterr().err


def test_replay_refuses_an_mp4_without_ffmpeg_and_an_unknown_format(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import shutil

    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert main(["replay", str(tmp_path), "--out", str(tmp_path / "a.mp4")]) == 2
    assert "an .mp4 needs ffmpeg on PATH (none found); write a .gif" in capsys.readouterr().err
    assert main(["replay", str(tmp_path), "--out", str(tmp_path / "a.avi")]) == 2
    assert "write a .gif, an .mp4 or a .png" in capsys.readouterr().err
