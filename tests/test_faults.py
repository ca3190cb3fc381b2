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
        assert main.returncode == 143 and "sopta: interrupted by SIGTERM" in err, err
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


# -- issue 20: hostile input ---------------------------------------------------------------------
# Each class of issue 20 at its cause: the store never writes through a link or outside its
# directory, every file a command reads is verified (or its fields checked) before a number is
# taken from it, every size a config asks for is bounded at validation, and every refusal says
# what and where (exit 2), never "internal error".
def _reseal(path: Path, edit: Callable[[dict[str, Any]], None]) -> None:
    """Edit a result.json and recompute its own sha256, as a crafting adversary would."""
    from sopta._experiment.store import sealed

    record = json.loads(path.read_text())
    edit(record)
    record.pop("record_sha256", None)
    path.write_text(json.dumps(sealed(record)))


def _recompute_file_digest(out: Path, condition: str, run: int, name: str) -> None:
    """After crafting a run's file: record its new sha256 (and row count) in result.json."""
    from sopta._experiment.store import file_sha256

    path = _run(out, condition, run, name)

    def edit(record: dict[str, Any]) -> None:
        record["files"][name] = file_sha256(path)
        if name == "episodes.csv":
            record["episodes_rows"] = len(path.read_text().splitlines()) - 1

    _reseal(_run(out, condition, run, "result.json"), edit)


def test_links_inside_a_results_directory_are_never_written_through(project: Project) -> None:
    out = project.copy_results("links")
    precious = project.root / "precious.txt"
    precious.write_text("keep me")
    elsewhere = project.copy_results("links-elsewhere")
    before = snapshot(elsewhere)
    (out / ".lock").unlink(missing_ok=True)
    (out / ".lock").symlink_to(precious)
    (out / "config.yaml").unlink()
    (out / "config.yaml").symlink_to(precious)
    shutil.rmtree(_run(out, "options", 1, ""))
    _run(out, "options", 1, "").symlink_to(_run(elsewhere, "options", 1, ""))
    (out / "summary.json").unlink()
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    assert precious.read_text() == "keep me"  # neither the lock nor config.yaml wrote there
    assert snapshot(elsewhere) == before  # nor the redone run
    assert f"removed the link {out / '.lock'}" in result.stderr
    assert f"removed {_run(out, 'options', 1, '')} (a link" in result.stderr
    assert not any(p.is_symlink() for p in out.rglob("*"))
    assert numbers(out) == project.numbers


def test_a_results_directory_is_never_inside_another_and_leftovers_are_only_its_own(
    project: Project,
) -> None:
    out = project.copy_results("outer")
    inner = run_cli("run", "exp.yaml", "--out", str(out / "sub" / "inner"), cwd=project.root)
    assert inner.returncode == 2 and f"is inside the results directory {out}" in inner.stderr
    no_traceback(inner.stderr)
    assert not (out / "sub").exists()
    # a copy that a user keeps inside (or a run that started there before the outer one):
    # the outer resume never takes its files for its own leftovers
    kept = out / "backup" / "conditions" / "options" / ".run-1.0123456789ab" / "episodes.csv"
    kept.parent.mkdir(parents=True)
    kept.write_text("episode\n")
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    assert kept.is_file()
    # --overwrite never moves a results directory that lies inside
    holder = project.root / "holder"
    shutil.rmtree(holder, ignore_errors=True)
    holder.mkdir()
    project.copy_results("holder/inner")
    refused = project.run(holder, "--overwrite")
    assert refused.returncode == 2 and "holds another results directory" in refused.stderr
    assert (holder / "inner" / "experiment.json").is_file()


def test_a_damaged_experiment_json_never_lets_another_config_take_the_feature_sets(
    project: Project,
) -> None:
    out = project.copy_results("foreign-features")
    report = _feature(out, "set-0.json")
    record = json.loads(report.read_text())
    report.write_text(json.dumps({**record, "experiment_hash": "0123456789abcdef"}))
    (out / "experiment.json").write_text("{}")  # parses, but identifies nothing
    before = snapshot(out / "features")
    refused = project.run(out, "--resume")
    assert refused.returncode == 2, refused.stderr
    assert "experiment.json: damaged" in refused.stderr and "--overwrite" in refused.stderr
    assert snapshot(out / "features") == before
    # the same damage where every result is this experiment's: the resume repairs it
    out = project.copy_results("empty-experiment-json")
    (out / "experiment.json").write_text("{}")
    for verb in (["inspect"], ["plot"], ["map"], ["plan", "--goal", "9,5", "--goal-by", "pose"]):
        read = run_cli(verb[0], str(out), *verb[1:], cwd=project.root)
        assert read.returncode == 2, (verb, read.stderr)
        assert f"{out / 'experiment.json'}: damaged: no 'experiment'" in read.stderr, read.stderr
        no_traceback(read.stderr)
    repaired = project.run(out, "--resume")
    assert repaired.returncode == 0 and "rewrote the damaged" in repaired.stderr, repaired.stderr
    assert numbers(out) == project.numbers


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("name=../../escaped", "name: '../../escaped' must be ASCII letters"),
        ("name=.hidden", "name: '.hidden' must not start with"),
        (f"conditions.{'c' * 300}={{}}", "is 300 characters long; a name has at most 64"),
        ("conditions.a/b={}", "conditions: name 'a/b' must be ASCII"),
        ("runs=1000000000", "runs: Input should be less than or equal to 10000"),
        ("episodes=10000000000", "episodes: Input should be less than or equal to 1000000"),
        (
            "agent.learner={type: qnet, buffer_size: 1000000000000}",
            "agent.learner.buffer_size: Input should be less than or equal to 1000000",
        ),
        (
            "agent.learner={type: qnet, hidden_sizes: [100000000]}",
            "agent.learner.hidden_sizes.0: Input should be less than or equal to 4096",
        ),
    ],
)
def test_names_and_sizes_are_bounded_at_validation(
    project: Project, override: str, message: str
) -> None:
    result = run_cli("run", "exp.yaml", override, "--quiet", cwd=project.root)
    # the process ended by itself with the validation error, whole and once: refused before
    # any job is planned (nothing on stdout, no results directory)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert result.stderr.count(message) == 1 and result.stderr.endswith("\n"), result.stderr
    assert result.stdout == "", result.stdout
    no_traceback(result.stderr)
    assert (
        not (project.root / "escaped").exists() and not (project.root.parent / "escaped").exists()
    )
    assert not (project.root / "runs").exists()


def _moved_project(project: Project, root: Path) -> Path:
    """The config, its map and a copy of the reference results in a directory of their own;
    a resume there records where the inputs now are."""
    shutil.copy(project.root / "exp.yaml", root / "exp.yaml")
    shutil.copy(project.root / "t.yaml", root / "t.yaml")
    out = root / "out"
    shutil.copytree(project.reference, out)
    resumed = run_cli("run", "exp.yaml", "--out", str(out), "--resume", "--quiet", cwd=root)
    assert resumed.returncode == 0, resumed.stderr
    return out


def test_plan_plot_and_map_use_the_recorded_map_and_refuse_an_edited_one(
    project: Project, tmp_path: Path
) -> None:
    out = _moved_project(project, tmp_path)
    here = run_cli("plan", str(out), "--goal", "9,5", "--goal-by", "pose", "--json", cwd=tmp_path)
    assert here.returncode == 0, here.stderr
    # from another directory, whose t.yaml is another map: the recorded one is used
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    text = (tmp_path / "t.yaml").read_text()
    (elsewhere / "t.yaml").write_text(text.replace("[6, 0]", "[6, 1]").replace("[4, 0]", "[4, 1]"))
    there = run_cli("plan", str(out), "--goal", "9,5", "--goal-by", "pose", "--json", cwd=elsewhere)
    assert there.returncode == 0, there.stderr
    assert json.loads(there.stdout) == json.loads(here.stdout)
    # the map edited since the experiment ran: every command that rebuilds the world refuses
    (tmp_path / "t.yaml").write_text(text.replace("goal: {x: 5.0, y: 0.5}", "goal: {x: 5.0, y: 1}"))
    for verb in (["plot"], ["map"], ["plan", "--goal", "9,5", "--goal-by", "pose"]):
        result = run_cli(verb[0], str(out), *verb[1:], cwd=tmp_path)
        assert result.returncode == 2, (verb, result.stderr)
        assert f"{tmp_path / 't.yaml'}: input file t.yaml (named in agent.world) changed" in (
            result.stderr
        ), result.stderr
        no_traceback(result.stderr)


def test_plan_refuses_a_feature_file_that_does_not_verify(project: Project) -> None:
    out = project.copy_results("plan-features")
    feature = _feature(out, "set-1.npz")
    feature.write_bytes(_feature(out, "set-0.npz").read_bytes())  # a valid file, not set 1
    result = run_cli("plan", str(out), "--goal", "9,5", "--goal-by", "pose", cwd=project.root)
    assert result.returncode == 2, result.stderr
    assert "feature set 1 of run 1 of 'options' does not verify" in result.stderr
    assert "set-1.npz does not match the sha256" in result.stderr
    no_traceback(result.stderr)


def test_the_greedy_block_of_result_json_is_verified_against_greedy_json(
    project: Project,
) -> None:
    out = project.copy_results("greedy-edit")
    path = _run(out, "options", 0, "result.json")
    edited = json.loads(path.read_text())
    edited["greedy"]["reached_goal"] = True
    edited["greedy_curve"] = {"every": 1, "first_goal_episode": 1}
    path.write_text(json.dumps(edited))
    crafted = _run(out, "options", 1, "result.json")
    _reseal(crafted, lambda record: record["greedy"].update(reached_goal=True))
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    assert (
        "redoing conditions/options/run-0: result.json does not match its own sha256"
        in result.stderr
    )
    assert (
        "redoing conditions/options/run-1: result.json's greedy reached_goal (True) is not "
        "greedy.json's (False)" in result.stderr
    ), result.stderr
    assert numbers(out) == project.numbers


def test_figures_are_drawn_from_verified_runs_only(project: Project) -> None:
    from sopta._experiment.results_figures import _greedy_to_draw, _returns_matrix
    from sopta._experiment.store import ResultsStore

    out = project.copy_results("figure-runs")
    shutil.copytree(_run(out, "options", 1, ""), out / "conditions" / "options" / "run-1-backup")
    shutil.copytree(_run(out, "options", 1, ""), out / "conditions" / "options" / "run-x")
    greedy = _run(out, "options", 0, "greedy.json")
    greedy.write_text(greedy.read_text().replace('"reached_goal": false', '"reached_goal": true'))
    store = ResultsStore(out)
    assert _returns_matrix(store, "options", 2).shape == (1, 3)  # run 1 only: 0 is edited
    assert _greedy_to_draw(store, "options", 2) == _run(out, "options", 1, "greedy.json")
    plotted = run_cli("plot", str(out), cwd=project.root)
    assert plotted.returncode == 0, plotted.stderr
    resumed = project.run(out, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert "redoing conditions/options/run-0: greedy.json does not match" in resumed.stderr
    assert numbers(out) == project.numbers


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{}", "not a usable sopta summary: no 'experiment' name"),
        ("[1]", "not a usable sopta summary: a JSON list, not an object"),
        ("runs=-5", "conditions.options.runs: -5 is not a count of at least 1"),
        ("reached_goal=7", "conditions.options.greedy.reached_goal: 7 is not a share in [0, 1]"),
        ("final_returns=[]", "conditions.options.final_returns: 0 values for 2 runs"),
    ],
)
def test_compare_refuses_a_damaged_or_implausible_summary(
    project: Project, content: str, message: str
) -> None:
    out = project.copy_results(f"compare-{abs(hash(content))}")
    summary = json.loads((out / "summary.json").read_text())
    if content.startswith(("{", "[")):
        (out / "summary.json").write_text(content)
    else:
        key, value = content.split("=")
        entry = summary["conditions"]["options"]
        (entry["greedy"] if key == "reached_goal" else entry)[key] = json.loads(value)
        (out / "summary.json").write_text(json.dumps(summary))
    result = run_cli("compare", str(out), str(project.reference), cwd=project.root)
    assert result.returncode == 2, result.stdout + result.stderr
    assert f"{out / 'summary.json'}: {message}" in result.stderr or message in result.stderr
    assert str(out / "summary.json") in result.stderr
    no_traceback(result.stderr)


def test_a_plugin_that_exits_at_import_is_a_failure_not_a_pass(tmp_path: Path) -> None:
    shutil.copy(TMAZE, tmp_path / "t.yaml")
    (tmp_path / "exits_at_import.py").write_text("import sys\nsys.exit(0)\n")
    (tmp_path / "exp.yaml").write_text(
        CONFIG + "plugins: [exits_at_import, laser_maze, random_walk, gng, sarsa_lambda]\n"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    for verb in ("validate", "run"):
        result = subprocess.run(
            [SOPTA, verb, "exp.yaml"], cwd=tmp_path, capture_output=True, text=True, env=env
        )
        assert result.returncode == 2, (verb, result.stderr)
        assert "plugin 'exits_at_import'" in result.stderr and "SystemExit" in result.stderr
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_while_a_worker_is_stopped_ends_the_run_within_seconds(
    project: Project, sig: signal.Signals
) -> None:
    out = project.root / f"stopped-{sig.name}"
    shutil.rmtree(out, ignore_errors=True)
    main = start_cli(
        "run", "exp.yaml", "--out", str(out), "--quiet", "runner.workers=2", cwd=project.root
    )
    workers = wait_for(lambda: len(pool_workers(main.pid)) == 2 and pool_workers(main.pid))
    wait_for(lambda: (out / "experiment.json").is_file(), what="the run to start")
    os.kill(workers[0], signal.SIGSTOP)
    try:
        os.kill(main.pid, sig)
        _, err = main.communicate(timeout=15)  # the shutdown never waits for the stopped one
    finally:
        for pid in workers:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        if main.poll() is None:
            os.killpg(main.pid, signal.SIGKILL)
    assert main.returncode == 128 + sig, err
    assert f"sopta: interrupted by {sig.name}" in err
    assert "leaked semaphore" not in err
    no_traceback(err)
    assert not (out / ".lock").exists()  # released, not left behind
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    assert numbers(out) == project.numbers


BILLION_LAUGHS = "a0: &a0 [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]\n" for i in range(1, 10)
)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: (d / "c.yaml").write_text(BILLION_LAUGHS), "expands to more than 200000 values"),
        (
            lambda d: (d / "c.yaml").write_text("a: " + "[" * 5000 + "]" * 5000 + "\n"),
            "c.yaml:1: YAML nests deeper than 64 levels",
        ),
        (
            lambda d: (d / "c.yaml").write_text(
                "a:\n" + "".join(f"{' ' * i}b{i}:\n" for i in range(1, 200))
            ),
            "YAML nests deeper than 64 levels",
        ),
        (lambda d: (d / "c.yaml").symlink_to("/dev/zero"), "c.yaml: not a regular file"),
        (lambda d: os.mkfifo(d / "c.yaml"), "c.yaml: not a regular file"),
        (lambda d: (d / "c.yaml").write_bytes(b"#" * (5 << 20)), "c.yaml: larger than 4194304"),
    ],
)
def test_reading_a_config_is_bounded(
    tmp_path: Path, make: Callable[[Path], Any], message: str
) -> None:
    make(tmp_path)
    result = run_cli("validate", "c.yaml", cwd=tmp_path)
    # the process ended by itself (a read of /dev/zero or a FIFO without a writer would not)
    # with the whole error, once, and nothing else
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert result.stderr.count(message) == 1 and result.stderr.endswith("\n"), result.stderr
    assert result.stdout == "", result.stdout
    no_traceback(result.stderr)


def test_resume_repairs_entries_of_the_wrong_type(project: Project) -> None:
    out = project.copy_results("wrong-types")
    shutil.rmtree(_run(out, "options", 0, ""))
    _run(out, "options", 0, "").write_text("a file where a run directory was")
    shutil.rmtree(out / "figures")
    (out / "figures").write_text("a file")
    (out / "summary.json").unlink()
    (out / "summary.json").mkdir()
    (out / "progress.json").unlink()
    (out / "progress.json").mkdir()
    result = project.run(out, "--resume")
    assert result.returncode == 0, result.stderr
    no_traceback(result.stderr)
    for name in ("conditions/options/run-0", "figures", "summary.json"):
        assert f"removed {out / name} (a" in result.stderr, result.stderr
    assert (out / "figures" / "figure4_learning_curves.png").is_file()
    assert numbers(out) == project.numbers


def test_bad_places_for_results_are_clear_refusals(project: Project) -> None:
    afile = project.root / "a-file"
    afile.write_text("x")
    for out, message in (
        (afile, f"{afile}: --out names a file, not a directory"),
        (afile / "under", f"{afile / 'under'}: cannot create the results directory"),
    ):
        result = project.run(out)
        assert result.returncode == 2 and message in result.stderr, result.stderr
        no_traceback(result.stderr)
    assert afile.read_text() == "x"
    here = project.copy_results("cwd-overwrite")
    result = run_cli("run", "../exp.yaml", "--out", ".", "--overwrite", "--quiet", cwd=here)
    assert result.returncode == 2 and "cannot move aside the directory sopta is running in" in (
        result.stderr
    ), result.stderr
    assert numbers(here) == project.numbers


def test_crafted_run_files_with_recomputed_checksums_are_refused_by_name(
    project: Project,
) -> None:
    out = project.copy_results("crafted-nan")
    _edit_row(_run(out, "options", 1, "episodes.csv"), 2, lambda f: [f[0], b"nan", *f[2:]])
    _recompute_file_digest(out, "options", 1, "episodes.csv")
    result = run_cli("inspect", str(out), cwd=project.root)
    assert result.returncode == 2, result.stderr
    assert f"{_run(out, 'options', 1, 'episodes.csv')}: row 3: column 'ret' holds 'nan'" in (
        result.stderr
    ), result.stderr
    no_traceback(result.stderr)

    out = project.copy_results("crafted-greedy")
    greedy = _run(out, "options", 0, "greedy.json")
    data = json.loads(greedy.read_text())
    greedy.write_text(json.dumps({**data, "decisions": "many", "trajectory": 5}))
    _recompute_file_digest(out, "options", 0, "greedy.json")
    # a run whose greedy.json has bad fields does not verify: inspect names it, plot leaves it
    # out, and a resume redoes it
    inspected = run_cli("inspect", str(out), "--json", cwd=project.root)
    assert inspected.returncode == 0, inspected.stderr
    incomplete = json.loads(inspected.stdout)["conditions"]["options"]["incomplete"]
    assert incomplete == [{"run": 0, "problem": "greedy.json: decisions is not a count"}]
    plotted = run_cli("plot", str(out), cwd=project.root)
    assert plotted.returncode == 0, plotted.stderr
    resumed = project.run(out, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert "redoing conditions/options/run-0: greedy.json: decisions is not a count" in (
        resumed.stderr
    )
    assert numbers(out) == project.numbers


def test_a_refused_resume_names_the_changed_key_and_description_alone_resumes(
    project: Project, tmp_path: Path
) -> None:
    out = _moved_project(project, tmp_path)
    changed = run_cli(
        "run", "exp.yaml", "--out", str(out), "--resume", "agent.learner.alpha=0.2", cwd=tmp_path
    )
    assert changed.returncode == 2
    assert "agent.learner.alpha: 0.1 -> 0.2" in changed.stderr, changed.stderr
    described = run_cli(
        "run", "exp.yaml", "--out", str(out), "--resume", "description=another text", cwd=tmp_path
    )
    assert described.returncode == 0, described.stderr
    assert numbers(out) == project.numbers


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            lambda text: text.replace("obstacles: []", "obstacles: [[[7, 5], [8, 5], [9, 5]]]"),
            "obstacle 0 has zero area (its vertices lie on one line)",
        ),
        (
            lambda text: text.replace("start: {x: 1.0, y: 5.0", "start: {x: 5.0, y: 0.6"),
            "lies within goal_radius (0.5 m) of the goal (5, 0.5)",
        ),
    ],
)
def test_a_degenerate_map_is_refused_for_what_it_is(
    tmp_path: Path, edit: Callable[[str], str], message: str
) -> None:
    (tmp_path / "t.yaml").write_text(edit(TMAZE.read_text()))
    (tmp_path / "exp.yaml").write_text(CONFIG)
    result = run_cli("validate", "exp.yaml", cwd=tmp_path)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert "self-intersection" not in result.stderr
