"""The simulator core: a map's walls packed for the kernels, and the calls the world makes.

:class:`LaserSim` owns no robot; it answers "what does the laser read at this pose", "does a
disc of the robot's radius fit here" and "where does this primitive take me", for one robot or
a batch, through the numba kernels or their numpy reference (``accelerate``).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

import sopta

from . import kernels
from .grid import SegmentGrid, build_grid, segment_table
from .maps import MapGeometry

__all__ = ["AUTO_GRID_MIN_SEGMENTS", "LaserSim", "beam_angles", "beam_vectors"]

#: with ``pruning="auto"`` maps with at least this many segments use the grid (below it, the
#: vectorised brute force is faster: see docs/world.md, "Pruning")
AUTO_GRID_MIN_SEGMENTS = 200

Pruning = Literal["auto", "none", "grid"]


def beam_angles(n_beams: int, fov: float) -> np.ndarray:
    """Beam bearings relative to the heading: ``n`` angles from -fov/2 to +fov/2 inclusive
    (Stage 4 / ROS LaserScan convention: the first beam is the rightmost)."""
    if n_beams == 1:
        return np.zeros(1)
    return np.linspace(-fov / 2.0, fov / 2.0, n_beams)


def beam_vectors(angles: np.ndarray) -> np.ndarray:
    """Unit vectors (2, n) of the bearings, exact (0 or +-1) on the axes so that the +-90 degree
    beams of a heading-0 robot are exactly vertical."""
    vectors = np.vstack([np.cos(angles), np.sin(angles)])
    for axis_angle, exact in (
        (0.0, (1.0, 0.0)),
        (math.pi / 2, (0.0, 1.0)),
        (-math.pi / 2, (0.0, -1.0)),
        (math.pi, (-1.0, 0.0)),
        (-math.pi, (-1.0, 0.0)),
    ):
        on_axis = np.abs(angles - axis_angle) < 1e-15
        vectors[0, on_axis], vectors[1, on_axis] = exact
    return np.ascontiguousarray(vectors)


class LaserSim:
    """Walls, beams and the robot disc, packed for the kernels.

    Args:
        geometry: the map.
        n_beams, fov, max_range: the rangefinder (radians, metres).
        robot_radius: the disc that must keep clear of the walls.
        pruning: ``"none"`` (test every segment), ``"grid"`` (walk a uniform grid), or
            ``"auto"`` (grid from :data:`AUTO_GRID_MIN_SEGMENTS` segments on).
        accelerate: numba kernels (True) or the numpy reference (False); same numbers.
        cell_size: grid cell side in metres (None: sqrt(area / n_segments), see ``build_grid``).
    """

    def __init__(
        self,
        geometry: MapGeometry,
        *,
        n_beams: int = 180,
        fov: float = math.pi,
        max_range: float = 8.0,
        robot_radius: float = 0.2,
        pruning: Pruning = "auto",
        accelerate: bool = True,
        cell_size: float | None = None,
    ) -> None:
        self.geometry = geometry
        self.n_beams = n_beams
        self.max_range = float(max_range)
        self.robot_radius = float(robot_radius)
        self.accelerate = accelerate
        self.angles = beam_angles(n_beams, fov)
        self.beams = beam_vectors(self.angles)
        self.table = segment_table(geometry.segments)
        use_grid = pruning == "grid" or (
            pruning == "auto" and geometry.n_segments >= AUTO_GRID_MIN_SEGMENTS
        )
        # no beam points backwards: walls wholly behind the robot can be skipped (see kernels)
        forward_only = int(bool(np.all(self.beams[0] >= 0.0)))
        self.grid: SegmentGrid | None = None
        if use_grid:
            self.grid = build_grid(geometry.segments, cell_size)
            g = self.grid
            self.walls = np.ascontiguousarray(self.table[g.cell_items])
            self.cell_start = g.cell_start
            self.gridf = np.array([g.x0, g.y0, g.h, self.max_range, self.robot_radius**2])
            self.gridi = np.array([g.nx, g.ny, 1, forward_only], dtype=np.int64)
        else:
            self.walls = self.table
            self.cell_start = np.zeros(2, dtype=np.int64)
            self.gridf = np.array([0.0, 0.0, 1.0, self.max_range, self.robot_radius**2])
            self.gridi = np.array([1, 1, 0, forward_only], dtype=np.int64)

    @property
    def pruning(self) -> str:
        return "grid" if self.grid is not None else "none"

    # -- single robot ------------------------------------------------------------------------
    def scan(self, x: float, y: float, theta: float, out: np.ndarray | None = None) -> np.ndarray:
        """The ranges at pose (x, y, theta), into ``out`` (float64 or float32) or a new array."""
        if out is None:
            out = np.empty(self.n_beams)
        c, s = math.cos(theta), math.sin(theta)
        if self.accelerate:
            kernels.scan_nb(
                x, y, c, s, self.beams, self.walls, self.cell_start, self.gridf, self.gridi, out
            )
        else:
            kernels.scan_np(x, y, c, s, self.beams, self.table, self.max_range, out)
        return out

    def collides(self, x: float, y: float) -> bool:
        """Whether the robot disc at (x, y) comes closer to a wall than its radius."""
        if self.accelerate:
            return bool(
                kernels.collides_nb(x, y, self.walls, self.cell_start, self.gridf, self.gridi)
            )
        return kernels.collides_np(x, y, float(self.gridf[kernels.GF_RADIUS_SQ]), self.table)

    def move_scan(
        self,
        pose_in: np.ndarray,
        pose_out: np.ndarray,
        forward: float,
        turn: float,
        out: np.ndarray,
    ) -> bool:
        """Apply a motion (forward metres, then turn radians) from ``pose_in`` into ``pose_out``
        (undoing a colliding translation) and scan there into ``out``; return collided."""
        if self.accelerate:
            return bool(
                kernels.move_scan_nb(
                    pose_in,
                    pose_out,
                    forward,
                    turn,
                    self.beams,
                    self.walls,
                    self.cell_start,
                    self.gridf,
                    self.gridi,
                    out,
                )
            )
        return kernels.move_scan_np(
            pose_in, pose_out, forward, turn, self.beams, self.table, self.gridf, out
        )

    # -- many robots -------------------------------------------------------------------------
    def batch_step(
        self,
        poses: np.ndarray,
        actions: np.ndarray,
        motion: np.ndarray,
        obs: np.ndarray,
        collided: np.ndarray,
    ) -> None:
        """Step every robot (poses (n, 3) in place) and scan into ``obs`` (n, n_beams)."""
        if self.accelerate:
            kernels.batch_step_nb(
                poses,
                actions,
                motion,
                self.beams,
                self.walls,
                self.cell_start,
                self.gridf,
                self.gridi,
                obs,
                collided,
            )
        else:
            kernels.batch_step_np(
                poses, actions, motion, self.beams, self.table, self.gridf, obs, collided
            )

    def batch_task_step(
        self,
        poses: np.ndarray,
        actions: np.ndarray,
        live: np.ndarray,
        steps: np.ndarray,
        d0: np.ndarray,
        task: np.ndarray,
        motion: np.ndarray,
        obs: np.ndarray,
        collided: np.ndarray,
        rewards: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
    ) -> int:
        """``batch_step`` plus the task (see ``kernels.batch_task_step_nb``); returns the index
        of the first invalid action (then nothing changed) or -1."""
        if self.accelerate:
            return int(
                kernels.batch_task_step_nb(
                    poses,
                    actions,
                    live,
                    steps,
                    d0,
                    task,
                    motion,
                    self.beams,
                    self.walls,
                    self.cell_start,
                    self.gridf,
                    self.gridi,
                    obs,
                    collided,
                    rewards,
                    terminated,
                    truncated,
                )
            )
        return kernels.batch_task_step_np(
            poses,
            actions,
            live,
            steps,
            d0,
            task,
            motion,
            self.beams,
            self.table,
            self.gridf,
            obs,
            collided,
            rewards,
            terminated,
            truncated,
        )

    # -- free space --------------------------------------------------------------------------
    def inside(self, x: float, y: float) -> bool:
        """Whether (x, y) is in the free space (even-odd rule over every wall)."""
        t = self.table
        straddles = (t[:, 1] > y) != (t[:, 3] > y)
        if not straddles.any():
            return False
        t = t[straddles]
        x_cross = t[:, 0] + (y - t[:, 1]) * t[:, 4] / t[:, 5]
        return bool(np.count_nonzero(x_cross > x) % 2 == 1)

    def is_free(self, x: float, y: float) -> bool:
        """Whether the robot disc fits at (x, y): inside the free space and clear of walls."""
        return self.inside(x, y) and not self.collides(x, y)

    def sample_free_position(
        self, rng: np.random.Generator, *, max_tries: int = 100_000
    ) -> tuple[float, float]:
        """A uniformly random position where the robot fits (rejection sampling in the bounds)."""
        xmin, ymin, xmax, ymax = self.geometry.bounds
        for _ in range(max_tries):
            x = float(rng.uniform(xmin, xmax))
            y = float(rng.uniform(ymin, ymax))
            if self.is_free(x, y):
                return x, y
        raise sopta.SoptaError(
            f"{self.geometry.source}: found no free position for a robot of radius "
            f"{self.robot_radius:g} m in {max_tries} tries"
        )
