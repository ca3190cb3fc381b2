"""The paper's figures as PNG files: learned prototypes (Figure 3) and learning curves (Figure 4).

Drawn with :class:`matplotlib.figure.Figure` and the Agg canvas directly, never through pyplot:
no global backend switch, no figure manager, nothing left open, so these functions are safe in
a notebook, a test run or a worker process. Files are written atomically (a reader sees the old
PNG or the new one, never a part).
"""

from __future__ import annotations

import io
import math
import textwrap
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from .._base.errors import SoptaError
from .._base.state_io import atomic_write_bytes
from ..figures import fit_titles
from .stats import DEFAULT_REPS, FloatArray, iqm_curve, mean_se_curve, moving_average

__all__ = ["plot_learning_curves", "plot_prototypes"]

#: one colour per condition, fixed (not the user's style cycle) so that figures are comparable
_COLOURS = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)
_DPI = 120


def _save(figure: Figure, path: str | Path) -> Path:
    """Render ``figure`` to PNG bytes in memory, then write them atomically to ``path``;
    titles too wide for the figure are wrapped first (never cut off)."""
    FigureCanvasAgg(figure)  # attaches itself as figure.canvas
    fit_titles(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=_DPI)
    target = Path(path)
    atomic_write_bytes(target, buffer.getvalue())
    return target


def _curve_array(name: object, values: ArrayLike) -> FloatArray:
    if not isinstance(name, str) or not name:
        raise SoptaError(
            f"learning curves: condition names must be non-empty strings, got {name!r}"
        )
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SoptaError(f"learning curves: condition {name!r} is not numeric: {exc}") from None
    if array.ndim != 2:
        raise SoptaError(
            f"learning curves: condition {name!r} must be a (runs, episodes) array of returns, "
            f"got shape {array.shape}"
        )
    if array.shape[0] == 0 or array.shape[1] == 0:
        raise SoptaError(
            f"learning curves: condition {name!r} is empty (shape {array.shape}): "
            "need at least one run and one episode"
        )
    if not np.all(np.isfinite(array)):
        raise SoptaError(f"learning curves: condition {name!r} contains NaN or infinite returns")
    return array


def plot_learning_curves(
    curves: Mapping[str, ArrayLike],
    path: str | Path,
    *,
    title: str | None = None,
    smooth: int = 1,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
) -> Path:
    """Draw the paper's Figure 4 (return per episode) and its IQM counterpart to a PNG.

    Args:
        curves: condition name -> (runs, episodes) array of the return of every episode of
            every run. Every condition must have the same number of episodes.
        path: the PNG to write (parent directories are created).
        title: a title over both panels.
        smooth: trailing moving-average window in episodes applied to each run before the
            statistics (:func:`sopta._analysis.stats.moving_average`); 1 (the default) draws
            the raw per-episode values. When smoothing, the raw per-episode mean is still drawn as a
            faint line.
        reps, seed: bootstrap resamples and seed of the IQM interval.

    Left panel: the mean over runs with a band of +- one standard error
    ``s / sqrt(n)`` (the paper's error bars). Right panel: the interquartile mean over runs
    with its 95% stratified-bootstrap percentile interval (Agarwal et al., 2021). With a single
    run there is no spread: the standard-error band is omitted and the IQM interval collapses
    to the curve.

    Returns:
        The path written.
    """
    if not isinstance(curves, Mapping) or not curves:
        raise SoptaError(
            "learning curves: no conditions to plot (expected {name: (runs, episodes)})"
        )
    arrays = {name: _curve_array(name, values) for name, values in curves.items()}
    lengths = {name: array.shape[1] for name, array in arrays.items()}
    if len(set(lengths.values())) > 1:
        detail = ", ".join(f"{name!r}: {n}" for name, n in lengths.items())
        raise SoptaError(
            f"learning curves: conditions have different numbers of episodes ({detail}); "
            "truncate them to a common length"
        )
    if isinstance(smooth, bool) or not isinstance(smooth, int) or smooth < 1:
        raise SoptaError(f"learning curves: smooth must be a positive integer, got {smooth!r}")

    figure = Figure(figsize=(12.0, 4.6), layout="constrained")
    mean_axes, iqm_axes = figure.subplots(1, 2, sharey=True)
    for number, (name, array) in enumerate(arrays.items()):
        colour = _COLOURS[number % len(_COLOURS)]
        runs, episodes = array.shape
        x = np.arange(1, episodes + 1)
        smoothed = moving_average(array, smooth, axis=1)
        label = f"{name} ({runs} run{'s' if runs != 1 else ''})"

        mean, se = mean_se_curve(smoothed)
        if smooth > 1:
            raw_mean, _ = mean_se_curve(array)
            mean_axes.plot(x, raw_mean, color=colour, linewidth=0.6, alpha=0.25)
        if runs > 1:
            mean_axes.fill_between(x, mean - se, mean + se, color=colour, alpha=0.25, linewidth=0)
        mean_axes.plot(x, mean, color=colour, linewidth=1.4, label=label)

        estimate = iqm_curve(smoothed, reps=reps, seed=seed)
        iqm_axes.fill_between(x, estimate.low, estimate.high, color=colour, alpha=0.25, linewidth=0)
        iqm_axes.plot(x, estimate.point, color=colour, linewidth=1.4, label=label)

    smoothing = f", {smooth}-episode moving average" if smooth > 1 else ""
    _style_curve_axes(mean_axes, f"Mean $\\pm$ 1 standard error over runs{smoothing}")
    _style_curve_axes(iqm_axes, f"IQM over runs, 95% stratified bootstrap CI{smoothing}")
    mean_axes.set_ylabel("return per episode")
    if title:
        figure.suptitle(title)
    return _save(figure, path)


def _style_curve_axes(axes: Axes, heading: str) -> None:
    axes.set_title(heading, fontsize=10)
    axes.set_xlabel("episode")
    axes.grid(True, linewidth=0.4, alpha=0.5)
    axes.legend(loc="best", fontsize=9)
    axes.tick_params(labelleft=True)


def plot_prototypes(
    prototypes: ArrayLike,
    angles: ArrayLike,
    max_range: float,
    path: str | Path,
    *,
    title: str | None = None,
    columns: int | None = None,
) -> Path:
    """Draw the paper's Figure 3: every prototype as a radial laser image, to a PNG.

    Reading ``j`` of a prototype, a range ``r_j`` at bearing ``a_j`` relative to the heading
    (counter-clockwise positive), is drawn at ``(x, y) = (-r_j sin a_j, r_j cos a_j)``: the robot
    sits at the origin (black triangle) with its heading pointing up. The scan's outline is
    drawn over a light fill, with the maximum range as a dotted arc. Panels are numbered by
    unit index.

    Args:
        prototypes: (units, readings) array of ranges, e.g. ``FeatureLearner.prototypes``.
        angles: (readings,) bearings in radians, e.g. ``Sensor.angles``.
        max_range: the sensor's maximum range (``Sensor.max_value``), which scales every panel.
        path: the PNG to write (parent directories are created).
        title: a title over the grid.
        columns: panels per row; by default chosen to make the grid roughly square.

    Returns:
        The path written.
    """
    try:
        protos = np.asarray(prototypes, dtype=np.float64)
        bearings = np.asarray(angles, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SoptaError(f"prototypes: prototypes and angles must be numeric: {exc}") from None
    if protos.ndim != 2 or protos.shape[0] == 0 or protos.shape[1] == 0:
        raise SoptaError(
            f"prototypes: expected a non-empty (units, readings) array, got shape {protos.shape}"
        )
    if bearings.ndim != 1 or bearings.shape[0] != protos.shape[1]:
        raise SoptaError(
            f"prototypes: angles must have shape ({protos.shape[1]},), one bearing per reading, "
            f"got shape {bearings.shape}"
        )
    if not (np.all(np.isfinite(protos)) and np.all(np.isfinite(bearings))):
        raise SoptaError("prototypes: prototypes and angles must be finite (no NaN or inf)")
    if not (isinstance(max_range, (int, float)) and math.isfinite(max_range) and max_range > 0):
        raise SoptaError(f"prototypes: max_range must be a positive number, got {max_range!r}")
    if columns is not None and (isinstance(columns, bool) or columns < 1):
        raise SoptaError(f"prototypes: columns must be a positive integer, got {columns!r}")

    units = protos.shape[0]
    order = np.argsort(bearings, kind="stable")  # draw the outline in bearing order
    bearings = bearings[order]
    ranges = np.clip(protos[:, order], 0.0, max_range)

    # extent of the field of view (the max-range arc and the robot) fixes every panel's limits
    arc = np.linspace(bearings[0], bearings[-1], 181)
    arc_x, arc_y = -max_range * np.sin(arc), max_range * np.cos(arc)
    x_lo, x_hi = min(arc_x.min(), 0.0), max(arc_x.max(), 0.0)
    y_lo, y_hi = min(arc_y.min(), 0.0), max(arc_y.max(), 0.0)
    pad = 0.06 * max_range
    x_lo, x_hi, y_lo, y_hi = x_lo - pad, x_hi + pad, y_lo - pad, y_hi + pad
    aspect = (y_hi - y_lo) / (x_hi - x_lo)

    cols = columns or max(1, math.ceil(math.sqrt(units * aspect)))
    cols = min(cols, units)
    rows = math.ceil(units / cols)
    panel_width = min(1.8, 16.0 / cols)
    width = cols * panel_width
    if title:  # wrapped to the figure's width here, so that the header can make room for it
        title = textwrap.fill(" ".join(title.split()), max(10, int(width * 72 / (0.65 * 12))))
    header = 0.2 + 0.25 * title.count("\n") + 0.3 if title else 0.1
    figure = Figure(figsize=(width, rows * panel_width * aspect + header))
    figure.subplots_adjust(
        left=0.01,
        right=0.99,
        bottom=0.01,
        top=1.0 - header / figure.get_figheight(),
        wspace=0.04,
        hspace=0.04,
    )
    grid = figure.subplots(rows, cols, squeeze=False)
    for unit, axes in enumerate(grid.flat):
        axes.set_xticks([])
        axes.set_yticks([])
        if unit >= units:
            axes.set_axis_off()
            continue
        x = -ranges[unit] * np.sin(bearings)
        y = ranges[unit] * np.cos(bearings)
        axes.fill(np.r_[0.0, x, 0.0], np.r_[0.0, y, 0.0], color="#9ecae1", linewidth=0)
        axes.plot(x, y, color="#08519c", linewidth=0.8)
        axes.plot(arc_x, arc_y, color="0.6", linewidth=0.5, linestyle=":")
        axes.plot([0.0], [0.0], marker="^", color="black", markersize=4)
        axes.text(0.03, 0.97, str(unit), transform=axes.transAxes, ha="left", va="top", fontsize=7)
        axes.set_xlim(x_lo, x_hi)
        axes.set_ylim(y_lo, y_hi)
        axes.set_aspect("equal")
        for spine in axes.spines.values():
            spine.set_linewidth(0.4)
            spine.set_color("0.7")
    if title:
        figure.suptitle(title, y=1.0 - 0.1 / figure.get_figheight(), va="top")
    return _save(figure, path)
