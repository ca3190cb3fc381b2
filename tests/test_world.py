"""The laser_maze world: maps, Table 1 motion, collisions, the paper's task (Eq. 1), lookahead."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

import sopta
from sopta_plugins.laser_maze import LaserMazeConfig, LaserMazeWorld, builtin_maps, load_map
from sopta_plugins.laser_maze.maps import BUILTIN_MAP_DIR

REPO = Path(__file__).resolve().parents[1]


def _world(**kwargs) -> LaserMazeWorld:
    return LaserMazeWorld(LaserMazeConfig(**kwargs))


# -- maps ------------------------------------------------------------------------------------
def test_builtin_maps_are_valid_and_shipped_in_the_package():
    assert {"tmaze", "plusmaze", "office"} <= set(builtin_maps())
    for name in builtin_maps():
        world = LaserMazeWorld(LaserMazeConfig(map=name))
        assert world.geometry.free.is_valid and world.geometry.n_segments >= 8
        assert world.sim.is_free(*world.start_pose[:2].tolist())
    assert (BUILTIN_MAP_DIR / "tmaze.yaml").is_file()


def test_configs_maps_links_to_the_packaged_maps():
    link = REPO / "configs" / "maps"
    assert link.is_symlink() and not Path(link.readlink()).is_absolute()
    assert (link / "tmaze.yaml").read_bytes() == (BUILTIN_MAP_DIR / "tmaze.yaml").read_bytes()


def test_tmaze_is_the_papers_geometry():
    world = _world()
    g = world.geometry
    assert g.bounds == (0.0, 0.0, 10.0, 6.0)
    assert g.n_segments == 8 and g.area == pytest.approx(10 * 2 + 2 * 4)
    np.testing.assert_array_equal(world.start_pose, [1.0, 5.0, 0.0])  # upper left, heading east
    np.testing.assert_array_equal(world.goal, [5.0, 0.5])  # 0.5 m from the end of the stem


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


SQUARE = "boundary: [[0, 0], [4, 0], [4, 4], [0, 4]]\nstart: {x: 1, y: 1}\ngoal: {x: 3, y: 3}\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "boundary: [[0, 0], [4, 4], [4, 0], [0, 4]]\nstart: {x: 1, y: 1}\n",
            "boundary is not a valid polygon: Self-intersection",
        ),
        (
            SQUARE + "obstacles: [[[1, 1], [2, 1]]]\n",
            "obstacle 0 needs at least 3 distinct vertices",
        ),
        (
            SQUARE + "obstacles: [[[2, 2], [2.5, 2], [2.5, 2.5]],"
            " [[1.5, 1.5], [2, 2.5], [2, 1.5], [1.5, 2.5]]]\n",
            "obstacle 1 is not a valid polygon: Self-intersection",
        ),
        (
            SQUARE + "obstacles: [[[10, 10], [11, 10], [11, 11]]]\n",
            "obstacle 0 lies entirely outside the boundary",
        ),
        (
            "boundary: [[0, 0], [4, 0], [4, 4], [0, 4]]\n"
            "start: {x: 0.1, y: 1}\ngoal: {x: 3, y: 3}\n",
            "start (0.1, 1) is 0.100 m from a wall",
        ),
        (
            "boundary: [[0, 0], [4, 0], [4, 4], [0, 4]]\nstart: {x: 1, y: 1}\ngoal: {x: 5, y: 3}\n",
            "goal (5, 3) is outside the free space",
        ),
        (
            "boundary: [[0, 0], [4, 0], [4, 4], [0, 4]]\nstart: {x: 1, y: 1}\n",
            "the map gives no goal",
        ),
        ("boundary: [[0, 0], [4, 0]]\n", "boundary needs at least 3 distinct vertices"),
        ("bondary: []\n", "bondary: Extra inputs are not permitted"),
        ("- 1\n- 2\n", "a map file must be a YAML mapping"),
        ("wkt: 'LINESTRING (0 0, 1 1)'\n", "must be a POLYGON or MULTIPOLYGON"),
        (
            "boundary: [[0, 0], [4, 0], [4, 4], [0, 4]]\n"
            "obstacles: [[[1.9, -1], [2.1, -1], [2.1, 5], [1.9, 5]]]\n"
            "start: {x: 1, y: 1}\ngoal: {x: 3, y: 3}\n",
            "separate parts of the map",
        ),
    ],
)
def test_invalid_maps_say_which_file_polygon_and_why(tmp_path, text, message):
    path = _write(tmp_path, "bad.yaml", text)
    with pytest.raises(sopta.SoptaError) as info:
        LaserMazeWorld(LaserMazeConfig(map=str(path)))
    assert message in str(info.value)
    assert str(path) in str(info.value)


def test_unknown_map_lists_the_builtins():
    with pytest.raises(sopta.SoptaError, match=r"neither a built-in map \(.*tmaze.*\) nor a file"):
        _world(map="no_such_map")


def test_map_paths_resolve_against_the_config_dir_and_obstacles_may_touch_walls(tmp_path):
    (tmp_path / "maps").mkdir()
    text = (
        "boundary: [[0, 0], [6, 0], [6, 4], [0, 4]]\n"
        "obstacles: [[[3, 0], [3.2, 0], [3.2, 3], [3, 3]],"
        " [[1, 2.5], [1.5, 2.5], [1.5, 3], [1, 3]]]\n"
        "start: {x: 1, y: 1, heading_deg: 90}\ngoal: {x: 5, y: 1}\n"
    )
    _write(tmp_path / "maps", "wall.yaml", text)
    world = sopta.get_registry().build(
        "world", LaserMazeConfig(map="maps/wall.yaml"), sopta.BuildContext(config_dir=tmp_path)
    )
    assert isinstance(world, LaserMazeWorld)
    assert world.start_pose[2] == pytest.approx(math.pi / 2)
    assert world.geometry.free.geom_type == "Polygon"  # the wall from y = 0 joined the boundary
    assert world.geometry.n_segments == 8 + 4


def test_wkt_maps_take_start_and_goal_from_the_config(tmp_path):
    path = _write(
        tmp_path, "room.wkt", "POLYGON ((0 0, 5 0, 5 3, 0 3, 0 0), (2 1, 3 1, 3 2, 2 2, 2 1))"
    )
    with pytest.raises(sopta.SoptaError, match="gives no start"):
        _world(map=str(path))
    world = _world(map=str(path), start={"x": 1, "y": 1.5}, goal={"x": 4, "y": 1.5})
    assert world.geometry.n_segments == 8
    np.testing.assert_array_equal(world.goal, [4.0, 1.5])


def test_config_refuses_bad_values():
    for bad in (
        {"robot_radius": 0},
        {"max_steps": 0},
        {"goal_radius": -1},
        {"collision_penalty": 1.0},
        {"laser": {"beams": 0}},
        {"laser": {"fov_deg": 400}},
        {"laser": {"noise_std": -0.1}},
        {"angular_speed_deg": 2000},
        {"pruning": "kd"},
        {"colour": "red"},
    ):
        with pytest.raises(ValidationError):
            LaserMazeConfig(**bad)
    config = LaserMazeConfig()
    assert config.laser.beams == 180 and config.laser.max_range == 8.0 and config.max_steps == 2000
    for name, field in LaserMazeConfig.model_fields.items():
        assert field.description, name


# -- motion and collisions -------------------------------------------------------------------
def test_primitives_are_table_1():
    world = _world()
    world.reset(np.random.default_rng(0))
    assert world.action_names == ("ahead", "back", "left", "right") and world.n_actions == 4
    assert world.observation_size == 180
    x, y, _ = world.pose
    world.step(0)
    np.testing.assert_allclose(world.pose, [x + 0.025, y, 0.0], atol=1e-15)
    world.step(1)
    np.testing.assert_allclose(world.pose, [x, y, 0.0], atol=1e-15)
    world.step(2)
    assert world.pose[2] == pytest.approx(math.radians(9))
    world.step(3)
    world.step(3)
    assert world.pose[2] == pytest.approx(-math.radians(9))
    for _ in range(20):
        world.step(2)  # headings wrap into (-pi, pi]
    assert -math.pi < world.pose[2] <= math.pi
    with pytest.raises(sopta.SoptaError, match=r"action must be 0\.\.3"):
        world.step(4)
    with pytest.raises(sopta.SoptaError, match=r"action must be 0\.\.3"):
        world.step(-1)


def test_a_colliding_move_is_undone_and_costs_five():
    world = _world()
    world.reset(np.random.default_rng(0), pose=np.array([1.0, 5.01, math.pi / 2]))  # facing north
    rewards = []
    for _ in range(40):  # 31 steps reach y = 5.785; the 32nd would end 0.19 m from the wall
        result = world.step(0)
        rewards.append(result.reward)
        if result.collided:
            break
    assert result.collided and result.reward == -5.0
    assert rewards[:-1] == [0.0] * (len(rewards) - 1) and len(rewards) == 32
    assert world.pose[1] == pytest.approx(5.785, abs=1e-9)
    before = world.pose
    assert world.step(0).collided and np.array_equal(world.pose, before)
    _, collided = world.move(0)
    assert collided and np.array_equal(world.pose, before)
    assert not world.step(1).collided  # backing away is fine


# -- the task --------------------------------------------------------------------------------
def _manhattan_mm(a, b) -> float:
    return 1000.0 * (abs(a[0] - b[0]) + abs(a[1] - b[1]))


def test_truncation_gives_equation_1_on_the_last_step():
    world = _world(max_steps=50)
    world.reset(np.random.default_rng(0))
    d0 = _manhattan_mm(world.pose, world.goal)
    assert d0 == 8500.0
    for i in range(50):
        result = world.step(0)
        if i < 49:
            assert result.reward == 0.0 and not result.done
    assert result.truncated and not result.terminated
    df = _manhattan_mm(world.pose, world.goal)
    assert df == pytest.approx(8500.0 - 50 * 25.0)
    assert result.reward == pytest.approx(0.1 * (d0 - df))  # = 125
    with pytest.raises(sopta.SoptaError, match="episode is over"):
        world.step(0)


def test_reaching_the_goal_terminates_with_equation_1():
    world = _world()
    world.reset(
        np.random.default_rng(0), pose=np.array([5.0, 1.1, -math.pi / 2])
    )  # facing the goal
    d0 = _manhattan_mm(world.pose, world.goal)
    steps = 0
    while True:
        result = world.step(0)
        steps += 1
        if result.done:
            break
    assert result.terminated and not result.truncated
    assert math.dist(world.pose[:2], world.goal) <= 0.5
    assert steps == 5  # 1.1 - 5 * 0.025 = 0.975 is the first y within 0.5 m of (5, 0.5)
    assert result.reward == pytest.approx(0.1 * (d0 - _manhattan_mm(world.pose, world.goal)))


def test_a_moved_goal_is_what_the_task_ends_at_and_pays_for():
    world = _world()
    assert np.array_equal(world.goal_region()[0], [5.0, 0.5]) and world.goal_region()[1] == 0.5
    world.move_goal(np.array([9.5, 5.0]))  # the end of the right arm
    centre, radius = world.goal_region()
    assert np.array_equal(centre, [9.5, 5.0]) and radius == 0.5
    world.reset(np.random.default_rng(0), pose=np.array([5.0, 1.1, -math.pi / 2]))
    assert not any(world.step(0).done for _ in range(5))  # the old goal ends nothing now
    world.reset(np.random.default_rng(0), pose=np.array([8.8, 5.0, 0.0]))  # facing the new one
    d0 = _manhattan_mm(world.pose, centre)
    while not (result := world.step(0)).done:
        pass
    assert result.terminated and math.dist(world.pose[:2], centre) <= 0.5
    assert result.reward == pytest.approx(0.1 * (d0 - _manhattan_mm(world.pose, centre)))


@pytest.mark.parametrize(
    ("goal", "message"),
    [
        ([1.0, 1.0], "the goal \\(1, 1\\)"),
        ([np.nan, 5.0], "a goal is a finite point"),
        ([9.5, 5.0, 0.0], "a goal is a finite point"),
    ],
)
def test_a_goal_the_robot_cannot_reach_is_refused(goal, message):
    world = _world()
    with pytest.raises(sopta.SoptaError, match=message):
        world.move_goal(np.array(goal))
    assert np.array_equal(world.goal_region()[0], [5.0, 0.5])


def test_a_collision_on_the_last_step_adds_to_equation_1():
    world = _world(max_steps=3)
    world.reset(np.random.default_rng(0), pose=np.array([1.0, 5.8, math.pi / 2]))
    d0 = _manhattan_mm(world.pose, world.goal)
    rewards = [world.step(0).reward for _ in range(3)]
    assert rewards[:2] == [-5.0, -5.0]
    assert rewards[2] == pytest.approx(-5.0 + 0.1 * (d0 - d0))


def test_random_starts_are_free_away_from_the_goal_and_seeded():
    world = _world(random_start=True)
    starts = [world.reset(np.random.default_rng(s)) is not None and world.pose for s in range(30)]
    for pose in starts:
        assert world.sim.is_free(pose[0], pose[1])
        assert math.dist(pose[:2], world.goal) > 0.5
    assert len({tuple(p) for p in starts}) == 30
    again = _world(random_start=True)
    again.reset(np.random.default_rng(3))
    np.testing.assert_array_equal(again.pose, starts[3])
    plain = _world()
    plain.reset(np.random.default_rng(0), random_start=True)
    assert not np.array_equal(plain.pose, plain.start_pose)


# -- lookahead and determinism ---------------------------------------------------------------
@pytest.mark.parametrize("noise", [0.0, 0.02])
def test_peek_is_the_next_observation_and_changes_nothing(noise):
    world = _world(laser={"noise_std": noise})
    world.reset(np.random.default_rng(0), pose=np.array([2.0, 5.0, 0.3]))
    twin = _world(laser={"noise_std": noise})
    twin.reset(np.random.default_rng(0), pose=np.array([2.0, 5.0, 0.3]))
    for action in [0, 2, 1, 3, 0, 0, 2]:
        before = world.pose
        peeks = [world.peek(a) for a in range(4)]
        assert np.array_equal(world.pose, before) and world.episode_steps == twin.episode_steps
        result = world.step(action)
        assert np.array_equal(
            result.observation, twin.step(action).observation
        )  # peeks drew no noise
        if noise == 0.0:
            np.testing.assert_array_equal(peeks[action], result.observation)


def test_observations_are_fresh_arrays():
    world = _world()
    world.reset(np.random.default_rng(0))
    a = world.step(2).observation
    b = world.observe()
    c = world.peek(0)
    assert a is not b and a is not c
    a[:] = -1
    assert np.all(world.observe() >= 0)


def test_same_seed_same_numbers_and_numpy_matches_numba():
    def run(accelerate: bool, seed: int):
        world = _world(
            random_start=True, laser={"noise_std": 0.01}, accelerate=accelerate, max_steps=300
        )
        rng = np.random.default_rng(seed)
        world.reset(rng)
        trace = []
        for action in np.random.default_rng(seed + 1).integers(0, 4, 300).tolist():
            result = world.step(action)
            trace.append((world.pose, result.observation, result.reward, result.collided))
            if result.done:
                break
        return trace

    first, second, reference = run(True, 4), run(True, 4), run(False, 4)
    assert len(first) == len(second) == len(reference)
    for a, b, c in zip(first, second, reference, strict=True):
        for x, y, z in zip(a, b, c, strict=True):
            np.testing.assert_array_equal(x, y)
            np.testing.assert_array_equal(x, z)
    other = run(True, 5)
    assert not np.array_equal(first[0][0], other[0][0])


# -- placement, sampling, coverage, pictures -------------------------------------------------
def test_place_and_sample_free_pose():
    world = _world()
    rng = np.random.default_rng(2)
    for _ in range(50):
        pose = world.sample_free_pose(rng)
        assert world.sim.is_free(pose[0], pose[1]) and -math.pi <= pose[2] <= math.pi
    obs = world.place(np.array([5.0, 2.0, 4.0]))
    assert obs.shape == (180,) and world.pose[2] == pytest.approx(4.0 - 2 * math.pi)
    for bad in ([1.0, 4.1, 0.0], [2.0, 2.0, 0.0], [np.nan, 5.0, 0.0], [1.0, 5.0]):
        with pytest.raises(sopta.SoptaError):
            world.place(np.array(bad))
    with pytest.raises(sopta.SoptaError, match="reset"):
        world.step(0)  # placing ends the episode
    world.move(0)
    world.peek(0)


def test_coverage_counts_reachable_cells():
    world = _world()
    assert world.coverage(np.empty((0, 2))) == 0.0
    free, x0, y0 = world._reachable_cells()
    h = world.config.coverage_cell
    jj, ii = np.nonzero(free)
    centres = np.column_stack([x0 + (ii + 0.5) * h, y0 + (jj + 0.5) * h])
    assert world.coverage(centres) == 1.0
    assert world.coverage(centres[: len(centres) // 2]) == pytest.approx(
        (len(centres) // 2) / len(centres)
    )
    assert world.coverage(np.array([[-5.0, -5.0], [100.0, 3.0]])) == 0.0
    top = centres[centres[:, 1] > 4.0]
    assert 0.5 < world.coverage(top) < 0.8
    with pytest.raises(sopta.SoptaError):
        world.coverage(np.zeros(5))


def test_render_writes_figure_5_as_png(tmp_path):
    world = _world()
    world.reset(np.random.default_rng(0))
    path = [world.pose]
    for action in [0] * 40 + [3] * 5 + [0] * 20:
        world.step(action)
        path.append(world.pose)
    trajectory = np.array(path)
    out = tmp_path / "fig5.png"
    world.render(
        out,
        trajectory=trajectory,
        markers=trajectory[::20],
        scan_pose=trajectory[-1],
        title="T-maze",
    )
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    with pytest.raises(sopta.SoptaError, match="markers"):
        world.render(out, markers=np.zeros((3, 2)))


def test_registered_as_a_world_plugin():
    registry = sopta.get_registry()
    component = registry.get("world", "laser_maze")
    assert component.spec.config_model is LaserMazeConfig
    world = registry.build("world", LaserMazeConfig(map="plusmaze"), sopta.BuildContext(seed=3))
    assert isinstance(world, sopta.World) and world.geometry.name == "plusmaze"
    assert "sim" in registry.benchmarks()
    assert load_map("tmaze").n_segments == 8
