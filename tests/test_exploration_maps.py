"""The maps of the long-maze targets (issue 24): every shipped map loads and passes the world's
checks, and the new one, the spiral, has a start-to-goal path of at least 20 m by a grid
search over the free space the robot's disc fits in."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
import shapely

from sopta_plugins.laser_maze import LaserMazeConfig, LaserMazeWorld, builtin_maps, load_map

CELL = 0.05  # m


def shortest_free_path(name: str, radius: float = 0.2) -> float:
    """A lower bound, in metres, on the length of the shortest path of the robot's centre from
    the map's start to within the goal radius (0.5 m) of its goal: breadth-first search over
    cells of ``CELL`` whose centres the disc fits at, 8-connected, every step counted as one
    cell (a diagonal step is longer than that, so the true path is at least this long)."""
    geometry = load_map(name)
    fits = geometry.free.buffer(-radius)
    x0, y0, x1, y1 = geometry.bounds
    xs = np.arange(x0 + CELL / 2, x1, CELL)
    ys = np.arange(y0 + CELL / 2, y1, CELL)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    free = shapely.contains_xy(fits, gx, gy)
    assert geometry.start is not None and geometry.goal is not None
    start = (int((geometry.start[0] - x0) / CELL), int((geometry.start[1] - y0) / CELL))
    at_goal = np.hypot(gx - geometry.goal[0], gy - geometry.goal[1]) <= 0.5
    assert free[start], f"{name}: the start cell is not free"
    distance = np.full(free.shape, -1, dtype=np.int64)
    distance[start] = 0
    queue = deque([start])
    steps = [(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1) if dx or dy]
    while queue:
        i, j = queue.popleft()
        if at_goal[i, j]:
            return float(distance[i, j] * CELL)
        for dx, dy in steps:
            a, b = i + dx, j + dy
            if 0 <= a < free.shape[0] and 0 <= b < free.shape[1]:
                if free[a, b] and distance[a, b] < 0:
                    distance[a, b] = distance[i, j] + 1
                    queue.append((a, b))
    raise AssertionError(f"{name}: the goal cannot be reached from the start")


@pytest.mark.parametrize("name", ["tmaze", "plusmaze", "office", "umaze", "serpentine", "spiral"])
def test_every_shipped_map_is_valid_and_its_goal_reachable(name: str) -> None:
    assert name in builtin_maps()
    world = LaserMazeWorld(LaserMazeConfig(map=name))
    assert world.geometry.free.is_valid and world.sim.is_free(*world.start_pose[:2].tolist())
    assert shortest_free_path(name) > 0


def test_the_spiral_is_a_long_maze_of_look_alike_corridors() -> None:
    assert shortest_free_path("spiral") >= 20.0
    # the long mazes it joins; the T-maze's path is far shorter
    assert shortest_free_path("tmaze") < 10.0
