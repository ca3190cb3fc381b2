"""Generated maps: pillar halls of a chosen segment count (benchmarks) and random maps (tests)."""

from __future__ import annotations

import math

import numpy as np
from shapely.geometry import Polygon

from .maps import MapGeometry, map_from_polygons

__all__ = ["pillar_hall", "random_polygon_map", "regular_polygon"]


def regular_polygon(cx: float, cy: float, radius: float, sides: int, phase: float = 0.0) -> Polygon:
    """A regular polygon with ``sides`` vertices on a circle of ``radius`` around (cx, cy)."""
    angles = phase + 2.0 * math.pi * np.arange(sides) / sides
    return Polygon(np.column_stack([cx + radius * np.cos(angles), cy + radius * np.sin(angles)]))


def pillar_hall(
    rows: int, cols: int, *, spacing: float = 2.5, radius: float = 0.3, sides: int = 8
) -> MapGeometry:
    """A rectangular hall with ``rows x cols`` regular-polygon pillars on a square lattice.

    It has ``4 + rows * cols * sides`` wall segments: 3 x 4 octagons give 100, 9 x 14 give 1012.
    The start is in the lower-left corridor between pillars, heading east.
    """
    width = (cols + 1) * spacing
    height = (rows + 1) * spacing
    boundary = [(0.0, 0.0), (width, 0.0), (width, height), (0.0, height)]
    pillars = [
        regular_polygon((c + 1) * spacing, (r + 1) * spacing, radius, sides, phase=math.pi / sides)
        for r in range(rows)
        for c in range(cols)
    ]
    start = np.array([spacing / 2.0, spacing / 2.0, 0.0])
    goal = np.array([width - spacing / 2.0, height - spacing / 2.0])
    return map_from_polygons(
        boundary,
        pillars,
        name=f"pillars{rows}x{cols}",
        source=f"<pillar hall {rows}x{cols}>",
        start=start,
        goal=goal,
        description=f"{rows * cols} pillars with {sides} sides",
    )


def random_polygon_map(
    rng: np.random.Generator, *, n_vertices: int = 24, n_obstacles: int = 4, size: float = 10.0
) -> MapGeometry:
    """A random star-shaped room with random convex-ish obstacles inside (for exactness tests)."""
    centre = size / 2.0
    angles = np.sort(rng.uniform(0.0, 2.0 * math.pi, n_vertices))
    radii = rng.uniform(0.55, 1.0, n_vertices) * centre
    boundary = np.column_stack([centre + radii * np.cos(angles), centre + radii * np.sin(angles)])
    room = Polygon(boundary)
    obstacles: list[Polygon] = []
    tries = 0
    while len(obstacles) < n_obstacles and tries < 200:
        tries += 1
        cx, cy = rng.uniform(0.2 * size, 0.8 * size, 2)
        shape = regular_polygon(
            float(cx),
            float(cy),
            float(rng.uniform(0.2, 0.8)),
            int(rng.integers(3, 8)),
            phase=float(rng.uniform(0, 2 * math.pi)),
        )
        if room.buffer(-0.3).contains(shape) and all(shape.distance(o) > 0.3 for o in obstacles):
            obstacles.append(shape)
    return map_from_polygons(room, obstacles, name="random", source="<random map>")
