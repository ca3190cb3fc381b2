"""Frames for Gymnasium's ``rgb_array`` render mode, drawn with the world's own ``draw``."""

from __future__ import annotations

import numpy as np

from .._runtime.interfaces import World

__all__ = ["can_draw", "world_frame"]


def can_draw(world: World) -> bool:
    """The world implements ``World.draw`` (the interface's default raises)."""
    return type(world).draw is not World.draw


def world_frame(world: World, *, width_in: float = 5.0, dpi: int = 80) -> np.ndarray:
    """The map with the robot's pose as an arrow, an RGB image (h, w, 3) uint8.

    The pose is the simulator's: a picture for people, never an observation.
    """
    # the Agg canvas directly: no pyplot, so the process's matplotlib backend is untouched
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width_in, width_in * 0.6), dpi=dpi)
    canvas = FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    world.draw(ax)
    x, y, theta = world.pose.tolist()
    ax.plot([x], [y], "o", color="tab:red", markersize=6)
    ax.annotate(
        "",
        xy=(x + 0.4 * np.cos(theta), y + 0.4 * np.sin(theta)),
        xytext=(x, y),
        arrowprops={"arrowstyle": "->", "color": "tab:red"},
    )
    ax.set_axis_off()
    figure.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
