"""The experiment driver and results store, on the fake components (fast, in-process).

The real components are exercised end to end in tests/test_reproduction.py."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import sopta
from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment

CONFIG = """\
name: fake-demo
plugins: [fake_plugin]
runs: 3
episodes: 6
agent:
  world: {type: corridor, length: 5}
  explorer: {type: fake_explorer, steps: 20}
  feature_learner: {type: fixed_prototypes, units: 4}
  actions: {type: options}
  learner: {type: fake_learner}
  causal_map: null  # fake_plugin has none
conditions:
  primitive: {agent.actions.type: primitive}
  options: {}
"""


def _experiment(tmp_path: Path, text: str = CONFIG):  # type: ignore[no-untyped-def]
    path = tmp_path / "fake.yaml"
    path.write_text(text, encoding="utf-8")
    return load_experiment(path)


def _strip_wall(summary: dict) -> dict:  # type: ignore[type-arg]
    return {k: v for k, v in summary.items() if k != "wall_s"}


def test_run_writes_the_whole_store(tmp_path: Path) -> None:
    out = tmp_path / "out"
    summary = run_experiment(_experiment(tmp_path), out, quiet=True)
    assert set(summary["conditions"]) == {"primitive", "options"}
    options = summary["conditions"]["options"]
    assert options["runs"] == 3 and options["episodes"] == 6
    assert set(options["final_return"]) == {"mean", "se", "ci95"}
    # the corridor goal is 5 cells ahead: primitives need 5 decisions, TF(3)+HC(1) options 2
    assert summary["conditions"]["primitive"]["greedy"]["decisions_to_goal"] == 5
    assert options["greedy"] == {
        "reached_goal": 1.0,
        "decisions_to_goal": 2.0,
        "steps_to_goal": 5.0,
        # evaluation.greedy_episodes (default 1): the share of them per run, over runs
        "episodes_per_run": 1,
        "starts": "start",
        "goal_share": {
            "mean": 1.0,
            "se": 0.0,
            "ci95": [1.0, 1.0],
            "interval_over": "runs",  # no feature_sets: every run is independent
            "independent_units": 3,
        },
        "goal_shares": [1.0, 1.0, 1.0],
    }
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk == summary
    meta = json.loads((out / "experiment.json").read_text())
    assert meta["experiment"] == "fake-demo" and meta["sopta_version"] == sopta.__version__
    assert "fake_plugin" in meta["plugins"]
    log = (out / "conditions" / "options" / "run-0" / "episodes.csv").read_text().splitlines()
    assert log[0] == "episode,ret,steps,decisions,collisions,reached_goal,wall_s,peeks"
    assert len(log) == 7
    assert (out / "figures" / "figure4_learning_curves.png").is_file()
    assert (out / "figures" / "figure3_prototypes.png").is_file()
    # one feature set shared by both conditions
    assert len(list((out / "features").iterdir())) == 1


def test_a_non_empty_directory_is_refused_without_resume(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "precious.txt").write_text("keep me")
    with pytest.raises(sopta.SoptaError, match="is not empty"):
        run_experiment(_experiment(tmp_path), out, quiet=True)
    assert (out / "precious.txt").read_text() == "keep me"


def test_resume_after_a_crash_gives_the_uninterrupted_numbers(tmp_path: Path) -> None:
    out = tmp_path / "out"
    experiment = _experiment(tmp_path)
    reference = run_experiment(experiment, out, quiet=True)
    # simulate kill -9 in the middle of run 1 of 'options': no result.json, a torn last row
    run_dir = out / "conditions" / "options" / "run-1"
    (run_dir / "result.json").unlink()
    log = run_dir / "episodes.csv"
    text = log.read_text()
    log.write_text(text[: len(text) // 2])
    (out / "summary.json").unlink()
    # and before the features of run 2 were written
    for path in (out / "features").rglob("set-2.*"):
        path.unlink()
    with pytest.raises(sopta.SoptaError, match="is not empty"):
        run_experiment(experiment, out, quiet=True)
    resumed = run_experiment(experiment, out, resume=True, quiet=True)
    assert _strip_wall(resumed) == _strip_wall(reference)
    assert len(log.read_text().splitlines()) == 7


def test_resume_refuses_a_directory_of_another_experiment(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run_experiment(_experiment(tmp_path), out, quiet=True)
    other = _experiment(tmp_path, CONFIG.replace("episodes: 6", "episodes: 5"))
    with pytest.raises(sopta.SoptaError, match="with another config"):
        run_experiment(other, out, resume=True, quiet=True)


def test_a_damaged_log_never_reaches_the_aggregate(tmp_path: Path) -> None:
    from sopta._experiment.store import ResultsStore

    out = tmp_path / "out"
    run_experiment(_experiment(tmp_path), out, quiet=True)
    store = ResultsStore(out)
    log = store.episodes_file("options", 0)
    good = log.read_bytes()
    log.write_bytes(good + b"6,99999.0,1")  # a torn extra row
    with pytest.raises(sopta.SoptaError, match=r"episodes\.csv has 7 rows, result\.json says 6"):
        store.read_episodes("options", 0)
    ret = good.splitlines()[3].split(b",")[1]
    log.write_bytes(good.replace(ret, b"0.0", 1))  # another return, same row count
    with pytest.raises(sopta.SoptaError, match="does not match its sha256"):
        store.read_episodes("options", 0)
    log.write_bytes(good)
    assert len(store.read_episodes("options", 0)["ret"]) == 6
    # the progress display reads a log as far as it is written
    log.write_bytes(good + b"6,99999.0,1")
    assert len(store.read_episodes("options", 0, complete_only=False)["ret"]) == 6
    store.result_file("options", 0).unlink()
    with pytest.raises(sopta.SoptaError, match="not complete"):
        store.read_episodes("options", 0)


def test_the_progress_display_reads_the_attempt_being_written(tmp_path: Path) -> None:
    from sopta._experiment.store import EpisodeLog, ResultsStore

    store = ResultsStore(tmp_path / "out")
    attempt = store.begin_run("options", 0, "abc123")
    with EpisodeLog(attempt / "episodes.csv") as log:
        for episode in range(3):
            row = {"episode": episode, "ret": 1.5, "steps": 2, "decisions": 1, "collisions": 0}
            log.append({**row, "reached_goal": False, "wall_s": 0.1, "peeks": 0})
    assert log.rows == 3
    assert not store.run_done("options", 0)  # written, but not committed
    assert len(store.read_episodes("options", 0, complete_only=False)["ret"]) == 3
    with pytest.raises(sopta.SoptaError, match="not complete"):
        store.read_episodes("options", 0)


def test_atomic_writes_get_the_umask_mode_without_touching_the_umask(tmp_path: Path) -> None:
    """A written file has 0o666 less the umask, like any new file, and the umask is never set
    (os.umask is process-wide: toggling it to read it races with other threads' files)."""
    import subprocess
    import sys

    code = (
        "import os, sys\n"
        "os.umask(0o027)\n"
        "from sopta._base.state_io import atomic_write_bytes\n"
        "def refuse(mask): raise AssertionError('os.umask was called')\n"
        "os.umask = refuse\n"
        "atomic_write_bytes(sys.argv[1], b'data')\n"
        "print(oct(os.stat(sys.argv[1]).st_mode & 0o777))\n"
    )
    target = tmp_path / "sub" / "file.bin"
    result = subprocess.run(
        [sys.executable, "-c", code, str(target)], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "0o640" and target.read_bytes() == b"data"
    assert [p.name for p in target.parent.iterdir()] == ["file.bin"]  # no temporary left
