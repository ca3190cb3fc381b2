"""Pictures of the laser world (the paper's Figure 5), drawn with matplotlib's Agg backend."""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import sopta
from sopta.figures import fit_titles

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from .world import LaserMazeWorld

__all__ = ["draw_map", "render_rgb", "render_world"]


def _figure(world: LaserMazeWorld, *, width_in: float = 7.0):
    from matplotlib.figure import Figure

    xmin, ymin, xmax, ymax = world.geometry.bounds
    aspect = (ymax - ymin + 1.0) / max(1e-9, xmax - xmin + 1.0)
    fig = Figure(figsize=(width_in, max(2.5, width_in * aspect + 1.0)), dpi=100)
    return fig, fig.add_subplot(1, 1, 1)


def _draw(
    ax: Axes,
    world: LaserMazeWorld,
    *,
    trajectory: np.ndarray | None,
    markers: np.ndarray | None,
    scan_pose: np.ndarray | None,
    title: str | None,
    legend: bool = True,
) -> None:
    from matplotlib.patches import Circle, PathPatch
    from matplotlib.path import Path as MplPath

    geometry = world.geometry
    xmin, ymin, xmax, ymax = geometry.bounds
    ax.set_facecolor("0.75")
    parts = list(getattr(geometry.free, "geoms", [geometry.free]))
    for part in parts:
        rings = [np.asarray(part.exterior.coords)] + [np.asarray(r.coords) for r in part.interiors]
        vertices = np.vstack(rings)
        codes = np.concatenate(
            [
                [MplPath.MOVETO] + [MplPath.LINETO] * (len(r) - 2) + [MplPath.CLOSEPOLY]
                for r in rings
            ]
        )
        ax.add_patch(PathPatch(MplPath(vertices, codes), facecolor="white", edgecolor="none"))
    segments = geometry.segments
    ax.plot(
        np.column_stack([segments[:, 0], segments[:, 2], np.full(len(segments), np.nan)]).ravel(),
        np.column_stack([segments[:, 1], segments[:, 3], np.full(len(segments), np.nan)]).ravel(),
        color="black",
        linewidth=1.5,
    )
    ax.add_patch(
        Circle(
            tuple(world.goal),
            world.config.goal_radius,
            facecolor="#8fd18f",
            edgecolor="#2a7a2a",
            alpha=0.6,
        )
    )
    ax.plot(
        [world.goal[0]], [world.goal[1]], marker="*", color="#2a7a2a", markersize=10, label="goal"
    )
    ax.plot(
        [world.start_pose[0]],
        [world.start_pose[1]],
        marker="o",
        color="#1f4e9c",
        markersize=5,
        label="start",
    )
    if scan_pose is not None:
        pose = _pose(scan_pose, "scan_pose")
        ranges = world.sim.scan(*pose.tolist())
        bearings = pose[2] + world.sensor.angles
        ends_x = pose[0] + ranges * np.cos(bearings)
        ends_y = pose[1] + ranges * np.sin(bearings)
        xs = np.column_stack([np.full_like(ends_x, pose[0]), ends_x, np.full_like(ends_x, np.nan)])
        ys = np.column_stack([np.full_like(ends_y, pose[1]), ends_y, np.full_like(ends_y, np.nan)])
        ax.plot(xs.ravel(), ys.ravel(), color="#e07b39", linewidth=0.4, alpha=0.6)
        hit = ranges < world.sim.max_range
        ax.plot(ends_x[hit], ends_y[hit], ".", color="#c0392b", markersize=2, label="scan")
    if trajectory is not None:
        path = np.asarray(trajectory, dtype=np.float64)
        if path.ndim != 2 or path.shape[1] < 2:
            raise sopta.SoptaError(f"render: trajectory must have shape (n, 2+); got {path.shape}")
        ax.plot(path[:, 0], path[:, 1], color="#444444", linewidth=0.7, label="primitive steps")
    if markers is not None:
        poses = np.asarray(markers, dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] < 3:
            raise sopta.SoptaError(f"render: markers must have shape (m, 3); got {poses.shape}")
        size = 0.12 * max(1.0, min(xmax - xmin, ymax - ymin) / 6.0)
        for k, (x, y, theta) in enumerate(poses[:, :3]):
            ax.add_patch(_triangle(x, y, theta, size, label="option start" if k == 0 else None))
    ax.set_xlim(xmin - 0.3, xmax + 0.3)
    ax.set_ylim(ymin - 0.3, ymax + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title)
    if not legend:
        return
    # below the axes, so that it never hides a corridor
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=5, fontsize=7, frameon=False)


def _triangle(x: float, y: float, theta: float, size: float, label: str | None):
    """An isosceles triangle centred on (x, y), its apex pointing along ``theta``."""
    from matplotlib.patches import Polygon as MplPolygon

    local = np.array([[1.0, 0.0], [-0.6, 0.55], [-0.6, -0.55]]) * size
    c, s = math.cos(theta), math.sin(theta)
    corners = local @ np.array([[c, s], [-s, c]]) + np.array([x, y])
    return MplPolygon(
        corners, closed=True, facecolor="#d62728", edgecolor="black", linewidth=0.5, label=label
    )


def _pose(pose: np.ndarray, what: str) -> np.ndarray:
    values = np.asarray(pose, dtype=np.float64).reshape(-1)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise sopta.SoptaError(f"render: {what} must be (x, y, theta); got {pose!r}")
    return values


def draw_map(ax: Axes, world: LaserMazeWorld) -> None:
    """The map alone (free space, walls, start, goal) in world coordinates, no legend."""
    _draw(ax, world, trajectory=None, markers=None, scan_pose=None, title=None, legend=False)


def render_world(
    world: LaserMazeWorld,
    path: str | Path,
    *,
    trajectory: np.ndarray | None = None,
    markers: np.ndarray | None = None,
    scan_pose: np.ndarray | None = None,
    title: str | None = None,
) -> None:
    """Write a PNG of the world (atomically: a reader never sees half a file)."""
    fig, ax = _figure(world)
    _draw(ax, world, trajectory=trajectory, markers=markers, scan_pose=scan_pose, title=title)
    fit_titles(fig)  # a long title wraps rather than running off the figure
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    sopta.atomic_write_bytes(path, buffer.getvalue())


def render_rgb(world: LaserMazeWorld, *, scan_pose: np.ndarray | None = None) -> np.ndarray:
    """The world as an RGB image array (h, w, 3) uint8 (Gymnasium's ``rgb_array``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig, ax = _figure(world, width_in=5.0)
    _draw(
        ax,
        world,
        trajectory=None,
        markers=np.asarray([world.pose]),
        scan_pose=scan_pose,
        title=None,
    )
    canvas = FigureCanvasAgg(fig)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
