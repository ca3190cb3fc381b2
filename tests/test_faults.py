"""Fault injection: the real ``sopta`` command line against concurrent writers, kills,
interrupts, damaged files, edited inputs and crafted state files (issue 12).

Every case asserts an outcome -- a clear message, or a correct result -- and that no number in
summary.json differs from an undisturbed run of the same config. The budgets are tiny (2 runs x
3 episodes, short explorations) so that the whole file runs in the default suite.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import sopta

pytestmark = pytest.mark.filterwarnings("ignore:random_walk. exploration covered")

ROOT = Path(__file__).resolve().parents[1]
TMAZE = ROOT / "configs" / "maps" / "tmaze.yaml"
SOPTA = str(Path(sys.executable).with_name("sopta"))

CONFIG = """\
name: faults
seed: 3
runs: 2
episodes: 3
runner: {type: local, workers: 1}
evaluation: {final_window: 2}
agent:
  world: {type: laser_maze, map: t.yaml, max_steps: 150}
  explorer: {type: random_walk, steps: 400, restart_every: 200, min_coverage: 0.0}
  feature_learner: {type: gng, max_nodes: 10, insertion_interval: 50}
  actions: {type: options}
  learner: {type: sarsa_lambda}
conditions:
  primitive: {agent.actions: {type: primitive}}
  options: {}
"""


# -- helpers ------------------------------------------------------------------------------------
def run_cli(*args: str, cwd: Path, timeout: float = 180) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [SOPTA, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False
    )


def start_cli(*args: str, cwd: Path) -> subprocess.Popen[str]:
    """The CLI in a session of its own, so that a test can signal its whole process group."""
    return subprocess.Popen(
        [SOPTA, *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def numbers(out: Path) -> dict[str, Any]:
    """Every number of summary.json except the wall time."""
    summary = json.loads((out / "summary.json").read_text())
    summary.pop("wall_s")
    return dict(summary)


def wait_for(condition: Callable[[], Any], timeout: float = 60.0, what: str = "") -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.002)
    raise AssertionError(f"timed out waiting for {what or condition}")


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a process, None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text.rsplit(")", 1)[1].split()
    return fields[0], int(fields[1])


def alive(pid: int) -> bool:
    stat = _stat(pid)
    return stat is not None and stat[0] not in ("Z", "X")


def pool_workers(pid: int) -> list[int]:
    """The spawned pool workers among the children of ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _stat(int(entry.name))
            if stat is not None and stat[1] == pid:
                try:
                    cmdline = (entry / "cmdline").read_bytes()
                except OSError:
                    continue
                if b"spawn_main" in cmdline:
                    found.append(int(entry.name))
    return found


def snapshot(out: Path) -> dict[str, tuple[int, int]]:
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns) for p in out.rglob("*") if p.is_file()}


def no_traceback(stderr: str) -> None:
    assert "Traceback" not in stderr and "Fatal Python error" not in stderr, stderr
    assert "internal error" not in stderr, stderr


def line_of(path: Path, text: str) -> int:
    """1-based line of the first line of ``path`` that contains ``text``."""
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if text in line:
            return number
    raise AssertionError(f"{text!r} not in {path}")


@dataclass
class Project:
    """A config directory (exp.yaml and its map t.yaml) and an undisturbed run of it."""

    root: Path
    reference: Path
    numbers: dict[str, Any]

    def copy_results(self, name: str, source: Path | None = None) -> Path:
        target = self.root / name
        shutil.rmtree(target, ignore_errors=True)
        shutil.copytree(source or self.reference, target)
        return target

    def run(self, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
        return run_cli("run", "exp.yaml", "--out", str(out), "--quiet", *extra, cwd=self.root)


def _project(root: Path, text: str) -> Project:
    shutil.copy(TMAZE, root / "t.yaml")
    (root / "exp.yaml").write_text(text, encoding="utf-8")
    reference = root / "reference"
    result = run_cli("run", "exp.yaml", "--out", str(reference), "--quiet", cwd=root)
    assert result.returncode == 0, result.stderr
    return Project(root, reference, numbers(reference))


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Project:
    return _project(tmp_path_factory.mktemp("faults"), CONFIG)


@pytest.fixture(scope="module")
def slow(tmp_path_factory: pytest.TempPathFactory) -> Project:
    """Feature jobs of several seconds each: long enough to kill the main process while its
    pool workers are busy (the task jobs stay as short as in CONFIG)."""
    text = CONFIG.replace("steps: 400, restart_every: 200", "steps: 250000, restart_every: 3000")
    return _project(tmp_path_factory.mktemp("slow"), text)


# -- 1. one writer per results directory ----------------------------------------------------
def test_two_writers_started_together_one_is_refused(project: Project) -> None:
    out = project.root / "together"
    shutil.rmtree(out, ignore_errors=True)
    args = ("run", "exp.yaml", "--out", str(out), "--quiet")
    first, second = start_cli(*args, cwd=project.root), start_cli(*args, cwd=project.root)
    outcomes = []
    for process in (first, second):
        _, err = process.communicate(timeout=180)
        outcomes.append((process.pid, process.returncode, err))
    codes = sorted(code for _, code, _ in outcomes)
    assert codes == [0, 2], outcomes
    winner = next(pid for pid, code, _ in outcomes if code == 0)
    refusal = next(err for _, code, err in outcomes if code == 2)
    assert (
        f"is being written by another sopta run (pid {winner}" in refusal
        or "it holds the finished experiment" in refusal
    ), refusal
    assert numbers(out) == project.numbers


def test_a_second_writer_and_a_resume_are_refused_while_a_run_is_live(project: Project) -> None:
    out = project.root / "live"
    shutil.rmtree(out, ignore_errors=True)
    writer = start_cli("run", "exp.yaml", "--out", str(out), "--quiet", cwd=project.root)
    try:
        wait_for(lambda: (out / "experiment.json").is_file(), what="the writer to start")
        os.kill(writer.pid, signal.SIGSTOP)  # hold it mid-run, lock and all
        plain = start_cli("run", "exp.yaml", "--out", str(out), "--quiet", cwd=project.root)
        resume = start_cli("run", "exp.yaml", "--out", str(out), "--resume", cwd=project.root)
        for other in (plain, resume):
            _, err = other.communicate(timeout=120)
            assert other.returncode == 2, err
            assert f"is being written by another sopta run (pid {writer.pid}" in err, err
            assert "exp.yaml --out" in err  # the holder's command
    finally:
        os.kill(writer.pid, signal.SIGCONT)
    _, err = writer.communicate(timeout=180)
    assert writer.returncode == 0, err
    assert numbers(out) == project.numbers


def test_a_stale_lock_file_never_blocks_a_resume(project: Project) -> None:
    out = project.copy_results("stale-lock")
    (out / ".lock").write_text('{"pid": 999999, "host": "gone", "started": "", "command": "x"}')
    (out / "summary.json").unlink()
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    assert numbers(out) == project.numbers


# -- 2 and 7. damaged files of a complete run are verified and redone ---------------------------
def _rows(path: Path) -> list[bytes]:
    return path.read_bytes().split(b"\r\n")


def _edit_row(path: Path, row: int, edit: Callable[[list[bytes]], list[bytes]]) -> None:
    lines = _rows(path)
    lines[row] = b",".join(edit(lines[row].split(b",")))
    path.write_bytes(b"\r\n".join(lines))


def _truncate(path: Path, keep: float = 0.5) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


def _feature(out: Path, name: str) -> Path:
    return next((out / "features").glob(f"*/{name}"))


def _run(out: Path, condition: str, run: int, name: str) -> Path:
    return out / "conditions" / condition / f"run-{run}" / name


#: each group damages several independent files of one copy of the reference; the resume must
#: name every one and end with the reference's numbers
DAMAGE: dict[str, tuple[Callable[[Path], None], list[str]]] = {
    "episode logs": (
        lambda out: (
            _truncate(_run(out, "options", 1, "episodes.csv")),
            _edit_row(_run(out, "primitive", 0, "episodes.csv"), 2, lambda f: f[:-1]),
            _edit_row(_run(out, "options", 0, "episodes.csv"), 1, lambda f: [f[0], b"abc", *f[2:]]),
            _run(out, "primitive", 1, "episodes.csv").unlink(),
        ),
        [
            r"redoing conditions/options/run-1: episodes.csv has 1 rows, result.json says 3",
            r"redoing conditions/primitive/run-0: episodes.csv does not match its sha256",
            r"redoing conditions/options/run-0: episodes.csv does not match its sha256",
            r"redoing conditions/primitive/run-1: episodes.csv is missing",
        ],
    ),
    "an edited return": (
        lambda out: _edit_row(
            _run(out, "options", 1, "episodes.csv"), 3, lambda f: [f[0], b"12345.0", *f[2:]]
        ),
        [r"redoing conditions/options/run-1: episodes.csv does not match its sha256"],
    ),
    "run files": (
        lambda out: (
            _truncate(_run(out, "primitive", 0, "greedy.json")),
            _truncate(_run(out, "primitive", 1, "policy.npz")),
            _run(out, "options", 0, "result.json").write_text('{"final_return": 1e9'),
            _run(out, "options", 1, "result.json").write_text("[]"),
        ),
        [
            r"redoing conditions/primitive/run-0: greedy.json does not match its sha256",
            r"redoing conditions/primitive/run-1: policy.npz does not match its sha256",
            r"redoing conditions/options/run-0: result.json is corrupted",
            r"redoing conditions/options/run-1: result.json is corrupted",
        ],
    ),
    "features and experiment files": (
        lambda out: (
            _truncate(_feature(out, "set-0.npz")),
            _feature(out, "set-1.json").write_text("{"),
            (out / "progress.json").write_text('{"wall_s": '),
            (out / "summary.json").write_text("{"),
            (out / "config.yaml").unlink(),
            _truncate(out / "figures" / "figure4_learning_curves.png", 0.1),
            (out / ".progress.json.k2j3h4.tmp").write_text('{"wall'),
        ),
        [
            r"redoing features/\w+/set-0: set-0.npz does not match the sha256",
            r"redoing features/\w+/set-1: set-1.json is corrupted",
            r"progress.json is corrupted \(a timing file\)",
        ],
    ),
    "identity files": (
        lambda out: (
            (out / "experiment.json").write_text('{"experiment": '),
            _feature(out, "set-0.json").unlink(),
        ),
        [
            r"rewrote the damaged .*experiment.json",
            r"redoing features/\w+/set-0: set-0.json is missing",
        ],
    ),
}


@pytest.mark.parametrize("group", list(DAMAGE))
def test_resume_repairs_damaged_files_and_names_them(project: Project, group: str) -> None:
    damage, messages = DAMAGE[group]
    out = project.copy_results(f"damaged-{group.replace(' ', '-')}")
    damage(out)
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    for message in messages:
        assert re.search(message, result.stderr), (message, result.stderr)
    assert numbers(out) == project.numbers
    assert not list(out.rglob("*.tmp")) and not list(out.rglob(".run-*"))
    assert (out / "config.yaml").is_file()
    png = (out / "figures" / "figure4_learning_curves.png").read_bytes()
    assert png.startswith(b"\x89PNG") and png.endswith(b"IEND\xaeB`\x82")
    if group == "episode logs":
        again = project.run(out, "--resume")  # a second resume finds nothing to redo
        assert again.returncode == 0 and "redoing" not in again.stderr, again.stderr


def test_a_damaged_experiment_json_with_foreign_results_is_a_clear_refusal(
    project: Project,
) -> None:
    out = project.copy_results("foreign")
    result_file = _run(out, "options", 0, "result.json")
    result = json.loads(result_file.read_text())
    result_file.write_text(json.dumps({**result, "experiment_hash": "0123456789abcdef"}))
    (out / "experiment.json").write_text("")
    before = (out / "summary.json").read_bytes()
    refused = project.run(out, "--resume")
    assert refused.returncode == 2
    assert "experiment.json" in refused.stderr and "--overwrite" in refused.stderr
    no_traceback(refused.stderr)
    assert (out / "summary.json").read_bytes() == before


def test_results_left_by_an_orphaned_worker_are_never_trusted(project: Project) -> None:
    """A worker that outlived its parent may have written a whole attempt directory, result
    and all: it was never committed, so a resume discards it (and says so)."""
    out = project.copy_results("orphan")
    committed = _run(out, "options", 1, "result.json").parent
    orphan = out / "conditions" / "options" / ".run-1.0badc0ffee00"
    shutil.copytree(committed, orphan)
    shutil.rmtree(committed)
    _edit_row(orphan / "episodes.csv", 1, lambda f: [f[0], b"99999.0", *f[2:]])
    loose = _feature(out, "set-1.npz").with_name(".set-1.attempt-0badc0ffee00.npz")
    loose.write_bytes(b"not a feature file")
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    assert "discarded conditions/options/.run-1.0badc0ffee00" in result.stderr
    assert not orphan.exists() and not loose.exists()
    assert numbers(out) == project.numbers


# -- 3. inputs are identified by content -----------------------------------------------------
def test_an_edited_map_is_refused_on_resume_naming_the_file(
    project: Project, tmp_path: Path
) -> None:
    shutil.copy(project.root / "exp.yaml", tmp_path / "exp.yaml")
    shutil.copy(project.root / "t.yaml", tmp_path / "t.yaml")
    out = tmp_path / "out"
    shutil.copytree(project.reference, out)
    (out / "summary.json").unlink()
    moved = run_cli("run", "exp.yaml", "--out", str(out), "--resume", "--quiet", cwd=tmp_path)
    assert moved.returncode == 0, moved.stderr  # same content elsewhere: the same experiment
    assert numbers(out) == project.numbers
    before = (out / "summary.json").read_bytes()
    text = (tmp_path / "t.yaml").read_text()
    (tmp_path / "t.yaml").write_text(text.replace("goal: {x: 5.0, y: 0.5}", "goal: {x: 5.0, y: 1}"))
    refused = run_cli("run", "exp.yaml", "--out", str(out), "--resume", "--quiet", cwd=tmp_path)
    assert refused.returncode == 2
    assert "input file t.yaml (named in agent.world) changed since the experiment started" in (
        refused.stderr
    )
    no_traceback(refused.stderr)
    assert (out / "summary.json").read_bytes() == before


@pytest.mark.parametrize(
    ("phase", "job"),
    [
        ("feature_job", "feature job (features "),
        ("task_job", "task job (condition 'primitive', run 0)"),
    ],
)
def test_a_map_edited_during_a_run_stops_it_naming_the_file_and_the_job(
    tmp_path: Path, phase: str, job: str
) -> None:
    from sopta._config.models import load_experiment
    from sopta._experiment.driver import run_experiment
    from sopta_plugins.local_runner import LocalRunner

    shutil.copy(TMAZE, tmp_path / "t.yaml")
    (tmp_path / "exp.yaml").write_text(CONFIG)

    class EditsTheMap(LocalRunner):
        """Runs the jobs serially, but edits the map before the jobs of one phase."""

        def map(self, fn, items, on_result):  # type: ignore[no-untyped-def]
            if fn.__name__ == phase:
                with (tmp_path / "t.yaml").open("a") as handle:
                    handle.write("# edited\n")
            super().map(fn, items, on_result)

    experiment = load_experiment(tmp_path / "exp.yaml")
    with pytest.raises(sopta.SoptaError) as info:
        run_experiment(experiment, tmp_path / "out", quiet=True, runner=EditsTheMap(1))
    message = str(info.value)
    assert re.search(r"job 0 of [24] failed", message) and job in message, message
    if phase == "feature_job":
        assert "feature set 0, used by primitive, options)" in message
    assert "t.yaml" in message and "changed while the experiment was running" in message


# -- 4 and 5. bad input is caught before any work starts -----------------------------------------
BAD_MAPS = {
    "crossed.yaml": "boundary: [[0, 0], [4, 4], [4, 0], [0, 4]]\nstart: {x: 1, y: 2}\n"
    "goal: {x: 3, y: 2}\n",
    "crossed_obstacle.yaml": "boundary: [[0, 0], [10, 0], [10, 10], [0, 10]]\n"
    "obstacles:\n  - [[2, 2], [4, 4], [4, 2], [2, 4]]\nstart: {x: 1, y: 1}\ngoal: {x: 8, y: 8}\n",
    "broken.yaml": "name: broken\nboundary: [[0, 0], [1,\n",
    "nan.yaml": "boundary: [[0, 0], [10, 0], [10, .nan], [0, 10]]\nstart: {x: 1, y: 1}\n"
    "goal: {x: 8, y: 8}\n",
    "far.yaml": "boundary: [[0, 0], [10, 0], [10, 10], [0, 10]]\n"
    "start: {x: 1.0e+308, y: 1}\ngoal: {x: 8, y: 8}\n",
}

#: config name -> (world section, expected message: {line} is the line of the config's key,
#: {map} the map file's path)
BAD_WORLDS = {
    "crossed": (
        "map: crossed.yaml",
        "{cfg}:{line}: agent.world.map: {map}:1: boundary is not a valid polygon: "
        "Self-intersection",
        "map:",
    ),
    "crossed_obstacle": (
        "map: crossed_obstacle.yaml",
        "{cfg}:{line}: agent.world.map: {map}:3: obstacle 0 is not a valid polygon: "
        "Self-intersection",
        "map:",
    ),
    "broken": (
        "map: broken.yaml",
        "{cfg}:{line}: agent.world.map: {map}:3: YAML syntax error",
        "map:",
    ),
    "missing": (
        "map: no_such_map.yaml",
        "{cfg}:{line}: agent.world.map: map 'no_such_map.yaml' is neither a built-in map",
        "map:",
    ),
    "nan_map": (
        "map: nan.yaml",
        "{cfg}:{line}: agent.world.map: {map}:1: boundary.2.1: must be a finite number, got nan",
        "map:",
    ),
    "far_map_start": (
        "map: far.yaml",
        "{cfg}:{line}: agent.world.map: {map}:2: the map's start (1e+308, 1) is outside the map",
        "map:",
    ),
    "start_in_wall": (
        "map: t.yaml\n    start: {x: 2.0, y: 2.0}",
        "{cfg}:{line}: agent.world.start: (2, 2) is outside the free space of the map 'tmaze'",
        "start:",
    ),
    "start_outside": (
        "map: t.yaml\n    start: {x: 50.0, y: 5.0}",
        "{cfg}:{line}: agent.world.start: (50, 5) is outside the free space",
        "start:",
    ),
    "start_far": (
        "map: t.yaml\n    start: {x: 1.0e+308, y: 5.0}",
        "{cfg}:{line}: agent.world.start: (1e+308, 5) is outside the map",
        "start:",
    ),
    "start_nan": (
        "map: t.yaml\n    start: {x: .nan, y: 5.0}",
        "{cfg}:{line}: agent.world.start.x: must be a finite number, got nan (NaN and "
        "infinity are refused)",
        "start:",
    ),
    "heading_nan": (
        "map: t.yaml\n    start: {x: 1.0, y: 5.0, heading_deg: .nan}",
        "{cfg}:{line}: agent.world.start.heading_deg: must be a finite number",
        "start:",
    ),
    "goal_in_wall": (
        "map: t.yaml\n    goal: {x: 1.0, y: 1.0}",
        "{cfg}:{line}: agent.world.goal: (1, 1) is outside the free space",
        "goal:",
    ),
    "goal_radius_inf": (
        "map: t.yaml\n    goal_radius: .inf",
        "{cfg}:{line}: agent.world.goal_radius: must be a finite number, got inf",
        "goal_radius:",
    ),
}

BAD_VALUES = {
    "runs_true": (
        "runs: 2",
        "runs: true",
        "{cfg}:{line}: runs: expected an integer, got the boolean true",
        "runs:",
    ),
    "episodes_text": (
        "episodes: 3",
        "episodes: '3'",
        "{cfg}:{line}: episodes: expected an integer, got the string '3'",
        "episodes:",
    ),
    "alpha_nan": (
        "learner: {type: sarsa_lambda}",
        "learner: {type: sarsa_lambda, alpha: .nan}",
        "{cfg}:{line}: agent.learner.alpha: must be a finite number, got nan",
        "  learner:",
    ),
    "seed_float": ("seed: 3", "seed: 3.0", "{cfg}:{line}: seed: expected an integer", "seed:"),
}


def _world_config(world: str) -> str:
    return CONFIG.replace(
        "world: {type: laser_maze, map: t.yaml, max_steps: 150}",
        "world:\n    type: laser_maze\n    max_steps: 150\n    " + world,
    )


def test_validate_reports_every_bad_world_and_value_at_its_line(tmp_path: Path) -> None:
    shutil.copy(TMAZE, tmp_path / "t.yaml")
    for name, text in BAD_MAPS.items():
        (tmp_path / name).write_text(text)
    expected: dict[str, str] = {}
    for name, (world, message, key) in BAD_WORLDS.items():
        cfg = tmp_path / f"{name}.cfg.yaml"
        cfg.write_text(_world_config(world))
        map_name = re.search(r"map: (\S+)", world).group(1)  # type: ignore[union-attr]
        expected[name] = message.format(cfg=cfg, line=line_of(cfg, key), map=tmp_path / map_name)
    for name, (old, new, message, key) in BAD_VALUES.items():
        cfg = tmp_path / f"{name}.cfg.yaml"
        cfg.write_text(CONFIG.replace(old, new))
        expected[name] = message.format(cfg=cfg, line=line_of(cfg, key))
    files = sorted(str(p.name) for p in tmp_path.glob("*.cfg.yaml"))
    result = run_cli("validate", *files, cwd=tmp_path)
    assert result.returncode == 2
    assert f"{len(files)} of {len(files)} config(s) invalid" in result.stderr
    no_traceback(result.stderr)
    lines = result.stderr.splitlines()
    for name, message in expected.items():
        message = message.replace(str(tmp_path) + "/", "")
        assert any(message in line for line in lines), (name, message, result.stderr)


def test_a_failed_start_leaves_nothing_that_blocks_the_next_run(project: Project) -> None:
    bad = project.root / "bad_start.yaml"
    bad.write_text(_world_config("map: t.yaml\n    start: {x: 2.0, y: 2.0}"))
    out = project.root / "after-failed-start"
    shutil.rmtree(out, ignore_errors=True)
    failed = run_cli("run", bad.name, "--out", str(out), "--quiet", cwd=project.root)
    assert failed.returncode == 2
    line = line_of(bad, "start:")
    assert f"bad_start.yaml:{line}: agent.world.start: (2, 2) is outside the free space" in (
        failed.stderr
    )
    no_traceback(failed.stderr)
    assert not out.exists() or not any(out.iterdir())
    result = project.run(out)
    assert result.returncode == 0, result.stderr
    assert numbers(out) == project.numbers


def test_a_start_that_fails_in_its_first_job_leaves_nothing_behind(tmp_path: Path) -> None:
    from sopta._config.models import load_experiment
    from sopta._experiment.driver import run_experiment
    from sopta_plugins.local_runner import LocalRunner

    shutil.copy(TMAZE, tmp_path / "t.yaml")
    (tmp_path / "exp.yaml").write_text(CONFIG)

    class FailsFirst(LocalRunner):
        def map(self, fn, items, on_result):  # type: ignore[no-untyped-def]
            raise sopta.SoptaError("the cluster went away")

    out = tmp_path / "out"
    with pytest.raises(sopta.SoptaError, match="the cluster went away"):
        run_experiment(
            load_experiment(tmp_path / "exp.yaml"), out, quiet=True, runner=FailsFirst(1)
        )
    assert not out.exists()


# -- 6. workers end with their parent -------------------------------------------------------------
def _kill_main_while_workers_run(slow: Project, name: str, sig: signal.Signals) -> Path:
    out = slow.root / name
    shutil.rmtree(out, ignore_errors=True)
    main = start_cli(
        "run", "exp.yaml", "--out", str(out), "--quiet", "runner.workers=2", cwd=slow.root
    )
    workers = wait_for(
        lambda: len(pool_workers(main.pid)) == 2 and pool_workers(main.pid), what="two pool workers"
    )
    time.sleep(1.5)  # the workers are importing or exploring: their feature jobs take seconds
    assert all(alive(pid) for pid in workers), "the feature jobs ended too soon for this test"
    os.kill(main.pid, sig)
    main.wait(timeout=60)  # its pipes stay open while any worker that inherited them lives
    deadline = time.monotonic() + 1.0
    while any(alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.01)
    survivors = [pid for pid in workers if alive(pid)]
    for pid in survivors:  # leave nothing running, whatever the outcome
        os.kill(pid, signal.SIGKILL)
    _, err = main.communicate(timeout=60)
    assert not survivors, f"pool workers {survivors} outlived the main process ({sig.name})"
    if sig == signal.SIGTERM:
        assert main.returncode == 130 and "sopta: interrupted" in err, err
        no_traceback(err)
    if out.exists():
        before = snapshot(out)
        time.sleep(0.3)
        assert snapshot(out) == before  # nobody writes any more
    return out


def test_killing_or_terminating_only_the_main_process_ends_its_workers(slow: Project) -> None:
    """kill -9 (or the OOM killer) and SIGTERM of the main process alone, while its two pool
    workers are busy with feature jobs; one test, so that one reference serves both."""
    for name, sig in (("kill-main", signal.SIGKILL), ("sigterm", signal.SIGTERM)):
        out = _kill_main_while_workers_run(slow, name, sig)
        result = slow.run(out, "--resume")
        assert result.returncode == 0, result.stderr
        assert numbers(out) == slow.numbers


def test_a_killed_worker_is_reported_with_its_job(project: Project) -> None:
    out = project.root / "kill-worker"
    shutil.rmtree(out, ignore_errors=True)
    main = start_cli(
        "run", "exp.yaml", "--out", str(out), "--quiet", "runner.workers=2", cwd=project.root
    )
    worker = wait_for(lambda: pool_workers(main.pid), what="a pool worker")[0]
    os.kill(worker, signal.SIGKILL)
    _, err = main.communicate(timeout=120)
    assert main.returncode == 2, err
    assert re.search(
        r"job \d of \d \((feature|task) job \(.*(run|feature set) \d.*\)\): "
        r"a worker process died",
        err,
    ), err
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    assert numbers(out) == project.numbers


# -- kill -9 of the whole process group at several points, SIGINT ------------------------------
POINTS: dict[str, Callable[[Path], bool]] = {
    "while learning features": lambda out: (out / "features").is_dir(),
    "after the first committed run": lambda out: any(out.glob("conditions/*/run-*/result.json")),
    "while drawing figures": lambda out: (out / "summary.json").is_file(),
}


@pytest.mark.parametrize("point", list(POINTS))
def test_kill_9_of_the_process_group_then_resume(project: Project, point: str) -> None:
    out = project.root / f"killpg-{point.replace(' ', '-')}"
    shutil.rmtree(out, ignore_errors=True)
    main = start_cli("run", "exp.yaml", "--out", str(out), "--quiet", cwd=project.root)
    try:
        wait_for(lambda: POINTS[point](out) or main.poll() is not None, what=point)
    finally:
        os.killpg(main.pid, signal.SIGKILL)
        main.communicate(timeout=60)
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    no_traceback(result.stderr)
    assert numbers(out) == project.numbers


def test_ctrl_c_while_workers_start_is_clean(project: Project) -> None:
    """Ctrl-C reaches the whole process group: also the workers still starting up."""
    out = project.root / "ctrl-c"
    for delay in (0.05, 0.1, 0.2, 0.3):
        shutil.rmtree(out, ignore_errors=True)
        main = start_cli(
            "run", "exp.yaml", "--out", str(out), "--quiet", "runner.workers=2", cwd=project.root
        )
        wait_for(lambda: pool_workers(main.pid) or main.poll() is not None, what="a worker")  # noqa: B023
        time.sleep(delay)
        os.killpg(main.pid, signal.SIGINT)
        _, err = main.communicate(timeout=60)
        assert main.returncode in (0, 130), err
        no_traceback(err)
        assert "sopta: interrupted" in err or main.returncode == 0
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    assert numbers(out) == project.numbers


# -- 8. crafted state files ---------------------------------------------------------------------
def _npz(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in members.items():
            archive.writestr(f"{name}.npy", data)
    return path


def _npy(array: np.ndarray) -> bytes:
    import io

    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=array.dtype.hasobject)
    return buffer.getvalue()


def _meta(text: str) -> bytes:
    return _npy(np.frombuffer(text.encode(), dtype=np.uint8))


def _header(meta: dict[str, Any], kind: str = "feature_learner", name: str = "gng") -> str:
    return json.dumps({"format": "sopta-state-1", "kind": kind, "name": name, "meta": meta})


def _claiming(shape: tuple[int, ...]) -> bytes:
    """A .npy member whose header claims ``shape`` (float64) but that stores 8 bytes."""
    header = np.lib.format.header_data_from_array_1_0(np.zeros(1))
    header["shape"] = shape
    import io

    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, header)
    return buffer.getvalue() + b"\0" * 8


CRAFTED: dict[str, tuple[dict[str, bytes], str]] = {
    "metadata is a list": ({"__sopta_meta__": _meta("[1, 2, 3]")}, "metadata is a JSON list"),
    "metadata is a string": ({"__sopta_meta__": _meta('"gng"')}, "metadata is a JSON str"),
    "meta field is a list": (
        {"__sopta_meta__": _meta(_header([1]))},  # type: ignore[arg-type]
        "field 'meta' is a list",
    ),
    "deeply nested": (
        {"__sopta_meta__": _meta("[" * 100_000 + "]" * 100_000)},
        "metadata is nested too deeply",
    ),
    "nested 40 deep": (
        {"__sopta_meta__": _meta(_header({"x": json.loads("[" * 40 + "]" * 40)}))},
        "nested deeper than 32 levels",
    ),
    "a member claiming terabytes": (
        {"__sopta_meta__": _meta(_header({})), "prototypes": _claiming((2**40,))},
        "array 'prototypes' claims shape (1099511627776,)",
    ),
    "a member shorter than its shape": (
        {"__sopta_meta__": _meta(_header({})), "prototypes": _claiming((1000,))},
        "array 'prototypes' declares shape (1000,) of float64 (8000 bytes) but stores 8 bytes",
    ),
    "an object array": (
        {"__sopta_meta__": _meta(_header({})), "prototypes": _npy(np.array([1, "x"], object))},
        "array 'prototypes' holds Python objects (refused)",
    ),
}


@pytest.mark.parametrize("case", list(CRAFTED))
def test_load_state_refuses_crafted_files_naming_the_file_and_field(
    tmp_path: Path, case: str
) -> None:
    members, message = CRAFTED[case]
    path = _npz(tmp_path / "crafted.npz", members)
    with pytest.raises(sopta.SoptaError) as info:
        sopta.load_state(path, kind="feature_learner")
    assert str(path) in str(info.value) and message in str(info.value)


def _gng_file(path: Path, dim: int) -> Path:
    from sopta_plugins.gng import GNGConfig

    meta = {
        "state_version": 1,
        "config": GNGConfig().model_dump(mode="json"),
        "dim": dim,
        "adaptation_steps": 0,
        "samples_seen": 0,
    }
    arrays = {
        "prototypes": _npy(np.zeros((0, dim))),
        "errors": _npy(np.zeros(0)),
        "edge_ages": _npy(np.zeros((0, 0), dtype=np.int64)),
    }
    return _npz(path, {"__sopta_meta__": _meta(_header(meta)), **arrays})


def test_every_loader_bounds_what_a_file_may_ask_for(tmp_path: Path) -> None:
    from sopta_plugins.gng import GrowingNeuralGas
    from sopta_plugins.qnet import QNetConfig
    from sopta_plugins.sarsa_lambda import SarsaLambdaConfig
    from sopta_plugins.som import SelfOrganizingMap

    registry = sopta.get_registry()
    ctx = sopta.BuildContext(n_states=4, n_actions=2, n_features=3)

    with pytest.raises(sopta.SoptaError, match=r"gng state: field 'dim' = 1000000000"):
        GrowingNeuralGas.load(_gng_file(tmp_path / "gng.npz", 10**9))
    som = _npz(
        tmp_path / "som.npz",
        {"__sopta_meta__": _meta(_header({}, name="som")), "prototypes": _claiming((10**12, 3))},
    )
    with pytest.raises(sopta.SoptaError, match=r"som.npz: array 'prototypes' claims shape"):
        SelfOrganizingMap.load(som)
    # the learners take their sizes from their own config: a file holding more is refused
    sarsa = registry.build("learner", SarsaLambdaConfig(), ctx)
    big = _npz(
        tmp_path / "sarsa.npz",
        {
            "__sopta_meta__": _meta(_header({}, kind="learner", name="sarsa_lambda")),
            "q": _npy(np.zeros((4000, 200))),
        },
    )
    with pytest.raises(sopta.SoptaError, match=r"sarsa.npz: array 'q' claims .*more than the \d+"):
        sarsa.load(big)
    qnet = registry.build("learner", QNetConfig(buffer_size=8, batch_size=4), ctx)
    big = _npz(
        tmp_path / "qnet.npz",
        {
            "__sopta_meta__": _meta(_header({}, kind="learner", name="qnet")),
            "buffer.x": _npy(np.zeros((100_000, 3))),
        },
    )
    with pytest.raises(
        sopta.SoptaError, match=r"qnet.npz: array 'buffer.x' claims .*more than the \d+"
    ):
        qnet.load(big)


def test_the_cli_refuses_a_crafted_feature_file_cleanly(tmp_path: Path) -> None:
    path = _gng_file(tmp_path / "crafted.npz", 10**9)
    result = run_cli("plot", "features", str(path), cwd=tmp_path)
    assert result.returncode == 2
    assert f"{path}: gng state: field 'dim' = 1000000000" in result.stderr
    no_traceback(result.stderr)


# -- issue 13: rerunning into a finished directory ----------------------------------------------
def test_a_finished_directory_says_how_to_rerun_and_overwrite_moves_it_aside(
    project: Project,
) -> None:
    out = project.copy_results("finished")
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    again = project.run(out)
    assert again.returncode == 2
    for hint in ("holds the finished experiment 'faults'", "--resume", "--out", "--overwrite"):
        assert hint in again.stderr, again.stderr
    both = project.run(out, "--resume", "--overwrite")
    assert both.returncode == 2 and "not allowed with argument" in both.stderr
    fresh = project.run(out, "--overwrite")
    assert fresh.returncode == 0, fresh.stderr
    aside = [p for p in project.root.glob("finished.replaced-*") if p.is_dir()]
    assert len(aside) == 1 and f"moved the old contents of {out} to {aside[0]}" in fresh.stderr
    kept = {p.relative_to(aside[0]): p.read_bytes() for p in aside[0].rglob("*") if p.is_file()}
    assert kept == before  # moved, never deleted or changed
    assert numbers(out) == project.numbers
