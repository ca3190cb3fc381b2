"""Ablations as grids (``sweep:``): a grid expands into named conditions, crossed with
``conditions:``, validated like any condition (a bad value located in the file), keys that do
not apply to a point dropped for it, empty and huge grids refused, and ``sopta compare`` shows
the grid as a table."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import sopta
from sopta._config.models import load_experiment
from sopta._config.sweep import MAX_GRID_CONDITIONS

pytestmark = pytest.mark.filterwarnings("ignore:random_walk. exploration covered")

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SOPTA = str(Path(sys.executable).with_name("sopta"))


def write(tmp_path: Path, text: str, name: str = "grid.yaml") -> Path:
    path = tmp_path / name
    path.write_text(f"extends: {PAPER}\nname: grid\n{text}", encoding="utf-8")
    return path


def error(path: Path, *overrides: str) -> str:
    with pytest.raises(sopta.ConfigError) as info:
        load_experiment(path, overrides)
    return str(info.value)


FEATURES = """sweep:
  agent.feature_learner.type: [gng, som]
  agent.feature_learner.max_nodes: [20, 40, 80]
"""
WITHOUT_CONDITIONS = "conditions: {primitive: null, options: null}\n"


def test_the_issues_grid_expands_into_named_conditions_crossed_with_the_conditions(
    tmp_path: Path,
) -> None:
    exp = load_experiment(write(tmp_path, FEATURES))
    gng = [f"gng_max_nodes-{n}" for n in (20, 40, 80)]
    assert list(exp.conditions) == [
        *(f"primitive-{g}" for g in gng),
        "primitive-som",
        *(f"options-{g}" for g in gng),
        "options-som",
    ]
    for base in ("primitive", "options"):
        for n in (20, 40, 80):
            agent = exp.conditions[f"{base}-gng_max_nodes-{n}"]
            assert agent.feature_learner.type == "gng" and agent.feature_learner.max_nodes == n
            assert agent.actions.type == base
        som = exp.conditions[f"{base}-som"]
        assert som.feature_learner.type == "som" and not hasattr(som.feature_learner, "max_nodes")
    assert exp.grid is not None and exp.grid["keys"] == [
        "agent.feature_learner.type",
        "agent.feature_learner.max_nodes",
    ]
    # max_nodes does not apply to a SOM: the SOM's point has no value for it
    assert exp.grid["conditions"]["options-som"] == {
        "condition": "options",
        "values": {"agent.feature_learner.type": "som"},
    }


def test_a_grid_condition_is_the_condition_written_by_hand(tmp_path: Path) -> None:
    grid = load_experiment(write(tmp_path, FEATURES))
    by_hand = load_experiment(
        write(
            tmp_path,
            "conditions:\n  options:\n    agent.feature_learner.max_nodes: 80\n  primitive: null\n",
            "hand.yaml",
        )
    )
    assert (
        grid.conditions["options-gng_max_nodes-80"].model_dump()
        == by_hand.conditions["options"].model_dump()
    )


def test_without_conditions_the_points_are_the_conditions_and_names_stay_names(
    tmp_path: Path,
) -> None:
    exp = load_experiment(
        write(
            tmp_path,
            WITHOUT_CONDITIONS + "sweep:\n  agent.learner.alpha: [0.05, 0.2]\n"
            "  agent.feature_learner.alpha: [0.5]\n  agent.learner.gamma: [1.0]\n"
            "  agent.actions.block_self_loops: [true, false]\n",
        )
    )
    assert list(exp.conditions) == [
        f"learner_alpha-{a}_feature_learner_alpha-0p5_gamma-1p0_block_self_loops-{b}"
        for a in ("0p05", "0p2")
        for b in ("true", "false")
    ]
    point = exp.grid["conditions"][next(iter(exp.conditions))]  # type: ignore[index]
    assert point["condition"] is None and point["values"]["agent.learner.alpha"] == 0.05
    assert exp.conditions[next(iter(exp.conditions))].learner.alpha == 0.05


def test_a_bad_value_is_located_in_the_file_like_any_condition(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        "sweep:\n  agent.feature_learner.type: [gng]\n  agent.feature_learner.max_nodes:\n"
        "    - 20\n    - -1\n",
    )
    message = error(path)
    assert message == (
        f"{path}:7: agent.feature_learner.max_nodes: Input should be greater than or equal to "
        "2 (in condition 'primitive-gng_max_nodes-m1')"
    )
    unknown = write(tmp_path, "sweep:\n  agent.feature_learner.type: [gng, kohonen]\n", "u.yaml")
    assert f"{unknown}:4: agent.feature_learner.type: unknown feature_learner type 'kohonen'" in (
        error(unknown)
    )


@pytest.mark.parametrize(
    ("sweep", "line", "fragment"),
    [
        ("sweep: {}\n", 3, "sweep: empty (no key to vary)"),
        ("sweep:\n  agent.learner.alpha: []\n", 4, "an empty list gives no grid point"),
        ("sweep:\n  agent.learner.alpha: 0.2\n", 4, "sweep.agent.learner.alpha: Input should be a"),
        ("sweep:\n  episodes: [1, 2]\n", 4, "must be a dotted key under 'agent'"),
        ("sweep:\n  agent.learner.alpha: [0.2, 0.2]\n", 4, "0.2 is listed twice"),
        (
            "sweep:\n  agent.feature_learner.max_nodez: [20, 40]\n",
            4,
            "agent.feature_learner.max_nodez: applies to no grid point",
        ),
    ],
)
def test_bad_sweeps_are_refused_where_they_are_written(
    tmp_path: Path, sweep: str, line: int, fragment: str
) -> None:
    path = write(tmp_path, sweep)
    message = error(path)
    assert message.startswith(f"{path}:{line}: ") and fragment in message, message


def test_a_huge_grid_is_refused_with_its_size(tmp_path: Path) -> None:
    values = list(range(2, 2 + 70))
    path = write(
        tmp_path,
        f"sweep:\n  agent.feature_learner.max_nodes: {values}\n  agent.learner.alpha: [0.1, 0.2]\n",
    )
    message = error(path)
    assert message == (
        f"{path}:3: sweep: 70 x 2 = 140 grid points x 2 conditions = 280 conditions, more "
        f"than {MAX_GRID_CONDITIONS} (each is `runs` task runs); split the sweep into several "
        "experiments"
    )


def test_sopta_validate_reports_a_bad_grid_without_a_traceback(tmp_path: Path) -> None:
    path = write(tmp_path, "sweep: {}\n")
    result = subprocess.run(
        [SOPTA, "validate", str(path)], capture_output=True, text=True, check=False
    )
    assert result.returncode == 2
    assert "sweep: empty" in result.stderr and "Traceback" not in result.stderr


def test_a_grid_runs_shares_feature_sets_and_compare_shows_it_as_a_table(tmp_path: Path) -> None:
    """Two grid points that differ only in the learner share their feature sets (the rule of
    any two conditions); ``feature_sets`` spreads each point's runs as it would a condition's."""
    path = write(tmp_path, WITHOUT_CONDITIONS + "sweep:\n  agent.learner.alpha: [0.1, 0.3]\n")
    out = tmp_path / "out"
    overrides = [
        "runs=2",
        "episodes=3",
        "feature_sets=1",
        "agent.explorer.steps=2000",
        "agent.world.max_steps=200",
        "runner.workers=1",
    ]
    run = subprocess.run(
        [SOPTA, "run", str(path), *overrides, "--out", str(out), "--quiet"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["conditions"]) == ["alpha-0p1", "alpha-0p3"]
    assert summary["grid"]["keys"] == ["agent.learner.alpha"]
    assert len(list((out / "features").glob("*/set-0.npz"))) == 1  # one feature set for both
    compare = subprocess.run(
        [SOPTA, "compare", str(out), "--json"], capture_output=True, text=True, check=False
    )
    assert compare.returncode == 0, compare.stderr
    [grid] = json.loads(compare.stdout)["grids"]
    assert [(r["condition"], r["values"]) for r in grid["rows"]] == [
        ("alpha-0p1", {"agent.learner.alpha": 0.1}),
        ("alpha-0p3", {"agent.learner.alpha": 0.3}),
    ]
    for row in grid["rows"]:
        assert row["final_return"] == summary["conditions"][row["condition"]]["final_return"]
    table = subprocess.run(
        [SOPTA, "compare", str(out)],
        capture_output=True,
        text=True,
        check=False,
        env={"COLUMNS": "160", "PATH": ""},
    )
    assert table.returncode == 0, table.stderr
    assert "grid of grid: final return per grid condition" in table.stdout
    assert "learner.alpha" in table.stdout and "alpha-0p3" in table.stdout


def test_the_shipped_feature_grid_is_four_points_per_condition() -> None:
    exp = load_experiment(ROOT / "configs" / "ablations" / "feature_grid.yaml")
    points = [*(f"gng_max_nodes-{n}" for n in (20, 40, 80)), "som_rows-6_cols-7"]
    assert list(exp.conditions) == [f"{c}-{p}" for c in ("primitive", "options") for p in points]
    som = exp.conditions["options-som_rows-6_cols-7"].feature_learner
    assert (som.type, som.rows, som.cols) == ("som", 6, 7)
