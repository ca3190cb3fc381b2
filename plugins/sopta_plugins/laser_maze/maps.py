"""Maps of the laser world: free space as shapely polygons, walls as a flat array of segments.

A map file is YAML in metres::

    name: tmaze
    description: the paper's T-maze
    boundary: [[0, 4], [0, 6], [10, 6], [10, 4], [6, 4], [6, 0], [4, 0], [4, 4]]
    obstacles: []                     # polygons subtracted from the boundary (may touch it)
    start: {x: 1.0, y: 5.0, heading_deg: 0.0}
    goal: {x: 5.0, y: 0.5}

or, instead of ``boundary``/``obstacles``, ``wkt:`` with a POLYGON / MULTIPOLYGON of the free
space. A bare ``.wkt`` file is also a map; it has no start or goal, so the world config must
give them. The free space is ``boundary - union(obstacles)``; every polygon is checked with
shapely and an invalid one is refused naming the file, the polygon and shapely's reason.

The walls handed to the ray caster are the edges of every ring of the free space, as rows
``(px, py, qx, qy)``, oriented so that the free space lies on the left of p -> q (outer rings
counter-clockwise, holes clockwise); consecutive exactly collinear edges are merged (fewer
segments, same walls).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from pydantic import Field, ValidationError
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.geometry.polygon import orient
from shapely.validation import explain_validity

import sopta

__all__ = [
    "BUILTIN_MAP_DIR",
    "Goal",
    "MapGeometry",
    "StartPose",
    "builtin_maps",
    "load_map",
    "map_from_polygons",
    "resolve_map_path",
]

#: directory of the maps shipped inside the package (configs/maps links here)
BUILTIN_MAP_DIR = Path(__file__).resolve().parent / "maps"


#: the largest map file read, in bytes
MAX_MAP_BYTES = 4 * 1024 * 1024
#: largest coordinate (metres) a map, start or goal may use: a map is at most 2000 km across;
#: beyond that, squared distances in the ray caster lose every digit of a robot's step
MAX_COORDINATE = 1e6


class StartPose(sopta.ConfigModel):
    """A start pose: position in metres, heading in degrees (0 = east, counter-clockwise)."""

    x: float = Field(description="x in metres")
    y: float = Field(description="y in metres")
    heading_deg: float = Field(0.0, description="heading in degrees, 0 = +x, counter-clockwise")

    @property
    def pose(self) -> np.ndarray:
        return np.array([self.x, self.y, math.radians(self.heading_deg)])


class Goal(sopta.ConfigModel):
    """A goal point in metres."""

    x: float = Field(description="x in metres")
    y: float = Field(description="y in metres")


class _MapFile(sopta.ConfigModel):
    name: str | None = None
    description: str = ""
    boundary: list[tuple[float, float]] | None = None
    obstacles: list[list[tuple[float, float]]] = Field(default_factory=list)
    wkt: str | None = None
    start: StartPose | None = None
    goal: Goal | None = None


@dataclass(frozen=True, eq=False)
class MapGeometry:
    """A validated map.

    Attributes:
        name: the map's name.
        source: where it came from (a file path, or a description).
        free: the free space (Polygon or MultiPolygon), in metres.
        segments: wall segments, shape (n, 4), rows (px, py, qx, qy).
        start: start pose (x, y, theta) or None when the map file gives none.
        goal: goal (x, y) or None.
        description: free text from the map file.
        where: ``file:line`` of the map file's ``start`` and ``goal`` keys, when it has them.
    """

    name: str
    source: str
    free: Polygon | MultiPolygon
    segments: np.ndarray
    start: np.ndarray | None
    goal: np.ndarray | None
    description: str = ""
    where: dict[str, str] = field(default_factory=dict)
    bounds: tuple[float, float, float, float] = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "bounds", tuple(float(v) for v in self.free.bounds))

    @property
    def n_segments(self) -> int:
        return int(self.segments.shape[0])

    @property
    def area(self) -> float:
        return float(self.free.area)

    def clearance(self, x: float, y: float) -> float:
        """Distance from (x, y) to the nearest wall, negative outside the free space."""
        point = Point(x, y)
        distance = float(self.free.boundary.distance(point))
        return distance if self.free.covers(point) else -distance

    def pose_problem(self, x: float, y: float, radius: float) -> str | None:
        """Why a disc of ``radius`` at (x, y) does not fit in the free space, or None."""
        if not (abs(x) <= MAX_COORDINATE and abs(y) <= MAX_COORDINATE):
            return (
                f"({x:g}, {y:g}) is outside the map {self.name!r} (coordinates beyond "
                f"+-{MAX_COORDINATE:g} m)"
            )
        clearance = self.clearance(x, y)
        if clearance < 0:
            return f"({x:g}, {y:g}) is outside the free space of the map {self.name!r}"
        if clearance < radius:
            return (
                f"({x:g}, {y:g}) is {clearance:.3f} m from a wall of the map {self.name!r}, "
                f"closer than the robot radius {radius:g} m"
            )
        return None

    def check_pose(self, x: float, y: float, radius: float, what: str) -> None:
        """Raise SoptaError unless a disc of ``radius`` at (x, y) fits in the free space."""
        problem = self.pose_problem(x, y, radius)
        if problem is not None:
            raise sopta.SoptaError(f"{self.where.get(what, self.source)}: {what} {problem}")

    def same_part(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether points a and b lie in the same connected part of the free space."""
        parts = list(self.free.geoms) if isinstance(self.free, MultiPolygon) else [self.free]
        for part in parts:
            if part.covers(Point(*a)):
                return bool(part.covers(Point(*b)))
        return False


def builtin_maps() -> list[str]:
    """Names of the maps shipped with the plugin."""
    return sorted(path.stem for path in BUILTIN_MAP_DIR.glob("*.yaml"))


def resolve_map_path(spec: str, config_dir: Path | None = None) -> Path:
    """A built-in map name (``tmaze``) or a path, relative paths against ``config_dir``."""
    if spec in builtin_maps():
        return BUILTIN_MAP_DIR / f"{spec}.yaml"
    path = Path(spec).expanduser()
    if not path.is_absolute() and config_dir is not None:
        path = Path(config_dir) / path
    if not path.is_file():
        raise sopta.SoptaError(
            f"map {spec!r} is neither a built-in map ({', '.join(builtin_maps())}) nor a file "
            f"(looked for {path})"
        )
    return path


def load_map(spec: str | Path, config_dir: Path | None = None) -> MapGeometry:
    """Load and validate a map: a built-in name, or a ``.yaml``/``.yml``/``.wkt`` file.

    Every error names the map file and, for YAML maps, the line of the key at fault."""
    path = resolve_map_path(str(spec), config_dir)
    source = str(path)
    try:
        # resolve_map_path accepts regular files only (never a device or a FIFO); a map is
        # also small
        if os.stat(path).st_size > MAX_MAP_BYTES:
            raise sopta.SoptaError(f"{source}: larger than {MAX_MAP_BYTES} bytes (not a map)")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise sopta.SoptaError(f"{source}: cannot read map: {exc}") from None
    if path.suffix.lower() == ".wkt":
        return _from_wkt(text, source, name=path.stem, description="")
    raw, lines = sopta.parse_yaml_text(text, source)  # YAML errors name the line
    if not isinstance(raw, dict):
        raise sopta.SoptaError(f"{lines.get((), source)}: a map file must be a YAML mapping")
    try:
        data = _MapFile.model_validate(raw)
    except ValidationError as exc:
        raise sopta.SoptaError(_map_errors(exc, lines, source)) from None
    name = data.name or path.stem
    start = data.start.pose if data.start is not None else None
    goal = np.array([data.goal.x, data.goal.y]) if data.goal is not None else None
    where = {key: lines[(key,)] for key in ("start", "goal") if (key,) in lines}
    if data.wkt is not None:
        if data.boundary is not None or data.obstacles:
            raise sopta.SoptaError(
                f"{lines.get(('wkt',), source)}: give either 'wkt' or 'boundary'/'obstacles', "
                "not both"
            )
        geometry = _from_wkt(
            data.wkt,
            lines.get(("wkt",), source),
            name=name,
            description=data.description,
            start=start,
            goal=goal,
        )
    elif data.boundary is None:
        raise sopta.SoptaError(f"{source}: a map needs 'boundary' (a polygon) or 'wkt'")
    else:
        geometry = map_from_polygons(
            data.boundary,
            data.obstacles,
            name=name,
            source=source,
            start=start,
            goal=goal,
            description=data.description,
            lines=lines,
        )
    return dataclasses.replace(geometry, source=source, where=where)


def _map_errors(exc: ValidationError, lines: dict[tuple, str], source: str) -> str:
    """One ``file:line: key: message`` per pydantic error of a map file."""
    problems = []
    for err in exc.errors():
        loc = tuple(err["loc"])
        at = next((lines[loc[:n]] for n in range(len(loc), 0, -1) if loc[:n] in lines), source)
        message = err["msg"]
        if err["type"] == "finite_number":
            message = f"must be a finite number, got {err.get('input')!r}"
        problems.append(f"{at}: {'.'.join(str(p) for p in loc) or 'map'}: {message}")
    return "; ".join(problems)


def map_from_polygons(
    boundary: Any,
    obstacles: Any = (),
    *,
    name: str = "map",
    source: str = "<map>",
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    description: str = "",
    lines: dict[tuple, str] | None = None,
) -> MapGeometry:
    """Build a map from a boundary polygon and obstacle polygons (vertex lists or shapely);
    ``lines`` (key path -> ``file:line``) locates the errors in a map file."""
    lines = lines or {}
    outer = _polygon(boundary, lines.get(("boundary",), source), "boundary")
    holes = [
        _polygon(obstacle, lines.get(("obstacles", i), source), f"obstacle {i}")
        for i, obstacle in enumerate(obstacles)
    ]
    for i, hole in enumerate(holes):
        if not hole.intersects(outer):
            where = lines.get(("obstacles", i), source)
            raise sopta.SoptaError(f"{where}: obstacle {i} lies entirely outside the boundary")
    free = outer.difference(shapely.union_all(holes)) if holes else outer
    return _finish(free, source, name=name, description=description, start=start, goal=goal)


def _from_wkt(
    text: str,
    source: str,
    *,
    name: str,
    description: str,
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
) -> MapGeometry:
    try:
        geometry = shapely.from_wkt(text.strip())
    except shapely.errors.GEOSException as exc:
        raise sopta.SoptaError(f"{source}: not valid WKT: {exc}") from None
    if not isinstance(geometry, (Polygon, MultiPolygon)):
        raise sopta.SoptaError(
            f"{source}: the WKT must be a POLYGON or MULTIPOLYGON of free space, got "
            f"{geometry.geom_type}"
        )
    parts = list(geometry.geoms) if isinstance(geometry, MultiPolygon) else [geometry]
    for i, part in enumerate(parts):
        what = "polygon" if len(parts) == 1 else f"polygon {i}"
        if not part.is_valid:
            raise sopta.SoptaError(f"{source}: {what} is not valid: {explain_validity(part)}")
    if not geometry.is_valid:
        raise sopta.SoptaError(
            f"{source}: the free space is not valid: {explain_validity(geometry)}"
        )
    return _finish(geometry, source, name=name, description=description, start=start, goal=goal)


def _polygon(vertices: Any, source: str, what: str) -> Polygon:
    if isinstance(vertices, Polygon):
        polygon = vertices
    else:
        try:
            coords = np.asarray(vertices, dtype=np.float64)
        except (TypeError, ValueError):
            raise sopta.SoptaError(f"{source}: {what} must be a list of [x, y] vertices") from None
        if coords.ndim != 2 or coords.shape[1] != 2:
            raise sopta.SoptaError(f"{source}: {what} must be a list of [x, y] vertices")
        if not np.all(np.isfinite(coords)):
            raise sopta.SoptaError(f"{source}: {what} has a vertex that is not a finite number")
        if np.abs(coords).max() > MAX_COORDINATE:
            raise sopta.SoptaError(
                f"{source}: {what} has a vertex beyond +-{MAX_COORDINATE:g} m "
                f"({np.abs(coords).max():g})"
            )
        if len(coords) > 1 and np.array_equal(coords[0], coords[-1]):
            coords = coords[:-1]  # an explicitly closed ring: the polygon closes itself anyway
        if len(np.unique(coords, axis=0)) < 3:
            raise sopta.SoptaError(f"{source}: {what} needs at least 3 distinct vertices")
        # before validity: GEOS calls a ring whose vertices lie on one line a self-intersection
        if np.linalg.matrix_rank(coords - coords[0], tol=1e-12) < 2:
            raise sopta.SoptaError(
                f"{source}: {what} has zero area (its vertices lie on one line); give it width"
            )
        polygon = Polygon(coords)
    if not polygon.is_valid:
        raise sopta.SoptaError(
            f"{source}: {what} is not a valid polygon: {explain_validity(polygon)} (a "
            "boundary or obstacle must not cross itself)"
        )
    if polygon.area <= 0:
        raise sopta.SoptaError(f"{source}: {what} has zero area")
    return polygon


def _finish(
    free: Any,
    source: str,
    *,
    name: str,
    description: str,
    start: np.ndarray | None,
    goal: np.ndarray | None,
) -> MapGeometry:
    if isinstance(free, shapely.GeometryCollection) and not isinstance(free, MultiPolygon):
        polygons = [g for g in free.geoms if isinstance(g, Polygon) and g.area > 0]
        free = (
            MultiPolygon(polygons)
            if len(polygons) > 1
            else (polygons[0] if polygons else Polygon())
        )
    if not isinstance(free, (Polygon, MultiPolygon)) or free.is_empty or free.area <= 0:
        raise sopta.SoptaError(f"{source}: the obstacles leave no free space")
    if not free.is_valid:
        raise sopta.SoptaError(f"{source}: the free space is not valid: {explain_validity(free)}")
    segments = wall_segments(free)
    return MapGeometry(
        name=name,
        source=source,
        free=free,
        segments=segments,
        start=None if start is None else np.asarray(start, dtype=np.float64),
        goal=None if goal is None else np.asarray(goal, dtype=np.float64),
        description=description,
    )


def wall_segments(free: Polygon | MultiPolygon) -> np.ndarray:
    """Edges of every ring of ``free`` as rows (px, py, qx, qy), free space on their left,
    collinear runs merged."""
    parts = [
        orient(part, sign=1.0)
        for part in (free.geoms if isinstance(free, MultiPolygon) else [free])
    ]
    rows: list[np.ndarray] = []
    for part in parts:
        for ring in [part.exterior, *part.interiors]:
            vertices = _merge_collinear(np.asarray(ring.coords, dtype=np.float64)[:-1])
            rows.append(np.hstack([vertices, np.roll(vertices, -1, axis=0)]))
    segments = np.ascontiguousarray(np.vstack(rows))
    return segments


def _merge_collinear(vertices: np.ndarray) -> np.ndarray:
    """Drop repeated vertices and vertices exactly on the straight line through their neighbours."""
    points = [tuple(v) for v in vertices]
    changed = True
    while changed and len(points) > 3:
        changed = False
        kept: list[tuple[float, float]] = []
        n = len(points)
        for i in range(n):
            prev = kept[-1] if kept else points[i - 1]
            here, nxt = points[i], points[(i + 1) % n]
            ax, ay = here[0] - prev[0], here[1] - prev[1]
            bx, by = nxt[0] - here[0], nxt[1] - here[1]
            repeated = ax == 0.0 and ay == 0.0
            straight = ax * by - ay * bx == 0.0 and ax * bx + ay * by > 0.0
            if repeated or straight:
                changed = True
                continue
            kept.append(here)
        points = kept
    return np.asarray(points, dtype=np.float64)
