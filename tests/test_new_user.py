"""What a new user trips on, tried from the README and docs alone (issue 26): each trip is a
command a user runs, and each test runs it."""

from __future__ import annotations

import json
import shlex
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import sopta
from sopta._cli.main import main
from sopta._config.models import load_experiment
from sopta._experiment.budgets import BudgetWarning, budget_line
from sopta._experiment.driver import run_experiment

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


def cli(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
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
    ran = cli(
        "run", str(path), *FAST, "--conditions", "alpha-0p1,alpha-0p3", "--out", str(out), "--quiet"
    )
    assert ran.returncode == 0, ran.stderr
    data = cli("compare", str(out), "--json")
    assert data.returncode == 0, data.stderr
    [grid] = json.loads(data.stdout)["grids"]
    assert [row["condition"] for row in grid["rows"]] == ["alpha-0p1", "alpha-0p3"]
    assert grid["not_run"] == ["alpha-0p2"]
    table = cli("compare", str(out), COLUMNS="200")
    assert table.returncode == 0, table.stderr
    assert "final return per grid condition (2 of 3 ran)" in table.stdout


def _summary(directory: Path, finals: list[float]) -> Path:
    """test_cli's summary.json, with the warning the summary gives an interval on few runs."""
    from test_cli import _summary as written

    written(directory, directory.name, finals)
    summary = json.loads((directory / "summary.json").read_text())
    summary["conditions"]["options"]["warning"] = (
        "the 95% interval rests on 2 independent runs (fewer than 5): it is not reliable"
    )
    (directory / "summary.json").write_text(json.dumps(summary))
    return directory


def test_compare_says_each_reliability_warning_once_with_its_count(tmp_path: Path) -> None:
    """Five experiments of two runs each: 5 rows and 10 pairs on too few runs are two
    warnings with their counts, not 15 lines."""
    dirs = [str(_summary(tmp_path / f"e{i}", [float(i), i + 1.0])) for i in range(5)]
    table = cli("compare", *dirs, COLUMNS="200")
    assert table.returncode == 0, table.stderr
    warnings = [line for line in table.stdout.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 2, table.stdout
    assert "of 5 of 5 rows rest on fewer than 5 independent units" in warnings[0]
    assert warnings[1].startswith("warning: 10 of 10 probability-of-improvement intervals")
    data = json.loads(cli("compare", *dirs, "--json").stdout)
    assert all("warning" in pair for pair in data["probability_of_improvement"])


# -- one small real run, for inspect, map, plan and the budgets ------------------------------
SMALL = [
    "runs=2",
    "episodes=3",
    "agent.explorer.steps=2000",
    "evaluation.final_window=5",
    "runner.workers=1",
]


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[warnings.WarningMessage]]:
    """paper.yaml's two conditions at a tiny budget, and the warnings the run raised."""
    out = tmp_path_factory.mktemp("new-user") / "out"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_experiment(load_experiment(PAPER, SMALL), out, quiet=True)
    return out, list(caught)


def _budget_warnings(caught: list[warnings.WarningMessage]) -> list[str]:
    return [str(w.message) for w in caught if issubclass(w.category, BudgetWarning)]


def test_a_final_window_longer_than_the_episodes_is_warned_about(results) -> None:  # type: ignore[no-untyped-def]
    said = _budget_warnings(results[1])
    assert any("evaluation.final_window is 5, more than the 3 episodes" in s for s in said), said


def test_a_largest_size_the_exploration_never_reaches_is_warned_about(results) -> None:  # type: ignore[no-untyped-def]
    """2,000 steps grow paper.yaml's GNG (a node every 200 steps) to 12 of its 40 units:
    max_nodes 40 and 80 would be the same experiment, and the run says so."""
    out, caught = results
    reports = [json.loads(p.read_text()) for p in sorted(out.glob("features/*/set-*.json"))]
    grown = max(r["units"] for r in reports)
    assert grown < 40 and {r["max_units"] for r in reports} == {40}
    said = _budget_warnings(caught)
    assert any(f"grew to at most {grown} of its 40 units in 2,000" in s for s in said), said


def test_sopta_run_says_what_runs_and_episodes_do_not_shorten() -> None:
    line = budget_line(load_experiment(PAPER, ["runs=2", "episodes=20"]))
    assert "2 condition(s) x 2 run(s) x 20 episode(s)" in line
    assert "2 feature set(s) learned first, 50,000 exploration steps each" in line
    assert "do not shorten the exploration" in line


def test_inspect_labels_a_primitive_conditions_executions(results, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["inspect", str(results[0])]) == 0
    text = capsys.readouterr().out
    primitive = text.split("\nprimitive:")[1].split("\noptions:")[0]
    options = text.split("\noptions:")[1]
    assert "  primitive actions (one step each): self-loops" in primitive
    assert "  options: self-loops" not in primitive
    assert "  options: self-loops" in options


def test_sopta_map_without_out_writes_where_the_docs_say(results, capsys) -> None:  # type: ignore[no-untyped-def]
    out = results[0]
    assert main(["map", str(out), "--run", "1"]) == 0
    picture = out / "figures" / "causal_map_options_run-1.png"
    assert picture.is_file() and f"picture: {picture}" in capsys.readouterr().out
    docs = " ".join((ROOT / "docs" / "causal_map.md").read_text(encoding="utf-8").split())
    assert "Without `--out` the picture goes into the results directory itself, " in docs
    assert "`DIR/figures/causal_map_<condition>_run-<k>.png`" in docs


def test_sopta_plan_names_a_goal_outside_the_free_space_once(results, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["plan", str(results[0]), "--goal", "50,50", "--goal-by", "pose"]) == 2
    err = capsys.readouterr().err
    assert "the goal (50, 50) is outside" in err and "(50, 50) (50, 50)" not in err


def test_sopta_plan_says_what_its_destinations_are(results, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["plan", str(results[0]), "--goal", "5,5", "--goal-by", "pose", "--json"]) == 0
    for run in json.loads(capsys.readouterr().out)["conditions"]["options"]["runs"]:
        kinds = {"at the goal", "the nearest state", "none: recorded paths pass the goal"}
        assert run["destinations_are"] in kinds
        assert (run["destinations"] == []) == run["destinations_are"].startswith("none")
    docs = " ".join((ROOT / "docs" / "causal_map.md").read_text(encoding="utf-8").split())
    assert "`stuck` (the robot reached a state from which the map knows no option" in docs
    assert "`destinations_are`" in docs


def test_an_empty_destination_list_is_a_plan_by_paths_that_pass_the_goal() -> None:
    """States at x = 0 and 2, the goal at x = 1 between them: no state is at the goal, the
    recorded path 0 -> 1 passes it, and the plan's destinations are empty for that reason."""
    from sopta._analysis.planning import CausalMapPlanner
    from sopta._cli.plan import _destinations_are
    from sopta_plugins.causal_map import TransitionCounts

    causal_map = TransitionCounts(n_states=2, n_options=1)
    causal_map.record(
        sopta.OptionTransitions(
            state=np.array([0, 1]),
            option=np.array([0, 0]),
            next_state=np.array([1, 0]),
            steps=np.array([10, 10]),
            reward=np.zeros(2),
            pose=np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
            terminated=np.zeros(2, dtype=bool),
            truncated=np.zeros(2, dtype=bool),
        )
    )
    goal = np.array([1.0, 0.0])
    planner = CausalMapPlanner(causal_map, goal, radius=0.3)
    assert planner.plan.destinations == ()
    assert planner.plan.reach[0] == pytest.approx(1.0)
    assert _destinations_are(causal_map, (), goal, 0.3) == "none: recorded paths pass the goal"
    far = np.array([9.0, 0.0])
    assert _destinations_are(causal_map, (0,), far, 0.3) == "the nearest state"


# -- sopta validate --------------------------------------------------------------------------
def test_sopta_validate_reports_every_error_of_a_file(tmp_path: Path) -> None:
    path = tmp_path / "two.yaml"
    path.write_text(
        f"extends: {PAPER}\nname: two\nconditions:\n"
        "  primitive: {agent.actions: {type: primitive}, agent.world.start: {x: 50, y: 50}}\n"
        "  options: {agent.world.start: {x: 9.9, y: 5.0}}\n",
        encoding="utf-8",
    )
    result = cli("validate", str(path))
    assert result.returncode == 2
    assert "(50, 50) is outside the free space" in result.stderr
    assert "(9.9, 5) is " in result.stderr  # closer to the wall than the robot's radius
    assert "(in condition 'primitive')" in result.stderr
    assert "(in condition 'options')" in result.stderr


def test_sopta_validate_takes_overrides_as_sopta_run_does() -> None:
    refused = cli("validate", str(PAPER), "agent.world.start={x: 50, y: 50}")
    assert refused.returncode == 2
    assert "no such config file" not in refused.stderr
    assert "agent.world.start: (50, 50) is outside the free space" in refused.stderr
    fine = cli("validate", str(PAPER), "runs=2", "agent.learner.alpha=0.2")
    assert fine.returncode == 0, fine.stderr
    assert "ok (experiment 'paper'" in fine.stdout


# -- Ctrl-C ----------------------------------------------------------------------------------
def test_an_interrupted_run_names_the_command_that_finishes_it(tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = [*FAST[:-1], "agent.explorer.steps=40000", "runner.workers=1"]
    process = subprocess.Popen(
        [SOPTA, "run", str(PAPER), *args, "--conditions", "primitive", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # once a feature set is committed there is something to finish (an interrupt before
        # that discards the directory: the next run starts afresh)
        for _ in range(2400):
            if list(out.glob("features/*/set-0.json")) or process.poll() is not None:
                break
            time.sleep(0.05)
        # into the next feature set's walk (a Ctrl-C inside pydantic's model building, as the
        # job starts, is turned into a SchemaError by pydantic-core: not what is tested here)
        time.sleep(1.0)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, err
    assert "sopta: interrupted; what finished is kept, and `sopta run " in err
    hint = err.split("`")[1]
    assert hint.endswith(f"--out {out} --resume")
    words = shlex.split(hint)
    resumed = subprocess.run(
        [SOPTA, *words[1:], "--quiet"], capture_output=True, text=True, check=False
    )
    assert resumed.returncode == 0, resumed.stderr
    assert (out / "summary.json").is_file()


# -- the envs --------------------------------------------------------------------------------
def test_a_misspelt_world_env_argument_gets_the_nearest_field() -> None:
    gymnasium = pytest.importorskip("gymnasium")
    import sopta.envs

    with pytest.raises(sopta.ConfigError, match="mapp: no such argument; did you mean 'map'"):
        gymnasium.make("sopta-world/laser_maze-v0", mapp="tmaze")
    with pytest.raises(sopta.PluginError, match="did you mean 'laser_maze'"):
        sopta.envs.WorldEnv("lasr_maze")
    # through gymnasium.make, an id no plugin registered is Gymnasium's to refuse (docs/envs.md)
    with pytest.raises(gymnasium.error.NameNotFound):
        gymnasium.make("sopta-world/lasr_maze-v0")
    docs = " ".join((ROOT / "docs" / "envs.md").read_text(encoding="utf-8").split())
    assert "is refused by Gymnasium itself, before sopta is asked" in docs


def test_warnings_while_the_options_env_is_built_point_at_the_config() -> None:
    pytest.importorskip("gymnasium")
    from sopta.envs import OptionsEnv

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        OptionsEnv(PAPER, condition="options", overrides=["agent.explorer.steps=500"])
    coverage = [w for w in caught if "exploration covered" in str(w.message)]
    assert coverage, [str(w.message) for w in caught]
    assert all(w.filename == str(PAPER) for w in coverage)
    assert not any("site-packages" in w.filename or "/sopta/" in w.filename for w in caught)
