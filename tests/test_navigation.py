"""Navigation over reliable edges: known answers on small hand-made graphs (an unreliable
shortcut against a reliable detour, replanning after a failed edge, demotion and the
fallback), the arrival memory and the nodes it gives, the goals the robot can know, and
snapshot homing in the kit's corridor world."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sopta import OptionContext, SoptaError
from sopta._analysis.goals import odometry_goal, scan_goal
from sopta._analysis.navigation import (
    EdgeTable,
    Homing,
    OdometryNodes,
    ReliableEdgePlanner,
    StateNodes,
    edge_table,
    scan_difference,
)
from sopta._runtime.memory import ArrivalMemory
from sopta.testing import FakeFeatureLearner, FakeWorld


def _table(
    rows: list[tuple[int, int, int, int, int]], n_nodes: int, n_options: int = 2
) -> EdgeTable:
    """rows: (node, option, next node, executions, steps each)."""
    counts = np.zeros((n_nodes, n_options, n_nodes))
    steps = np.zeros((n_nodes, n_options, n_nodes))
    for s, o, t, n, k in rows:
        counts[s, o, t] += n
        steps[s, o, t] = k
    return EdgeTable(counts, steps)


# Start 0, destination 2. The shortcut (0, option 0) reaches 2 in 6 of 10 executions (10 steps)
# and falls into 3 otherwise; the detour goes 0 -option 1-> 1 -option 0-> 2, 20 steps a hop,
# every time.
SHORTCUT = [
    (0, 0, 2, 6, 10),
    (0, 0, 3, 4, 10),
    (0, 1, 1, 10, 20),
    (1, 0, 2, 10, 20),
    (3, 1, 0, 5, 5),
]


def test_an_unreliable_shortcut_loses_to_a_reliable_detour() -> None:
    planner = ReliableEdgePlanner(_table(SHORTCUT, 4), [2], threshold=0.7)
    assert not planner.reliable[0, 0] and planner.reliable[0, 1] and planner.reliable[1, 0]
    assert planner.choose(0) == (1, 1)
    assert planner.path(0) == [(0, 1), (1, 0)]
    assert planner.expected_cost(0) == pytest.approx(40.0)  # two hops of 20 steps, success 1


def test_below_the_threshold_the_shortcut_is_kept_and_costs_steps_over_success() -> None:
    planner = ReliableEdgePlanner(_table(SHORTCUT, 4), [2], threshold=0.5)
    assert planner.reliable[0, 0]
    assert planner.choose(0) == (0, 2)
    assert planner.expected_cost(0) == pytest.approx(10.0 / 0.6)


# 0 -option 0-> 2 holds in 9 of 10 (10 steps); the detour 0 -1-> 1 -0-> 2 costs 40 steps.
FLAKY = [
    (0, 0, 2, 9, 10),
    (0, 0, 3, 1, 10),
    (0, 1, 1, 10, 20),
    (1, 0, 2, 10, 20),
    (3, 1, 0, 5, 5),
]


def test_a_failed_edge_is_demoted_and_the_planner_replans() -> None:
    planner = ReliableEdgePlanner(_table(FLAKY, 4), [2], threshold=0.8, prior_weight=4.0)
    assert planner.choose(0) == (0, 2)
    # the map's 90% counts as 4 tries: one failure when tried leaves 3.6 / 5 = 72% < 80%
    assert planner.observe(0, 0, 3) is False
    assert planner.replans == 1
    assert planner.success[0, 0] == pytest.approx(3.6 / 5.0)
    assert not planner.reliable[0, 0]
    assert planner.choose(0) == (1, 1)
    assert planner.expected_cost(0) == pytest.approx(40.0)


def test_an_edge_that_holds_when_tried_stays_and_needs_no_replanning() -> None:
    planner = ReliableEdgePlanner(_table(FLAKY, 4), [2], threshold=0.8, prior_weight=4.0)
    assert planner.observe(0, 0, 2) is True
    assert planner.replans == 0
    assert planner.success[0, 0] == pytest.approx(4.6 / 5.0)
    assert planner.choose(0) == (0, 2)


def test_without_a_reliable_way_the_fallback_plans_over_every_tried_edge() -> None:
    # only the flaky shortcut leads to 2; at threshold 0.95 no kept edge does
    rows = [(0, 0, 2, 9, 10), (0, 0, 3, 1, 10), (3, 1, 0, 5, 5), (0, 1, 3, 4, 7)]
    planner = ReliableEdgePlanner(_table(rows, 4), [2], threshold=0.95)
    assert not np.isfinite(planner.expected_cost(0))
    option, planned = planner.choose(0)
    assert (option, planned) == (0, -1)  # the expected-cost plan's choice, no prediction


def test_the_initiation_rules_choose_among_what_is_offered() -> None:
    planner = ReliableEdgePlanner(_table(SHORTCUT, 4), [2], threshold=0.5)
    offered = np.array([False, True])
    assert planner.choose(0, offered) == (1, 1)


def test_at_a_destinations_look_alike_it_plans_to_the_others_or_leaves() -> None:
    # 2 and 4 are destinations; the robot is at 2 but not at the goal's one
    rows = [(2, 0, 1, 10, 5), (1, 0, 4, 10, 5), (2, 1, 3, 10, 5), (3, 0, 2, 10, 5)]
    planner = ReliableEdgePlanner(_table(rows, 5), [2, 4], threshold=0.7)
    assert planner.choose(2, not_here=True) == (0, 1)
    alone = ReliableEdgePlanner(_table(rows, 5), [2], threshold=0.7)
    option, planned = alone.choose(2, not_here=True)
    assert option in (0, 1) and planned == -1  # leave by a reliable edge to another node


def test_bad_settings_are_refused() -> None:
    with pytest.raises(SoptaError, match="threshold"):
        ReliableEdgePlanner(_table(SHORTCUT, 4), [2], threshold=0.0)
    with pytest.raises(SoptaError, match="destinations"):
        ReliableEdgePlanner(_table(SHORTCUT, 4), [7])


# -- the arrival memory -------------------------------------------------------------------------
def _memory() -> ArrivalMemory:
    """Two episodes over states 0..2 of 3; state 1 is reached at two places 4 m apart."""
    memory = ArrivalMemory(3, 2, scans_per_state=4, seed=1)
    scan = np.ones(4)
    for far in (0.0, 4.0):
        memory.start(0, np.zeros(3), 0 * scan)
        memory.arrive(0, 0, 1, 10, np.array([far + 1.0, 0.2, 0.0]), 1 * scan + far)
        memory.arrive(1, 1, 2, 5, np.array([far + 1.5, 1.2, 0.0]), 2 * scan + far)
        memory.arrive(2, 0, 2, 7, np.array([far + 1.5, 3.2, 0.0]), 3 * scan, at_goal=far > 0)
    return memory


def test_the_memory_round_trips_and_refuses_a_foreign_file(tmp_path: Path) -> None:
    memory = _memory()
    memory.save(tmp_path / "memory.npz")
    again = ArrivalMemory.load(tmp_path / "memory.npz")
    for a, b in zip(memory.table(), again.table(), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(memory.scans(1), again.scans(1))
    np.testing.assert_array_equal(memory.scan_odometry(1), again.scan_odometry(1))
    (tmp_path / "bad.npz").write_bytes(b"not a state file")
    with pytest.raises(SoptaError, match=r"bad\.npz"):
        ArrivalMemory.load(tmp_path / "bad.npz")


def test_the_memory_keeps_at_most_its_sample_of_scans_per_state() -> None:
    memory = ArrivalMemory(2, 1, scans_per_state=3, seed=0)
    memory.start(0, np.zeros(3), np.zeros(2))
    for k in range(50):
        memory.arrive(0, 0, 1, 1, np.zeros(3), np.full(2, float(k)))
    kept = memory.scans(1)
    assert kept.shape == (3, 2) and len(set(kept[:, 0].tolist())) == 3


def test_nodes_split_a_state_by_where_its_odometry_was() -> None:
    memory = _memory()
    assert StateNodes(memory).n_nodes == 4
    nodes = OdometryNodes(memory, cell=1.0)
    # state 0 at the start twice (one node), state 1 at two places, state 2 at three (the
    # second episode's last option ended at the goal instead), then GOAL
    assert nodes.n_nodes == 7 and nodes.goal_node == 6
    assert sorted(nodes.state.tolist()) == [0, 1, 1, 2, 2, 2]
    near, far = nodes.locate(1, np.array([1.2, 0.5, 0])), nodes.locate(1, np.array([5.1, 0.3, 0]))
    assert near != far and {near, far} == set(np.flatnonzero(nodes.state == 1).tolist())
    # a cell where the state was never reached: its nearest node of that state
    assert nodes.locate(1, np.array([4.6, 0.0, 0])) == far
    table = edge_table(memory, nodes)
    assert table.counts.sum() == 6  # every arrival after an episode's first
    goal_edges = table.counts[:, :, nodes.goal_node]
    assert goal_edges.sum() == 1 and table.steps[:, :, nodes.goal_node].max() == 7


def test_an_odometry_goal_is_the_node_whose_arrivals_lie_there() -> None:
    memory = _memory()
    nodes = OdometryNodes(memory, cell=1.0)
    goal = odometry_goal(memory, nodes, np.array([5.5, 3.2]), radius=0.5)
    assert goal.destinations == (nodes.goal_node,)
    goal = odometry_goal(memory, nodes, np.array([5.0, 0.0]), radius=0.5)
    assert goal.destinations == (nodes.locate(1, np.array([5.0, 0.2, 0.0])),)
    # on the state level the same goal is state 1, half of whose arrivals lie there
    assert odometry_goal(memory, StateNodes(memory), np.array([5.0, 0.0]), 0.5).destinations == (1,)


def test_a_scan_goal_is_the_node_of_the_recorded_view_that_matches_it_best() -> None:
    memory = _memory()
    nodes = OdometryNodes(memory, cell=1.0)
    goal = scan_goal(memory, nodes, np.full((1, 4), 6.0))  # 2 + 4: state 2's view, far away
    assert goal.detail["matched_state"] == 2
    assert goal.destinations == (nodes.locate(2, np.array([5.5, 1.2, 0.0])),)
    with pytest.raises(SoptaError, match="beams"):
        scan_goal(memory, nodes, np.ones((1, 5)))


# -- homing ------------------------------------------------------------------------------------
def _corridor(x: float, goal: int = 100) -> OptionContext:
    """An episode of the kit's corridor world from ``x`` (its goal at ``goal``)."""
    world = FakeWorld(length=10, goal=goal, max_steps=500)
    world.reset(np.random.default_rng(0))
    observation = world.place(np.array([x, 0.0, 0.0]))
    return OptionContext(world, FakeFeatureLearner(np.eye(world.sensor.size)), 1.0, observation)


def _snapshot(x: float) -> np.ndarray:
    return FakeWorld(length=10).sensor.sense(np.array([x, 0.0, 0.0]))[None, :]


def test_snapshot_homing_descends_the_scan_difference_to_where_the_snapshot_was_taken() -> None:
    ctx = _corridor(6.0)
    taken = Homing(scan_difference(_snapshot(5.0)), [1, 0, 3, 2], max_steps=100).run(ctx)
    assert ctx.true_pose[0] == 5.0 and not ctx.done
    # ahead (worse) and back to 6; back to 5 (better); back again (worse) and ahead to 5; the
    # two turns change no view and are undone: 2 + 1 + 2 + 2 + 2
    assert taken == 9


def test_homing_stops_when_the_world_says_the_goal_is_reached() -> None:
    ctx = _corridor(4.0, goal=6)
    taken = Homing(scan_difference(_snapshot(6.0)), [1, 0, 3, 2]).run(ctx)
    assert ctx.terminated and ctx.true_pose[0] == 6.0 and taken == 2
