"""The naive shapely laser: one LineString per beam intersected with the walls.

It is the independent reference the exactness tests compare the kernels against, and the
"naive shapely per-ray" baseline of ``sopta bench sim``. Beam i of a robot at (x, y, theta)
is the segment from (x, y) to (x, y) + max_range (cos(theta + a_i), sin(theta + a_i)); its
reading is the distance from (x, y) to the nearest point of its intersection with the walls
(the boundary of the free space), or max_range when they do not meet.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import LineString, Point

from .maps import MapGeometry

__all__ = ["ShapelyLaser"]


class ShapelyLaser:
    """Per-ray shapely ray casting (slow, obviously right)."""

    def __init__(self, geometry: MapGeometry, angles: np.ndarray, max_range: float) -> None:
        self.walls = geometry.free.boundary
        self.angles = np.asarray(angles, dtype=np.float64)
        self.max_range = float(max_range)

    def scan(
        self, x: float, y: float, theta: float, directions: np.ndarray | None = None
    ) -> np.ndarray:
        """Ranges at (x, y, theta); ``directions`` (2, n) replaces the beams' world-frame unit
        vectors (cos(theta + a_i), sin(theta + a_i)), e.g. by exact axis vectors."""
        if directions is None:
            bearings = theta + self.angles
            directions = np.vstack([np.cos(bearings), np.sin(bearings)])
        out = np.empty(directions.shape[1])
        origin = Point(x, y)
        for i in range(directions.shape[1]):
            end = (
                x + self.max_range * float(directions[0, i]),
                y + self.max_range * float(directions[1, i]),
            )
            hit = LineString([(x, y), end]).intersection(self.walls)
            out[i] = self.max_range if hit.is_empty else min(self.max_range, origin.distance(hit))
        return out
