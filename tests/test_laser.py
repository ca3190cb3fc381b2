"""Exactness of the laser: kernels vs shapely, numba vs numpy, grid vs brute force."""

from __future__ import annotations

import math

import numpy as np
import pytest
from shapely.geometry import Point

from sopta_plugins.laser_maze.maps import load_map
from sopta_plugins.laser_maze.reference import ShapelyLaser
from sopta_plugins.laser_maze.sim import LaserSim, beam_angles
from sopta_plugins.laser_maze.synthetic import pillar_hall, random_polygon_map
from sopta_plugins.laser_maze.world import LaserConfig, LaserSensor

TOL = 1e-6  # metres: the bar for agreement with shapely


def _maps():
    yield load_map("tmaze")
    yield load_map("office")
    for seed in range(1, 6):
        yield random_polygon_map(np.random.default_rng(seed))


def _three(geometry, **kwargs):
    """numba brute force, numba grid, numpy reference."""
    return (
        LaserSim(geometry, pruning="none", **kwargs),
        LaserSim(geometry, pruning="grid", **kwargs),
        LaserSim(geometry, accelerate=False, **kwargs),
    )


def _free_poses(sim: LaserSim, n: int, seed: int) -> list[tuple[float, float, float]]:
    rng = np.random.default_rng(seed)
    return [
        (*sim.sample_free_position(rng), float(rng.uniform(-math.pi, math.pi))) for _ in range(n)
    ]


@pytest.mark.parametrize("geometry", list(_maps()), ids=lambda g: f"{g.name}{g.n_segments}")
def test_ranges_match_shapely_at_random_poses(geometry):
    brute, grid, reference = _three(geometry)
    shapely_laser = ShapelyLaser(geometry, brute.angles, brute.max_range)
    for x, y, theta in _free_poses(brute, 12, seed=7):
        ours = brute.scan(x, y, theta)
        np.testing.assert_array_equal(ours, grid.scan(x, y, theta))
        np.testing.assert_array_equal(ours, reference.scan(x, y, theta))
        np.testing.assert_allclose(ours, shapely_laser.scan(x, y, theta), rtol=0, atol=TOL)
        assert np.all(ours > 0) and np.all(ours <= brute.max_range)


@pytest.mark.parametrize("geometry", list(_maps())[:4], ids=lambda g: f"{g.name}{g.n_segments}")
def test_beams_aimed_at_corners(geometry):
    """A beam through a vertex reads what shapely reads where the range is continuous in the
    beam's direction (concave corners: no leak). Where it is not (a beam tangent to a convex
    corner, within rounding of touching it), it reads one of the two one-sided limits, which
    shapely gives for the beam turned by +-1e-9 rad; and those turned beams match exactly."""
    brute, grid, reference = _three(geometry)
    k = 57  # any beam will do; aim it at each vertex
    angles = brute.angles
    exact = ShapelyLaser(geometry, angles, brute.max_range)
    turned = {d: ShapelyLaser(geometry, angles + d, brute.max_range) for d in (1e-9, -1e-9)}
    checked = tangent = 0
    for x, y, _ in _free_poses(brute, 6, seed=11):
        for vx, vy in geometry.segments[:, :2]:
            if math.hypot(vx - x, vy - y) > brute.max_range - 0.1:
                continue
            theta = math.atan2(vy - y, vx - x) - angles[k]
            ours = brute.scan(x, y, theta)[k]
            assert ours == grid.scan(x, y, theta)[k] == reference.scan(x, y, theta)[k]
            limits = [turned[d].scan(x, y, theta)[k] for d in (1e-9, -1e-9)]
            if abs(limits[0] - limits[1]) <= TOL:
                assert abs(ours - exact.scan(x, y, theta)[k]) <= TOL
            else:
                tangent += 1
                assert min(abs(ours - limit) for limit in limits) <= TOL
            for d, limit in zip((1e-9, -1e-9), limits, strict=True):
                assert abs(brute.scan(x, y, theta + d)[k] - limit) <= TOL
            checked += 1
    assert checked > 20


def _tmaze_sim(beams: int, **kwargs) -> LaserSim:
    return LaserSim(load_map("tmaze"), n_beams=beams, **kwargs)


def test_beam_convention_first_right_last_left():
    sim = _tmaze_sim(180)
    assert sim.angles[0] == -math.pi / 2 and sim.angles[-1] == math.pi / 2
    assert len(sim.angles) == 180 and np.all(np.diff(sim.angles) > 0)
    ranges = sim.scan(1.0, 4.7, 0.0)  # heading east in the top corridor (y = 4..6)
    assert ranges[0] == pytest.approx(0.7, abs=1e-12)  # rightmost beam: south wall
    assert ranges[-1] == pytest.approx(1.3, abs=1e-12)  # leftmost beam: north wall
    assert beam_angles(1, math.pi).tolist() == [0.0]


@pytest.mark.parametrize("accelerate", [True, False])
def test_beams_parallel_and_collinear_to_walls(accelerate):
    # 181 beams: one every degree, beam 90 straight ahead, exact unit vectors on the axes.
    # (No pose sits on a diagonal through a corner: that would be a tangent beam, see above.)
    sim = _tmaze_sim(181, accelerate=accelerate)
    grid = _tmaze_sim(181, pruning="grid")
    shapely_laser = ShapelyLaser(sim.geometry, sim.angles, sim.max_range)
    cases = [
        ((3.0, 5.1, 0.0), 90, 7.0),  # parallel to both corridor walls, hits the east wall
        ((1.0, 5.0, 0.0), 90, 8.0),  # parallel, east wall 9 m away: max range
        ((1.0, 4.2, 0.0), 0, 0.2),  # straight down onto the wall the robot runs along
        ((4.0, 5.0, 0.0), 0, 1.0),  # down the line x = 4 of the stem's west wall: its corner
        ((6.0, 5.0, 0.0), 0, 1.0),  # down the line x = 6 of the stem's east wall
        ((5.0, 2.0, 0.0), 180, 4.0),  # up the stem's axis to the north wall
    ]
    for (x, y, theta), beam, expected in cases:
        ours = sim.scan(x, y, theta)
        assert ours[beam] == pytest.approx(expected, abs=1e-12), ((x, y), beam)
        np.testing.assert_array_equal(ours, grid.scan(x, y, theta))
        # heading 0: the world-frame beam vectors are the exact body-frame ones
        reference = shapely_laser.scan(x, y, theta, directions=sim.beams)
        np.testing.assert_allclose(ours, reference, rtol=0, atol=TOL)


def test_grazing_beams_at_small_incidence():
    """Beams meeting a wall at a shallow angle (and a max range far beyond the map)."""
    geometry = load_map("tmaze")
    sim = LaserSim(geometry, n_beams=1, max_range=50.0)
    shapely_laser = ShapelyLaser(geometry, sim.angles, 50.0)
    for incidence in (0.03, 0.01, 1e-3, 1e-4):
        for x, y in ((0.5, 4.25), (0.3, 5.8)):
            heading = -incidence if y < 5 else incidence
            ours = sim.scan(x, y, heading)[0]
            assert abs(ours - shapely_laser.scan(x, y, heading)[0]) <= TOL


def test_misses_read_max_range_exactly_and_short_range():
    sim = _tmaze_sim(180, max_range=0.5)
    ranges = sim.scan(1.0, 5.0, 0.0)
    assert np.all(ranges == 0.5)  # nothing within 0.5 m of the corridor's middle
    ranges = _tmaze_sim(180).scan(1.0, 5.0, 0.0)  # the east wall is 9 m ahead
    assert np.any(ranges == 8.0) and np.all(ranges <= 8.0)


def test_grid_matches_brute_force_on_a_1000_segment_map_and_outside_it():
    geometry = pillar_hall(9, 14)
    assert 1000 <= geometry.n_segments <= 1020
    brute = LaserSim(geometry, pruning="none")
    grids = [LaserSim(geometry, pruning="grid", cell_size=h) for h in (0.3, 1.0, 3.7)]
    assert LaserSim(geometry).pruning == "grid"
    poses = [*_free_poses(brute, 30, seed=3), (-3.0, -2.0, 0.7), (60.0, 10.0, 3.0)]  # 2 outside
    for x, y, theta in poses:
        expected = brute.scan(x, y, theta)
        for grid in grids:
            np.testing.assert_array_equal(grid.scan(x, y, theta), expected)


@pytest.mark.parametrize("pruning", ["none", "grid"])
def test_collision_is_point_segment_distance_below_radius(pruning):
    geometry = load_map("office")
    sim = LaserSim(geometry, robot_radius=0.2, pruning=pruning)
    reference = LaserSim(geometry, robot_radius=0.2, accelerate=False)
    rng = np.random.default_rng(5)
    xmin, ymin, xmax, ymax = geometry.bounds
    walls = geometry.free.boundary
    checked = 0
    for x, y in zip(
        rng.uniform(xmin - 1, xmax + 1, 3000), rng.uniform(ymin - 1, ymax + 1, 3000), strict=True
    ):
        distance = walls.distance(Point(x, y))
        ours = sim.collides(float(x), float(y))
        assert ours == reference.collides(float(x), float(y))
        if abs(distance - 0.2) > 1e-9:
            assert ours == (distance < 0.2)
            checked += 1
    assert checked > 2900
    # in the T-maze's top corridor (wall at y = 4): exactly at the radius is touching, not colliding
    tmaze = LaserSim(load_map("tmaze"), robot_radius=0.25, pruning=pruning)
    assert not tmaze.collides(1.0, 4.25) and tmaze.collides(1.0, 4.25 - 1e-9)


def test_inside_is_the_free_space():
    geometry = load_map("office")
    sim = LaserSim(geometry)
    rng = np.random.default_rng(8)
    for x, y in rng.uniform(-0.5, 14.5, (2000, 2)):
        if geometry.free.boundary.distance(Point(x, y)) > 1e-9:
            assert sim.inside(float(x), float(y)) == geometry.free.contains(Point(x, y))


def test_noise_is_seeded_on_hits_only_and_quantised():
    sim = _tmaze_sim(180)
    config = LaserConfig(noise_std=0.05, quantization=0.01)
    exact = sim.scan(1.0, 5.0, 0.0)
    readings = []
    for seed in (1, 1, 2):
        sensor = LaserSensor(sim, config, np.random.default_rng(seed))
        readings.append(sensor.sense(np.array([1.0, 5.0, 0.0])))
    np.testing.assert_array_equal(readings[0], readings[1])
    assert not np.array_equal(readings[0], readings[2])
    hit = exact < 8.0
    assert np.all(readings[0][~hit] == 8.0)
    assert np.all(np.abs(readings[0][hit] - exact[hit]) < 0.05 * 6 + 0.01)
    steps = readings[0][hit] / 0.01
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.all((readings[0] >= 0) & (readings[0] <= 8.0))
