"""The option graph: a run's learned SMDP drawn on the world's map.

Each distinctive state is drawn at the mean position where options ended in it (its size grows
with how often that happened), and each (state, option) -> next state that happened often
enough is an arrow from state to next state whose width grows with its share of the state's
executions, coloured by option. A state whose options often ended where they started (a
self-loop) gets a red ring whose width grows with that share. A route (the states of the greedy
episode) is drawn on top.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._base.state_io import atomic_write_bytes
from .._runtime.causal_map import CausalMap
from .._runtime.interfaces import World

__all__ = ["plot_option_graph"]

_OPTION_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")


def plot_option_graph(
    world: World,
    causal_map: CausalMap,
    option_names: Sequence[str],
    path: str | Path,
    *,
    title: str,
    route: Sequence[int] | None = None,
    min_share: float = 0.1,
    min_count: int = 3,
) -> None:
    """Draw the graph of ``causal_map`` over ``world``'s map into a PNG at ``path``.

    An arrow is drawn for (s, o) -> s' when it happened at least ``min_count`` times and in at
    least ``min_share`` of the executions of (s, o). Raises NotImplementedError when the world
    cannot draw its map.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import FancyArrowPatch

    fig = Figure(figsize=(8.0, 6.0), dpi=100)
    ax = fig.add_subplot(1, 1, 1)
    world.draw(ax)
    positions: dict[int, np.ndarray] = {}
    counts: dict[int, int] = {}
    for s in range(causal_map.n_states):
        poses = causal_map.state_poses(s)
        if poses is not None:
            positions[s] = poses.mean_position
            counts[s] = poses.count
    if not positions:
        ax.set_title(f"{title}\n(no option ended in a distinctive state)", fontsize=9)
        _save(fig, path)
        return
    largest = max(counts.values())
    # arrows first, so that the nodes stay readable on top of them
    for s in positions:
        for o in range(causal_map.n_options):
            outcome = causal_map.outcomes(s, o)
            total = outcome.total
            for s2, n in zip(outcome.next_state.tolist(), outcome.count.tolist(), strict=True):
                share = n / total
                if s2 == s or s2 not in positions or n < min_count or share < min_share:
                    continue
                ax.add_patch(
                    FancyArrowPatch(
                        tuple(positions[s]),
                        tuple(positions[s2]),
                        arrowstyle="-|>",
                        mutation_scale=8,
                        connectionstyle="arc3,rad=0.15",
                        color=_OPTION_COLOURS[o % len(_OPTION_COLOURS)],
                        linewidth=0.4 + 2.6 * share,
                        alpha=0.35 + 0.5 * share,
                        zorder=3,
                    )
                )
    for s, xy in positions.items():
        executions = loops = 0
        for o in range(causal_map.n_options):
            outcome = causal_map.outcomes(s, o)
            executions += outcome.total
            loops += int(outcome.count[outcome.next_state == s].sum())
        size = 12 + 60 * counts[s] / largest
        ax.scatter([xy[0]], [xy[1]], s=size, color="#333333", zorder=4)
        if executions and loops:
            share = loops / executions
            ax.scatter(
                [xy[0]],
                [xy[1]],
                s=size * 3.0,
                facecolors="none",
                edgecolors="#d62728",
                linewidths=0.5 + 3.0 * share,
                zorder=4,
            )
        ax.annotate(
            str(s),
            (float(xy[0]), float(xy[1])),
            fontsize=6,
            xytext=(3, 3),
            textcoords="offset points",
            zorder=5,
        )
    if route:
        steps = [positions[s] for s in route if s in positions]
        if len(steps) > 1:
            line = np.array(steps)
            ax.plot(line[:, 0], line[:, 1], color="#d4a017", linewidth=3.0, alpha=0.9, zorder=6)
    handles = [
        Line2D([0], [0], color=_OPTION_COLOURS[o % len(_OPTION_COLOURS)], label=name)
        for o, name in enumerate(option_names)
    ]
    handles.append(
        Line2D(
            [0],
            [0],
            marker="o",
            color="none",
            markeredgecolor="#d62728",
            markerfacecolor="none",
            label="self-loops",
        )
    )
    if route:
        handles.append(Line2D([0], [0], color="#d4a017", linewidth=3.0, label="greedy route"))
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.1),
        ncol=min(4, len(handles)),
        fontsize=7,
        frameon=False,
    )
    ax.set_title(title, fontsize=9, wrap=True)
    _save(fig, path)


def _save(fig: object, path: str | Path) -> None:
    buffer = io.BytesIO()
    fig.tight_layout()  # type: ignore[attr-defined]
    fig.savefig(buffer, format="png")  # type: ignore[attr-defined]
    atomic_write_bytes(path, buffer.getvalue())
