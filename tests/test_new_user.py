"""What a new user trips on, tried from the README and docs alone (issue 26): each trip is a
command a user runs, and each test runs it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SOPTA = str(Path(sys.executable).with_name("sopta"))
FAST = [
    "runs=2",
    "episodes=3",
    "agent.explorer.steps=2000",
    "agent.world.max_steps=200",
    "evaluation.final_window=2",
    "runner.workers=1",
]

pytestmark = pytest.mark.filterwarnings("ignore:random_walk. exploration covered")


def sopta(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    environment = {"COLUMNS": "200", "PATH": "", **env} if env else None
    return subprocess.run(
        [SOPTA, *args], capture_output=True, text=True, check=False, env=environment
    )


# -- sopta compare ---------------------------------------------------------------------------
def test_compare_of_a_grid_run_with_some_conditions_compares_what_ran(tmp_path: Path) -> None:
    """``sopta run`` of a 3-point grid with ``--conditions`` naming two, then ``sopta compare``:
    the grid table holds the two that ran and says so (it used to exit 2: "grid condition
    'alpha-0p2' has no result")."""
    path = tmp_path / "grid.yaml"
    path.write_text(
        f"extends: {PAPER}\nname: grid\nconditions: {{primitive: null, options: null}}\n"
        "sweep:\n  agent.learner.alpha: [0.1, 0.2, 0.3]\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    ran = sopta(
        "run", str(path), *FAST, "--conditions", "alpha-0p1,alpha-0p3", "--out", str(out), "--quiet"
    )
    assert ran.returncode == 0, ran.stderr
    data = sopta("compare", str(out), "--json")
    assert data.returncode == 0, data.stderr
    [grid] = json.loads(data.stdout)["grids"]
    assert [row["condition"] for row in grid["rows"]] == ["alpha-0p1", "alpha-0p3"]
    assert grid["not_run"] == ["alpha-0p2"]
    table = sopta("compare", str(out), COLUMNS="200")
    assert table.returncode == 0, table.stderr
    assert "final return per grid condition (2 of 3 ran)" in table.stdout


def _summary(directory: Path, finals: list[float]) -> Path:
    """A results directory's summary.json as the summary writes it (what compare reads)."""
    directory.mkdir()
    mean = float(np.mean(finals))
    entry = {
        "runs": len(finals),
        "final_return": {"mean": mean, "se": 1.0, "ci95": [mean - 1, mean + 1]},
        "final_returns": finals,
        "final_goal_share": 0.0,
        "greedy": {"reached_goal": None, "decisions_to_goal": None, "steps_to_goal": None},
        "warning": "the 95% interval rests on 2 independent runs (fewer than 5): not reliable",
    }
    summary = {"experiment": directory.name, "wall_s": 1.0, "conditions": {"options": entry}}
    (directory / "summary.json").write_text(json.dumps(summary))
    return directory


def test_compare_says_each_reliability_warning_once_with_its_count(tmp_path: Path) -> None:
    """Five experiments of two runs each: 5 rows and 10 pairs on too few runs are two
    warnings with their counts, not 15 lines."""
    dirs = [str(_summary(tmp_path / f"e{i}", [float(i), i + 1.0])) for i in range(5)]
    table = sopta("compare", *dirs, COLUMNS="200")
    assert table.returncode == 0, table.stderr
    warnings = [line for line in table.stdout.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 2, table.stdout
    assert "of 5 of 5 rows rest on fewer than 5 independent units" in warnings[0]
    assert warnings[1].startswith("warning: 10 of 10 probability-of-improvement intervals")
    data = json.loads(sopta("compare", *dirs, "--json").stdout)
    assert all("warning" in pair for pair in data["probability_of_improvement"])
