"""The SSH anchor (issue 23, item 3; docs/places.md, "The SSH anchor"): the midline law and the
topology-change detector on hand-placed poses in the real T-maze, the options between its
distinctive places, the places themselves, the scan kernel against its reference, the
conformance kit, and a small real run through the runner."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

import sopta
from sopta import OptionContext
from sopta.testing import (
    FakeFeatureLearner,
    check_control_law,
    check_place_model,
)
from sopta_plugins.laser_maze import LaserMazeConfig, LaserMazeWorld
from sopta_plugins.ssh_anchor import (
    FIELDS,
    MidlineFollowing,
    PathFollowing,
    ScanGeometry,
    TopologyChange,
    TopologyPlaces,
    summarise_reference,
)
from sopta_plugins.ssh_anchor._laws import Primitives

AHEAD, BACK, LEFT, RIGHT = 0, 1, 2, 3
ROOT = Path(__file__).resolve().parents[1]


def tmaze() -> LaserMazeWorld:
    return LaserMazeWorld(LaserMazeConfig(map="tmaze"))


def features_for(world: LaserMazeWorld) -> FakeFeatureLearner:
    return FakeFeatureLearner(
        np.random.default_rng(0).uniform(1.0, 8.0, (4, world.observation_size))
    )


def geometry(world: LaserMazeWorld) -> ScanGeometry:
    return ScanGeometry(world.sensor.angles, world.observation_size, world.sensor.max_value)


def at(world: LaserMazeWorld, x: float, y: float, heading_deg: float) -> OptionContext:
    """An option context with the robot placed at a hand-chosen pose (the test's privilege)."""
    pose = np.array([x, y, math.radians(heading_deg)])
    observation = world.reset(np.random.default_rng(0), pose=pose)
    ctx = OptionContext(world, features_for(world), 1.0, observation)
    ctx.begin_option()
    return ctx


# -- the midline law ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("y", "heading_deg"), [(4.65, 0.0), (5.35, 0.0), (5.0, 18.0), (5.0, -9.0), (4.7, 9.0)]
)
def test_in_a_corridor_the_midline_law_brings_the_robot_to_the_centre_and_keeps_it_there(
    y: float, heading_deg: float
) -> None:
    world = tmaze()
    ctx = at(world, 0.6, y, heading_deg)
    g, keys = geometry(world), Primitives(world.action_names)
    law = MidlineFollowing(gain_deg_per_m=90.0, max_deg=18.0, turn_deg=9.0)
    lateral = []
    for _ in range(110):  # x 0.6 -> about 3.2: before the opening of the junction
        summary = g.summary(ctx.observation, math.inf)
        ctx.step(law.command(summary, 2.0, keys))
        lateral.append(abs(world.pose[1] - 5.0))
    assert not ctx.collisions
    assert max(lateral) <= abs(y - 5.0) + 0.05  # never further from the midline than it began
    assert lateral[-1] < 0.1  # centred
    assert abs(math.degrees(world.pose[2])) <= 9.0  # and along the corridor


def test_on_the_midline_along_the_corridor_the_law_only_drives_ahead() -> None:
    world = tmaze()
    ctx = at(world, 1.0, 5.0, 0.0)
    g, keys = geometry(world), Primitives(world.action_names)
    law = MidlineFollowing(90.0, 18.0, 9.0)
    commands = {law.command(g.summary(ctx.observation, math.inf), 2.0, keys)}
    for _ in range(80):
        ctx.step(AHEAD)
        commands.add(law.command(g.summary(ctx.observation, math.inf), 2.0, keys))
    assert commands == {AHEAD}


# -- the topology-change detector --------------------------------------------------------------
@pytest.mark.parametrize(
    ("pose", "expected", "sides"),
    [
        ((2.0, 5.0, 0.0), TopologyChange.NONE, (False, False)),  # the top corridor, going east
        ((3.9, 5.0, 0.0), TopologyChange.NONE, (False, False)),  # just before the junction
        ((4.1, 5.0, 0.0), TopologyChange.OPENING, (False, True)),  # the centre corridor: right
        ((5.9, 5.0, 180.0), TopologyChange.OPENING, (True, False)),  # from the east: left
        ((5.0, 4.1, 90.0), TopologyChange.OPENING, (True, True)),  # from the south: both
        ((5.0, 2.0, -90.0), TopologyChange.NONE, (False, False)),  # down the centre corridor
        ((9.0, 5.0, 0.0), TopologyChange.END, (False, False)),  # the east dead end
        ((1.0, 5.0, 180.0), TopologyChange.END, (False, False)),  # the west dead end
    ],
)
def test_the_detector_fires_where_the_local_topology_changes_and_only_there(
    pose: tuple[float, float, float], expected: int, sides: tuple[bool, bool]
) -> None:
    world = tmaze()
    scan = world.place(np.array([pose[0], pose[1], math.radians(pose[2])]))
    summary = geometry(world).summary(scan, math.inf)
    detector = TopologyChange(open_factor=2.0)
    assert detector.detect(summary, 1.0) == expected
    assert detector.opened(summary, 1.0) == sides


# -- the options between distinctive places ----------------------------------------------------
def test_follow_the_path_ahead_from_the_start_ends_at_the_centre_of_the_junction() -> None:
    world = tmaze()
    ctx = at(world, 1.0, 5.0, 0.0)
    PathFollowing().run(ctx, AHEAD)
    x, y, theta = world.pose
    assert abs(x - 5.0) <= 0.05 and abs(y - 5.0) <= 0.05 and abs(theta) < 1e-9
    assert ctx.peeks == 0 and not ctx.done


@pytest.mark.parametrize(
    ("start", "action", "end"),
    [
        ((5.0, 5.0, 0.0), AHEAD, (9.0, 5.0, 0.0)),  # junction -> east dead end
        ((5.0, 5.0, 0.0), BACK, (1.0, 5.0, 180.0)),  # junction -> west dead end, turned round
        ((9.0, 5.0, 0.0), BACK, (5.0, 5.0, 180.0)),  # east dead end -> junction
        ((1.2, 4.8, 9.0), AHEAD, (5.0, 5.0, 0.0)),  # off the midline: still the junction
    ],
)
def test_each_option_ends_at_the_next_distinctive_place(
    start: tuple[float, float, float], action: int, end: tuple[float, float, float]
) -> None:
    world = tmaze()
    ctx = at(world, start[0], start[1], start[2])
    PathFollowing().run(ctx, action)
    x, y, theta = world.pose
    assert math.hypot(x - end[0], y - end[1]) <= 0.1
    turn = (math.degrees(theta) - end[2] + 180.0) % 360.0 - 180.0
    assert abs(turn) <= 9.0


def test_turning_right_at_the_junction_reaches_the_goal() -> None:
    world = tmaze()
    ctx = at(world, 1.0, 5.0, 0.0)
    law = PathFollowing()
    law.run(ctx, AHEAD)
    ctx.begin_option()
    law.run(ctx, RIGHT)
    assert ctx.terminated


@pytest.mark.parametrize(("pose", "action"), [((5.0, 5.0, 0.0), LEFT), ((9.0, 5.0, 0.0), AHEAD)])
def test_where_no_path_leaves_the_option_looks_and_ends_where_it_started(
    pose: tuple[float, float, float], action: int
) -> None:
    world = tmaze()
    ctx = at(world, pose[0], pose[1], pose[2])
    before = world.pose
    PathFollowing().run(ctx, action)
    assert ctx.steps >= 1 and np.allclose(world.pose, before, atol=1e-9)


# -- the places --------------------------------------------------------------------------------
def test_the_junction_seen_from_each_arm_is_a_place_of_its_own_and_the_dead_ends_look_alike() -> (
    None
):
    world = tmaze()
    model = TopologyPlaces(4, 4, world.observation_size, use_odometry=False)

    def signature(x: float, y: float, heading_deg: float) -> int:
        return model.signature(world.place(np.array([x, y, math.radians(heading_deg)])))

    from_west, from_east, from_south = signature(5, 5, 0), signature(5, 5, 180), signature(5, 5, 90)
    assert len({from_west, from_east, from_south}) == 3
    assert from_west == 0b011 and from_east == 0b110 and from_south == 0b101  # left ahead right
    assert signature(9, 5, 0) == signature(1, 5, 180) == 0  # the two dead ends: aliased
    assert signature(1, 5, 0) == 0b010  # the start, facing along the corridor


def test_odometry_tells_the_same_looking_dead_ends_apart() -> None:
    world = tmaze()
    scan_east, scan_west = (
        world.place(np.array([9.0, 5.0, 0.0])),
        world.place(np.array([1.0, 5.0, math.pi])),
    )
    alone = TopologyPlaces(4, 4, world.observation_size, use_odometry=False)
    assert alone.locate(scan_east, None) == alone.locate(scan_west, None)
    # odometry in the frame of the start (1, 5, east): the east end is 8 m ahead, facing the
    # same way; the west end is where the robot started, turned round
    model = TopologyPlaces(4, 4, world.observation_size)
    east = model.locate(scan_east, np.array([8.0, 0.0, 0.0]))
    west = model.locate(scan_west, np.array([0.0, 0.0, math.pi]))
    assert east != west
    assert model.locate(scan_east, np.array([8.1, -0.05, 0.05])) == east  # drift: the same place


# -- the scan kernel, the kit ------------------------------------------------------------------
def test_the_scan_kernel_agrees_with_its_numpy_reference() -> None:
    world = tmaze()
    g = geometry(world)
    rng = np.random.default_rng(3)
    for _ in range(200):
        scan = world.place(world.sample_free_pose(rng))
        for threshold in (2.0, math.inf):
            fast = g.summary(scan, threshold, 0.05)
            slow = summarise_reference(scan, g, threshold, 0.05)
            assert np.allclose(fast, slow, equal_nan=True, atol=1e-9), dict(
                zip(FIELDS, fast - slow, strict=True)
            )


def laser_maze_with_features(max_steps: int) -> tuple[sopta.World, sopta.FeatureLearner]:
    world = LaserMazeWorld(LaserMazeConfig(map="tmaze", max_steps=max_steps))
    return world, features_for(world)


def test_the_law_conforms_in_the_laser_world_and_on_the_kits_corridor() -> None:
    check_control_law("ssh_path", world=laser_maze_with_features)
    check_control_law("ssh_path")


def test_the_place_model_conforms() -> None:
    check_place_model("ssh_places")


def test_the_place_model_refuses_a_scan_of_the_wrong_length() -> None:
    model = TopologyPlaces(4, 4, 180)
    with pytest.raises(sopta.SoptaError, match="180 finite ranges"):
        model.reset(0, np.ones(10))


# -- a small real run --------------------------------------------------------------------------
@pytest.mark.filterwarnings("ignore:random_walk. exploration covered")
@pytest.mark.filterwarnings("ignore:features of anchor. the feature learner grew")
def test_the_anchor_learns_the_t_maze_through_the_runner(tmp_path: Path) -> None:
    from sopta._config.models import load_experiment
    from sopta._experiment.driver import run_experiment

    overrides = [
        "runs=1",
        "episodes=30",
        "evaluation.final_window=10",
        "runner.workers=1",
        "agent.explorer.steps=600",
        "agent.place_exploration_episodes=1",
    ]
    experiment = load_experiment(ROOT / "configs/ablations/ssh_anchor.yaml", overrides)
    out = tmp_path / "out"
    run_experiment(experiment, out, quiet=True)
    result = json.loads((out / "conditions/anchor/run-0/result.json").read_text())
    quality = result["place_quality"]
    # with the motor noise of configs/sopta.yaml on: issue 23's place-quality targets
    assert experiment.conditions["anchor"].world.motion_noise.translation > 0
    assert quality["position_spread_m"] <= 0.5 and quality["heading_spread_deg"] <= 20.0
    assert quality["top_next_share"] >= 0.9
    greedy = result["greedy"]
    assert greedy["reached_goal"] and greedy["decisions"] <= 4
    with (out / "conditions/anchor/run-0/episodes.csv").open() as log:
        rows = list(csv.DictReader(log))
    assert len(rows) == 30 and all(int(row["peeks"]) == 0 for row in rows)


def test_the_odometry_is_re_anchored_at_each_place_it_recognises() -> None:
    world = tmaze()
    start, junction, east_end = (
        world.place(np.array(pose)) for pose in ([1.0, 5.0, 0.0], [5.0, 5.0, 0.0], [9.0, 5.0, 0.0])
    )
    model = TopologyPlaces(4, 4, world.observation_size)
    first = model.reset(0, start, np.zeros(3))
    at_junction = model.step(AHEAD, 0, junction, np.array([4.0, 0.0, 0.0]))
    at_end = model.step(AHEAD, 0, east_end, np.array([8.0, 0.0, 0.0]))
    assert len({first, at_junction, at_end}) == 3
    # a later episode whose dead reckoning drifted 0.3 m and 0.3 rad on the way to the junction:
    # read from the start it would put the east end 1.4 m from where it was, a new place
    assert model.reset(0, start, np.zeros(3)) == first
    assert model.step(AHEAD, 0, junction, np.array([4.3, 0.2, 0.3])) == at_junction
    drifted = np.array([4.3 + 4 * math.cos(0.3), 0.2 + 4 * math.sin(0.3), 0.3])
    assert np.hypot(*(drifted[:2] - [8.0, 0.0])) > model.separation_m
    assert model.step(AHEAD, 0, east_end, drifted) == at_end


@pytest.mark.parametrize("heading_deg", [-27.0, -18.0, -9.0, 0.0, 9.0, 18.0, 27.0])
def test_the_free_distance_ahead_is_read_along_the_corridor_however_the_robot_is_turned(
    heading_deg: float,
) -> None:
    world = tmaze()
    g = geometry(world)
    # in the top corridor, its side walls: their tilt is the robot's heading, and the way
    # ahead stays open (the beams about the corridor's axis, not the heading, measure it)
    summary = g.summary(world.place(np.array([2.0, 5.0, math.radians(heading_deg)])), math.inf)
    assert math.degrees(summary[FIELDS.index("tilt_left")]) == pytest.approx(heading_deg, abs=0.5)
    assert summary[FIELDS.index("front")] > 2.0
    # 1 m before the east dead end, the wall across the corridor reads 1 m whatever the turn
    summary = g.summary(world.place(np.array([9.0, 5.0, math.radians(heading_deg)])), math.inf)
    assert summary[FIELDS.index("front")] == pytest.approx(1.0, abs=0.01)


@pytest.mark.parametrize("accelerate", [True, False])
def test_a_wall_across_the_heading_gives_no_tilt(accelerate: bool) -> None:
    # a scan whose left side sees only a straight wall nearly across the heading, x = 1 + 0.2 y
    # (the far side of a branch): a straight line, but not a wall along the corridor
    world = tmaze()
    g = geometry(world)
    b = g.bearings
    ranges = np.full(len(b), 1.0)
    left = b > 0
    ranges[left] = np.minimum(1.0 / (np.cos(b[left]) - 0.2 * np.sin(b[left])), 8.0)
    ranges[left & (ranges < 0)] = 8.0
    summary = g.summary(ranges, math.inf, accelerate=accelerate)
    assert math.isnan(summary[FIELDS.index("tilt_left")])
