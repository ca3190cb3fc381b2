"""``sopta inspect``, its diagnostics, the option-graph figure and ``feature_sets: K``: on
hand-made inputs with known answers, and on a small experiment with the real components."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sopta import ConfigError
from sopta._analysis.diagnostics import goal_share_per_block, greedy_loop, option_statistics
from sopta._analysis.stats import summarize
from sopta._cli.main import main
from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment
from sopta._experiment.jobs import feature_set_of
from sopta._experiment.store import ResultsStore
from sopta_plugins.causal_map import TransitionCounts

pytestmark = pytest.mark.filterwarnings("ignore:random_walk. exploration covered")

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"
SMALL = [
    "runs=4",
    "feature_sets=2",
    "episodes=6",
    "agent.explorer.steps=3000",
    "agent.explorer.restart_every=300",
    "agent.world.max_steps=400",
    "runner.workers=1",
]


# -- diagnostics on known inputs -------------------------------------------------------------
def test_a_greedy_self_loop_is_found_with_where_it_starts() -> None:
    winners = [3, 7, 5, 5, 5, 5, 5]
    options = ["tf-ahead", "tf-right", "tf-back", "tf-back", "tf-back", "tf-back"]
    starts = [[1, 5, 0], [3, 5, 0], [5, 5, -1], [5.5, 5, -1], [5.5, 5, -1], [5.5, 5, -1]]
    loop = greedy_loop(winners, options, starts)
    assert loop is not None
    assert (loop.start, loop.period, loop.states, loop.options) == (3, 1, (5,), ("tf-back",))
    assert loop.pose == (5.5, 5.0, -1.0) and loop.repeats == 3


def test_a_two_option_cycle_is_a_cycle_of_period_two() -> None:
    winners = [1, 2, 3, 2, 3, 2, 3]
    options = ["a", "r", "l", "r", "l", "r"]
    starts = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 0, 0], [2, 0, 0], [1, 0, 0]]
    loop = greedy_loop(winners, options, starts)
    assert loop is not None and (loop.start, loop.period, loop.options) == (1, 2, ("r", "l"))


def test_an_episode_whose_decisions_never_repeat_has_no_loop() -> None:
    # the same winner and option again, but from another pose: not a cycle
    winners = [1, 1, 1, 1]
    starts = [[0, 0, 0], [1, 0, 0], [2, 0, 0]]
    assert greedy_loop(winners, ["a", "a", "a"], starts) is None


def test_goal_share_per_block() -> None:
    flags = np.array([True, False, False, False, True, True, True])
    assert goal_share_per_block(flags, 3) == pytest.approx([1 / 3, 2 / 3, 1.0])


def test_option_statistics_on_a_hand_made_map() -> None:
    causal_map = TransitionCounts(n_states=3, n_options=2)
    rows = [  # (s, o, s'): 0 -1-> 2 three times, 0 -1-> 1 once, 1 -0-> 1 (a self-loop) twice
        (0, 1, 2),
        (0, 1, 2),
        (0, 1, 2),
        (0, 1, 1),
        (1, 0, 1),
        (1, 0, 1),
    ]
    from sopta import OptionTransitions

    n = len(rows)
    causal_map.record(
        OptionTransitions(
            state=np.array([r[0] for r in rows]),
            option=np.array([r[1] for r in rows]),
            next_state=np.array([r[2] for r in rows]),
            steps=np.full(n, 10),
            reward=np.zeros(n),
            pose=np.column_stack([np.arange(n, dtype=float), np.zeros(n), np.zeros(n)]),
            terminated=np.zeros(n, dtype=bool),
            truncated=np.zeros(n, dtype=bool),
        )
    )
    stats = option_statistics(causal_map, min_count=1)
    assert stats.executions == 6
    assert stats.self_loop_share == pytest.approx(2 / 6)
    assert stats.top_outcome_share == pytest.approx((3 + 2) / 6)
    by_pair = {(p["state"], p["option"]): p for p in stats.pairs}
    assert by_pair[(0, 1)]["top_next_state"] == 2 and by_pair[(0, 1)]["top_share"] == 0.75
    # state 2 was reached at x = 0, 1, 2: spread sqrt(var x) = sqrt(2/3)
    spread = {d["state"]: d["position_std"] for d in stats.states}
    assert spread[2] == pytest.approx(np.sqrt(2 / 3))


def test_feature_set_of_spreads_runs_in_blocks() -> None:
    assert [feature_set_of(r, 20, 5) for r in range(20)] == [k for k in range(5) for _ in range(4)]
    assert [feature_set_of(r, 3, None) for r in range(3)] == [0, 1, 2]


def test_runs_that_do_not_divide_into_feature_sets_are_refused() -> None:
    with pytest.raises(ConfigError, match="multiple of feature_sets"):
        load_experiment(PAPER, ["runs=4", "feature_sets=3"])


# -- on a real, small experiment -------------------------------------------------------------
@pytest.fixture(scope="module")
def experiment_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("inspect") / "out"
    run_experiment(load_experiment(PAPER, SMALL), out, quiet=True)
    return out


def test_feature_sets_are_shared_by_blocks_of_runs(experiment_dir: Path) -> None:
    files = sorted(p.name for p in experiment_dir.glob("features/*/set-*.npz"))
    assert files == ["set-0.npz", "set-1.npz"]  # one feature hash shared by both conditions
    store = ResultsStore(experiment_dir)
    for condition in ("primitive", "options"):
        sets = [store.read_result(condition, run)["feature_set"] for run in range(4)]
        assert sets == [0, 0, 1, 1]
    summary = json.loads((experiment_dir / "summary.json").read_text())
    options = summary["conditions"]["options"]
    assert set(options["feature_sets"]) == {"0", "1"}
    assert [entry["runs"] for entry in options["feature_sets"].values()] == [2, 2]
    pooled = sorted(options["final_returns"])
    per_set = sorted(v for e in options["feature_sets"].values() for v in e["final_returns"])
    assert pooled == per_set
    # the runs of one feature set are not independent: the pooled interval is over the sets
    set_means = [np.mean(e["final_returns"]) for e in options["feature_sets"].values()]
    assert options["interval_over"] == "feature sets" and options["independent_units"] == 2
    expected = summarize(np.array(set_means))
    assert options["final_return"]["mean"] == pytest.approx(expected["mean"])
    assert options["final_return"]["ci95"] == pytest.approx(expected["ci95"])
    assert "rests on 2 independent feature sets" in options["warning"]
    per_set_entry = options["feature_sets"]["0"]
    assert per_set_entry["interval_over"] == "runs" and per_set_entry["independent_units"] == 2


def test_inspect_accounts_for_every_decision(experiment_dir: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["inspect", str(experiment_dir), "--json", "--block", "3"]) == 0
    report = json.loads(capsys.readouterr().out)
    store = ResultsStore(experiment_dir)
    for condition in ("primitive", "options"):
        runs = report["conditions"][condition]["runs"]
        assert [r["run"] for r in runs] == [0, 1, 2, 3]
        for run in runs:
            log = store.read_episodes(condition, run["run"])
            causal_map = TransitionCounts.load(
                store.run_dir(condition, run["run"]) / "causal_map.npz"
            )
            # every decision reached the map: as a transition, a goal, or a cut execution
            assert causal_map.executions == int(log["decisions"].sum())
            assert run["options"]["executions"] == int(causal_map.count.sum())
            assert run["goal_share_per_block"] == goal_share_per_block(log["reached_goal"], 3)
            assert run["decisions_per_episode"] == pytest.approx(log["decisions"].mean())
            assert 0.0 <= run["options"]["self_loop_share"] <= 1.0
    features = report["features"]
    assert len(features) == 2
    for entry in features:
        assert entry["quantization_error"] > 0.0 and 0.0 < entry["units_used"] <= 1.0


def test_inspect_prints_a_table_per_condition(experiment_dir: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["inspect", str(experiment_dir)]) == 0
    text = capsys.readouterr().out
    assert "primitive:" in text and "options:" in text
    assert "self-loops" in text and "quantization error" in text


def test_inspect_refuses_what_is_not_a_results_directory(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["inspect", str(tmp_path)]) == 2
    assert "not a sopta results directory" in capsys.readouterr().err


def test_the_option_graph_is_drawn_for_conditions_with_options(experiment_dir: Path) -> None:
    figures = sorted(p.name for p in (experiment_dir / "figures").glob("*.png"))
    assert "option_graph_options.png" in figures
    assert "option_graph_primitive.png" not in figures
    assert (experiment_dir / "figures" / "option_graph_options.png").stat().st_size > 10_000


def test_compare_shows_a_row_per_feature_set(experiment_dir: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["compare", str(experiment_dir), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    labels = [row["condition"] for row in data["conditions"]]
    assert labels == [
        "primitive",
        "primitive [feature set 0]",
        "primitive [feature set 1]",
        "options",
        "options [feature set 0]",
        "options [feature set 1]",
    ]
    assert [row["runs"] for row in data["conditions"]] == [4, 2, 2, 4, 2, 2]
    # the probability of improvement compares the pooled conditions only
    assert [(p["a"], p["b"]) for p in data["probability_of_improvement"]] == [
        ("primitive", "options")
    ]
    # 2 feature sets per condition: the pair rests on 2 units, and says so
    (pair,) = data["probability_of_improvement"]
    assert "rests on 2 independent unit(s)" in pair["warning"]
    assert main(["compare", str(experiment_dir)]) == 0
    text = capsys.readouterr().out
    assert text.count("[feature") == 4  # rich may wrap the rest of a label
    assert "warning: P(primitive > options)" in text


def test_map_size_counts_states_transitions_and_deterministic_pairs() -> None:
    from sopta import OptionTransitions
    from sopta._cli.map import map_size

    causal_map = TransitionCounts(n_states=4, n_options=2)
    rows = [(0, 0, 1), (0, 0, 1), (0, 1, 2), (0, 1, 3), (1, 0, 2)]  # (0, 0) deterministic
    n = len(rows)
    causal_map.record(
        OptionTransitions(
            state=np.array([r[0] for r in rows]),
            option=np.array([r[1] for r in rows]),
            next_state=np.array([r[2] for r in rows]),
            steps=np.full(n, 3),
            reward=np.zeros(n),
            pose=np.zeros((n, 3)),
            terminated=np.zeros(n, dtype=bool),
            truncated=np.zeros(n, dtype=bool),
        )
    )
    size = map_size(causal_map)
    assert size["states"] == 4 and size["transitions"] == 4 and size["executions"] == 5
    # pairs tried twice or more: (0, 0) -> always 1, (0, 1) -> 2 or 3; (1, 0) was tried once
    assert size["pairs_tried"] == 2 and size["deterministic_share"] == 0.5
    assert size["top_outcome_share"] == pytest.approx((2 + 1 + 1) / 5)


def test_sopta_map_prints_the_size_and_writes_the_picture(experiment_dir: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    picture = experiment_dir.parent / "map.png"
    assert main(["map", str(experiment_dir), "--run", "1", "--out", str(picture)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("options (run 1): ") and "deterministic" in text
    assert picture.stat().st_size > 10_000
    assert main(["map", str(experiment_dir), "--run", "2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report["conditions"]) == {"options"}  # primitives have no high-level actions
    causal_map = TransitionCounts.load(
        ResultsStore(experiment_dir).run_dir("options", 2) / "causal_map.npz"
    )
    assert report["conditions"]["options"]["executions"] == int(causal_map.count.sum())
    assert main(["map", str(experiment_dir), "--run", "9"]) == 2
    assert "--run 9: " in (err := capsys.readouterr().err) and "has 4 run(s), numbered 0..3" in err


def test_plot_writes_where_out_says(experiment_dir: Path, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """`sopta plot DIR --out OTHER` draws into OTHER and leaves DIR/figures as it was."""
    before = {p.name: p.stat().st_mtime_ns for p in (experiment_dir / "figures").iterdir()}
    other = tmp_path / "other"
    assert main(["plot", str(experiment_dir), "--out", str(other)]) == 0
    printed = capsys.readouterr().out.split()
    assert printed and all(Path(p).parent == other for p in printed)
    assert "figure4_learning_curves.png" in {p.name for p in other.iterdir()}
    after = {p.name: p.stat().st_mtime_ns for p in (experiment_dir / "figures").iterdir()}
    assert after == before


def test_plot_and_map_refuse_a_directory_that_another_process_writes(
    experiment_dir: Path,
    tmp_path: Path,
    capsys,  # type: ignore[no-untyped-def]
) -> None:
    """While a `sopta run` holds DIR's lock, `plot` and `map` do not write into DIR; writing
    elsewhere (--out) needs no lock."""
    holder = ResultsStore(experiment_dir).lock
    holder.acquire()
    try:
        assert main(["plot", str(experiment_dir)]) == 2
        assert "is being written by another sopta run" in capsys.readouterr().err
        assert main(["map", str(experiment_dir), "--run", "1"]) == 2
        assert "is being written by another sopta run" in capsys.readouterr().err
        assert main(["map", str(experiment_dir), "--out", str(tmp_path / "m.png")]) == 0
    finally:
        holder.release()
