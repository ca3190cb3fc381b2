"""Planning on a causal map: a small hand-made graph with a known answer, and planned episodes
of the real agent in the real world (``sopta plan``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sopta import OptionTransitions
from sopta._analysis.planning import CausalMapPlanner
from sopta._cli.main import main
from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment
from sopta_plugins.causal_map import TransitionCounts

pytestmark = pytest.mark.filterwarnings("ignore:random_walk. exploration covered")

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"


def _map(
    rows: list[tuple[int, int, int, int, float, float]], n_states: int = 5
) -> TransitionCounts:
    """rows: (state, option, next state, steps, x, y reached)."""
    causal_map = TransitionCounts(n_states=n_states, n_options=2)
    n = len(rows)
    causal_map.record(
        OptionTransitions(
            state=np.array([r[0] for r in rows]),
            option=np.array([r[1] for r in rows]),
            next_state=np.array([r[2] for r in rows]),
            steps=np.array([r[3] for r in rows]),
            reward=np.zeros(n),
            pose=np.array([[r[4], r[5], 0.0] for r in rows]),
            terminated=np.zeros(n, dtype=bool),
            truncated=np.zeros(n, dtype=bool),
        )
    )
    return causal_map


# A line of places 0 - 1 - 2 - 3 at x = 0, 1, 2, 3 and a detour 4 at x = 10 (off the way):
# option 0 goes right (10 steps a hop), option 1 goes left; from 1, option 1 usually (3 of 4)
# falls into the detour 4, from which option 0 leads to 2 in 100 steps.
GRAPH = [
    (0, 0, 1, 10, 1.0, 0.0),
    (1, 0, 2, 10, 2.0, 0.0),
    (2, 0, 3, 10, 3.0, 0.0),
    (3, 1, 2, 10, 2.0, 0.0),
    (2, 1, 1, 10, 1.0, 0.0),
    (1, 1, 0, 10, 0.0, 0.0),
    (1, 1, 4, 50, 10.0, 0.0),
    (1, 1, 4, 50, 10.0, 0.0),
    (1, 1, 4, 50, 10.0, 0.0),
    (4, 0, 2, 100, 2.0, 0.0),
]


def test_the_plan_is_the_shortest_expected_path_to_where_the_goal_is_reached() -> None:
    planner = CausalMapPlanner(_map(GRAPH), np.array([3.2, 0.0]), radius=0.5)
    plan = planner.plan
    assert plan.destinations == (3,)
    assert plan.cost[[0, 1, 2, 3]].tolist() == [30.0, 20.0, 10.0, 0.0]
    # from 4 the only known way is option 0 to 2 (100 steps), and that path, from x = 10 to
    # x = 2, passes the goal at x = 3.2 on the way: the goal is reached during it
    assert plan.cost[4] == 100.0
    assert [planner.choose(s) for s in range(4)] == [0, 0, 0, 1]  # at 3: the approach option
    # a state the map never saw an option from knows no choice
    assert np.isinf(CausalMapPlanner(_map(GRAPH[:1]), np.array([1.0, 0.0]), 0.5).plan.cost[4])


def test_the_plan_pays_for_uncertain_outcomes() -> None:
    """Towards 0, option 1 from 1 reaches 0 only once in 4 (10 steps) and falls into the
    detour 4 otherwise (50 steps), from which the way back is 4 -> 2 -> 1 (100 + 10 steps):

        C(1) = (10 + 3 * 50) / 4 + 3/4 C(4),  C(4) = 100 + C(2),  C(2) = 10 + C(1)

    so C(4) = 600, C(1) = 490, C(2) = 500 and C(3) = 510."""
    planner = CausalMapPlanner(_map(GRAPH), np.array([0.0, 0.0]), radius=0.5)
    assert planner.plan.destinations == (0,)
    assert planner.choose(1) == 1
    np.testing.assert_allclose(planner.plan.cost, [0.0, 490.0, 500.0, 510.0, 600.0], atol=1e-6)
    offered = np.array([True, False])
    assert planner.choose(1, offered) == 0  # only what the state offers


def test_a_goal_on_the_way_of_an_execution_is_reached_during_it() -> None:
    """(8, 0) is no state's place, but the detour 1 -> 4 (x = 1 to x = 10) passes it:

        C(1) = (10 + 3 * 50) / 4 + 1/4 C(0),  C(0) = 10 + C(1)   =>   C(1) = 170 / 3

    and 4 -> 2 (x = 10 to x = 2) passes it too."""
    planner = CausalMapPlanner(_map(GRAPH), np.array([8.0, 0.0]), radius=0.5)
    assert planner.plan.destinations == ()
    c1 = 170.0 / 3.0
    np.testing.assert_allclose(planner.plan.cost, [10 + c1, c1, 10 + c1, 20 + c1, 100.0], atol=1e-6)
    assert planner.choose(1) == 1


def test_an_option_that_loops_back_99_percent_of_the_time_costs_its_exact_expectation() -> None:
    """Issue 17's example: from 0 the only option ends back in 0 in 99 of 100 tries and reaches
    the goal's state 1 in 1, 10 steps a try: C(0) = 10 + 0.99 C(0), so C(0) = 1000 exactly
    (value iteration from 1e6 stopped after 500 sweeps at 7564)."""
    rows = [(0, 0, 0, 10, 0.0, 0.0)] * 99 + [(0, 0, 1, 10, 5.0, 0.0), (1, 0, 1, 1, 5.0, 0.0)]
    planner = CausalMapPlanner(_map(rows, n_states=2), np.array([5.0, 0.0]), radius=0.5)
    plan = planner.plan
    assert plan.destinations == (1,) and plan.converged
    np.testing.assert_allclose(plan.cost, [1000.0, 0.0], rtol=1e-12)
    np.testing.assert_allclose(plan.reach, [1.0, 1.0])


def test_a_risk_of_a_dead_end_is_no_expected_step_count() -> None:
    """From 0, option 0 reaches the goal's state 1 half the time and a state 2 that the map
    knows no option from otherwise: the plan reaches the goal with probability 1/2, and its
    cost (which counts the dead end as a fixed penalty) is not reported as steps."""
    rows = [(0, 0, 1, 10, 5.0, 0.0), (0, 0, 2, 10, -5.0, 0.0), (1, 0, 1, 1, 5.0, 0.0)]
    planner = CausalMapPlanner(_map(rows, n_states=3), np.array([5.0, 0.0]), radius=0.5)
    plan = planner.plan
    assert plan.converged and plan.choice[0] == 0
    np.testing.assert_allclose(plan.reach, [0.5, 1.0, 0.0])
    assert np.isinf(plan.cost[0]) and np.isinf(plan.cost[2]) and plan.cost[1] == 0.0


def test_the_planner_matches_a_linear_solve_on_random_maps() -> None:
    """On random maps where every state has a way to the goal, the plan's costs satisfy the
    Bellman equation, and the cost of its policy is the linear solve (I - T_pi) C = k_pi."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        n = 6
        rows = []
        for s in range(1, n):
            for o in range(2):
                for _ in range(int(rng.integers(1, 6))):
                    nxt = int(rng.integers(0, n))
                    rows.append((s, o, nxt, int(rng.integers(1, 30)), float(nxt), 5.0))
            rows.append((s, 0, s - 1, 5, float(s - 1), 5.0))  # a sure way down to 0
        rows.append((0, 0, 0, 1, 0.0, 5.0))
        causal_map = _map(rows, n_states=n)
        plan = CausalMapPlanner(causal_map, np.array([0.0, 5.0]), radius=0.3).plan
        assert plan.destinations == (0,) and plan.converged
        t = np.zeros((n, 2, n))
        k = np.full((n, 2), np.inf)
        for s in range(n):
            for o in range(2):
                outcome = causal_map.outcomes(s, o)
                if outcome.count.sum():
                    t[s, o, outcome.next_state] = outcome.count / outcome.count.sum()
                    k[s, o] = outcome.count @ outcome.mean_steps / outcome.count.sum()
        q = k + t @ plan.cost
        np.testing.assert_allclose(plan.cost[1:], q[1:].min(axis=1), rtol=1e-9)
        pi = plan.choice[1:]
        t_pi = t[np.arange(1, n), pi][:, 1:]
        exact = np.linalg.solve(np.eye(n - 1) - t_pi, k[np.arange(1, n), pi])
        np.testing.assert_allclose(plan.cost[1:], exact, rtol=1e-9)


def test_without_a_way_to_the_goal_the_nearest_place_is_the_destination() -> None:
    planner = CausalMapPlanner(_map(GRAPH), np.array([8.0, 3.0]), radius=0.5)
    assert planner.plan.destinations == (4,)  # 3.6 m away; state 3 is 5.8 m away


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("plan") / "out"
    overrides = [
        "runs=2",
        "episodes=15",
        "agent.explorer.steps=5000",
        "agent.explorer.restart_every=250",
        "agent.actions.block_self_loops=true",
        "runner.workers=1",
        "conditions.primitive.agent.actions={type: primitive}",
    ]
    run_experiment(load_experiment(PAPER, overrides), out, quiet=True)
    return out


def test_sopta_plan_runs_a_planned_episode_per_run_in_the_real_world(trained: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["plan", str(trained), "--goal", "5,5", "--goal-by", "pose", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["goal"] == [5.0, 5.0] and set(report["conditions"]) == {"options"}
    entry = report["conditions"]["options"]
    assert [r["run"] for r in entry["runs"]] == [0, 1]
    for run in entry["runs"]:
        assert run["decisions"] >= 1 and 1 <= run["steps"] <= 2000
        assert run["reached_goal"] == (run["steps"] < 2000 and not run["stuck"])
        assert run["destinations"]
        # an expected step count only for a converged plan that surely reaches the goal
        assert 0.0 <= run["reach_probability"] <= 1.0
        if run["expected_steps"] is not None:
            assert run["plan_converged"] and run["reach_probability"] > 1.0 - 1e-9
    share = sum(r["reached_goal"] for r in entry["runs"]) / 2
    assert entry["pooled"]["reached_goal"] == share
    assert main(["plan", str(trained), "--goal", "5,5", "--goal-by", "pose"]) == 0
    text = capsys.readouterr().out
    assert (
        "planning to (5, 5) by the simulator's pose (diagnostic) reached the goal in "
        f"{int(2 * share)} of 2 runs" in text
    )


def test_sopta_plan_refuses_a_goal_outside_the_free_space(trained: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["plan", str(trained), "--goal", "1,1", "--goal-by", "pose"]) == 2
    assert "goal" in capsys.readouterr().err
    assert main(["plan", str(trained), "--goal", "nine,5", "--goal-by", "pose"]) == 2
    assert "expected X,Y" in capsys.readouterr().err
    assert main(["plan", str(trained), "--goal-scan", "1,1"]) == 2
    assert "outside the free space" in capsys.readouterr().err
    assert main(["plan", str(trained), "--goal-odometry", "0,-3"]) == 2
    assert "goal (1, 2)" in capsys.readouterr().err  # (0, -3) from the start (1, 5)


CORRIDOR = """\
name: corridor-plan
plugins: [fake_plugin, causal_map]
runs: 1
episodes: 3
agent:
  world: {type: corridor}
  explorer: {type: fake_explorer}
  feature_learner: {type: fixed_prototypes, units: 4}
  actions: {type: options}
  learner: {type: fake_learner}
"""


def test_sopta_plan_says_when_a_world_cannot_move_its_goal(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    # a third-party world (the kit's corridor) implements neither goal_region nor move_goal:
    # plan must say so through the World interface, not write a goal into its config
    config = tmp_path / "corridor.yaml"
    config.write_text(CORRIDOR, encoding="utf-8")
    out = tmp_path / "out"
    run_experiment(load_experiment(config, []), out, quiet=True)
    assert (out / "conditions" / "default" / "run-0" / "causal_map.npz").is_file()
    assert main(["plan", str(out), "--goal", "3,0", "--goal-by", "pose"]) == 2
    err = capsys.readouterr().err
    assert "sopta plan --goal: world 'corridor': FakeWorld cannot move its goal" in err
    assert main(["plan", str(out), "--goal-odometry", "3,0"]) == 2
    err = capsys.readouterr().err
    assert "sopta plan --goal-odometry: world 'corridor': FakeWorld cannot move its goal" in err
    assert "Traceback" not in err


def test_greedy_episodes_during_training_change_no_training_number(tmp_path: Path) -> None:
    """evaluation.greedy_every adds greedy episodes between training episodes: the training
    logs are those of the experiment without them, and the curve says when the greedy policy
    first reached the goal."""
    small = [
        "runs=1",
        "episodes=12",
        "agent.explorer.steps=3000",
        "agent.world.max_steps=300",
        "runner.workers=1",
    ]
    plain = run_experiment(load_experiment(PAPER, small), tmp_path / "plain", quiet=True)
    curved = run_experiment(
        load_experiment(PAPER, [*small, "evaluation.greedy_every=4"]),
        tmp_path / "curve",
        quiet=True,
    )
    for condition in ("primitive", "options"):
        assert (
            plain["conditions"][condition]["final_returns"]
            == (curved["conditions"][condition]["final_returns"])
        )
        log = f"conditions/{condition}/run-0/episodes.csv"
        rows = [(tmp_path / d / log).read_text().splitlines() for d in ("plain", "curve")]
        strip = [[",".join(r.split(",")[:6]) for r in rows_] for rows_ in rows]  # no wall_s
        assert strip[0] == strip[1]
        result = json.loads(
            (tmp_path / "curve" / log.replace("episodes.csv", "result.json")).read_text()
        )
        curve = result["greedy_curve"]
        assert curve["every"] == 4 and [p["episodes"] for p in curve["points"]] == [4, 8, 12]
        first = next((p["episodes"] for p in curve["points"] if p["reached_goal"]), None)
        assert curve["first_goal_episode"] == first
        during = curved["conditions"][condition]["greedy_during_training"]
        assert during["every"] == 4 and during["runs_reaching_goal"] == float(first is not None)


# -- goals the robot can know, on the reliable-edge planner --------------------------------------
def test_sopta_plan_to_an_odometry_goal_and_a_scan_goal(trained: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    for flag, value in (("--goal-odometry", "4,0"), ("--goal-scan", "5,5")):
        assert main(["plan", str(trained), flag, value, "--json"]) == 0
        report = json.loads(capsys.readouterr().out)
        assert report["goal_by"] == flag[len("--goal-") :]
        assert report["planner"]["reliable_edges"] and report["planner"]["threshold"] == 0.7
        entry = report["conditions"]["options"]
        for run in entry["runs"]:
            assert run["reached_goal"] == (run["steps"] < 2000 and not run["stuck"])
            assert run["destinations"] and 0 <= run["start_node"] < run["nodes"]
            # a failed prediction is a decision: there are no more of them than decisions,
            # and the planner replanned after each
            assert run["prediction_failures"] <= run["decisions"]
            assert run["replans"] >= run["prediction_failures"]
            assert run["fallback_decisions"] <= run["decisions"]
        pooled = entry["pooled"]
        assert pooled["reached_goal"] == sum(r["reached_goal"] for r in entry["runs"]) / 2
        assert pooled["runs_with_a_plan"] == sum(
            r["expected_steps"] is not None for r in entry["runs"]
        )
    # the odometry goal (4, 0) is (5, 5) in the map: the start is (1, 5) heading along x
    assert main(["plan", str(trained), "--goal-odometry", "4,0"]) == 0
    assert "planning to odometry (4, 0) reached the goal in" in capsys.readouterr().out


def test_sopta_plan_asks_how_the_robot_knows_the_goal(trained: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["plan", str(trained), "--goal", "5,5"]) == 2
    err = capsys.readouterr().err
    assert "--goal-by pose" in err and "--goal-scan" in err
    assert main(["plan", str(trained), "--goal-scan", "5,5", "--goal-odometry", "4,0"]) == 2
    assert "give the goal one way" in capsys.readouterr().err


def test_a_run_saves_its_arrival_memory_and_place_model_and_plan_reads_them(
    tmp_path: Path,
    capsys,  # type: ignore[no-untyped-def]
) -> None:
    """Over places (agent.places) with the motor's noise on: the fitted place model is saved
    with the run, listed in its checksums, read again by sopta plan (over places) and sopta
    inspect."""
    out = tmp_path / "places"
    overrides = [
        "runs=1",
        "episodes=6",
        "agent.explorer.steps=3000",
        "agent.explorer.min_coverage=0.0",
        "agent.places={type: history}",
        "agent.place_exploration_episodes=3",
        "agent.world.max_steps=600",
        "runner.workers=1",
    ]
    config = Path(__file__).resolve().parents[1] / "configs" / "sopta.yaml"
    assert main(["run", str(config), *overrides, "--conditions", "options", "--out", str(out)]) == 0
    capsys.readouterr()
    run_dir = out / "conditions" / "options" / "run-0"
    result = json.loads((run_dir / "result.json").read_text())
    assert {"memory.npz", "places.npz"} <= set(result["files"])
    from sopta._runtime.memory import ArrivalMemory
    from sopta_plugins.history_places import HistoryPlaces

    places = HistoryPlaces.load(run_dir / "places.npz")
    memory = ArrivalMemory.load(run_dir / "memory.npz")
    assert memory.n_states == places.n_places
    assert (
        main(["plan", str(out), "--goal-odometry", "4,0", "--condition", "options", "--json"]) == 0
    )
    run = json.loads(capsys.readouterr().out)["conditions"]["options"]["runs"][0]
    assert run["decisions"] >= 1
    assert main(["inspect", str(out), "--json"]) == 0
    inspected = json.loads(capsys.readouterr().out)["conditions"]["options"]["runs"][0]
    assert inspected["places"]["model"] == "history"
    assert inspected["places"]["n_places"] == places.n_places
    assert inspected["places"]["arrivals"] == memory.arrivals
    # a damaged place model fails the run's checksums: plan does not read it
    (run_dir / "places.npz").write_bytes(b"damaged")
    assert main(["plan", str(out), "--goal-odometry", "4,0", "--condition", "options"]) == 2
