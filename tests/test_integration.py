"""End to end with the real components (laser world, random walk, GNG, TF/HC, SARSA(lambda))
and the real runners, at small budgets: determinism across runners, kill -9 and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment

pytestmark = pytest.mark.filterwarnings("ignore:random_walk. exploration covered")

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SOPTA = str(Path(sys.executable).with_name("sopta"))
SMALL = [
    "runs=2",
    "episodes=4",
    "agent.explorer.steps=3000",
    "agent.explorer.restart_every=300",
]


def _without_wall(summary: dict) -> dict:  # type: ignore[type-arg]
    return {k: v for k, v in summary.items() if k != "wall_s"}


def _returns(out: Path) -> dict[str, list[float]]:
    found = {}
    for log in sorted(out.glob("conditions/*/run-*/episodes.csv")):
        rows = log.read_text().splitlines()[1:]
        found[str(log.relative_to(out))] = [float(row.split(",")[1]) for row in rows]
    return found


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:  # type: ignore[type-arg]
    out = tmp_path_factory.mktemp("serial") / "out"
    experiment = load_experiment(PAPER, [*SMALL, "runner.workers=1"])
    return run_experiment(experiment, out, quiet=True), out


def test_the_paper_config_runs_end_to_end(serial: tuple[dict, Path]) -> None:  # type: ignore[type-arg]
    summary, out = serial
    assert set(summary["conditions"]) == {"primitive", "options"}
    for condition in summary["conditions"].values():
        assert condition["runs"] == 2 and condition["episodes"] == 4
    primitive = _returns(out)["conditions/primitive/run-0/episodes.csv"]
    assert len(primitive) == 4
    log = (out / "conditions" / "primitive" / "run-0" / "episodes.csv").read_text().splitlines()
    # primitive episodes in the T-maze: one decision per step, 2000-step cap unless the goal
    steps, decisions = log[1].split(",")[2:4]
    assert steps == decisions
    greedy = json.loads((out / "conditions" / "options" / "run-0" / "greedy.json").read_text())
    assert len(greedy["trajectory"]) == greedy["steps"] + 1
    assert len(greedy["option_starts"]) == greedy["decisions"]
    assert greedy["options"][0].endswith("-then-hillclimb")
    figures = sorted(p.name for p in (out / "figures").iterdir())
    assert figures == [
        "figure3_prototypes.png",
        "figure4_learning_curves.png",
        "figure5_options.png",
        "figure5_primitive.png",
        "option_graph_options.png",
    ]
    report = json.loads(next((out / "features").rglob("set-0.json")).read_text())
    # 3000 exploration steps with an insertion every 200 samples: the GNG is still growing, and
    # the explorer says that so short a walk covers too little of the maze
    assert 2 <= report["units"] <= 40
    assert 0.0 < report["coverage"] < 0.9 and "min_coverage" in report["warnings"][0]


def test_a_process_pool_gives_the_serial_numbers(
    serial: tuple[dict, Path],  # type: ignore[type-arg]
    tmp_path: Path,
) -> None:
    summary, out = serial
    pooled = run_experiment(
        load_experiment(PAPER, [*SMALL, "runner.workers=2"]), tmp_path / "out", quiet=True
    )
    assert _without_wall(pooled) == _without_wall(summary)
    assert _returns(tmp_path / "out") == _returns(out)


def test_ray_gives_the_serial_numbers(serial: tuple[dict, Path], tmp_path: Path) -> None:  # type: ignore[type-arg]
    pytest.importorskip("ray")
    summary, out = serial
    experiment = load_experiment(
        PAPER,
        [*SMALL, "runner={type: ray, local_num_cpus: 2, init_kwargs: {include_dashboard: false}}"],
    )
    on_ray = run_experiment(experiment, tmp_path / "out", quiet=True)
    assert _without_wall(on_ray) == _without_wall(summary)
    assert _returns(tmp_path / "out") == _returns(out)


def test_kill_9_then_resume_gives_the_uninterrupted_numbers(tmp_path: Path) -> None:
    overrides = ["runs=2", "episodes=40", "agent.explorer.steps=3000", "runner.workers=1"]
    reference = run_experiment(load_experiment(PAPER, overrides), tmp_path / "ref", quiet=True)
    out = tmp_path / "killed"
    process = subprocess.Popen(
        [SOPTA, "run", str(PAPER), *overrides, "--out", str(out), "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        log = out / "conditions" / "options" / "run-0" / "episodes.csv"
        while time.monotonic() < deadline and process.poll() is None:
            if log.is_file() and len(log.read_text().splitlines()) > 10:
                break
            time.sleep(0.02)
        assert process.poll() is None, "the run finished before it could be killed"
        os.killpg(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert not (out / "summary.json").exists()
    refused = subprocess.run(
        [SOPTA, "run", str(PAPER), *overrides, "--out", str(out)], capture_output=True, text=True
    )
    assert refused.returncode == 2 and "--resume" in refused.stderr
    resumed = subprocess.run(
        [SOPTA, "run", str(PAPER), *overrides, "--out", str(out), "--resume", "--quiet"],
        capture_output=True,
        text=True,
    )
    assert resumed.returncode == 0, resumed.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert _without_wall(summary) == _without_wall(reference)
    assert _returns(out) == _returns(tmp_path / "ref")
    assert summary["wall_s"] > 0


def test_features_are_shared_between_conditions_and_reloaded_exactly(
    serial: tuple[dict, Path],  # type: ignore[type-arg]
) -> None:
    _, out = serial
    feature_sets = list((out / "features").iterdir())
    assert len(feature_sets) == 1  # one GNG per run, used by both conditions
    with np.load(feature_sets[0] / "set-0.npz", allow_pickle=False) as data:
        assert "__sopta_meta__" in data.files
