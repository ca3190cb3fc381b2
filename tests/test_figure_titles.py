"""Figure titles are never cut off: a title too wide for its figure wraps onto more lines,
and every figure sopta draws (the core's and the laser world's Figure 5) wraps its titles."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import sopta
from sopta._analysis import figures as _figures
from sopta.figures import fit_titles

LONG = (
    "options (run 12 of 20, the median of the successful runs): greedy episode, 14 decisions "
    "and 1,234 primitive steps from the start pose to the goal in the T-maze"
)


def titles_inside(figure: Figure) -> list[str]:
    """The titles that stick out of the figure after drawing (should be none)."""
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    renderer = canvas.get_renderer()
    box = figure.bbox
    texts = [figure._suptitle] + [a.title for a in figure.axes]  # type: ignore[attr-defined]
    out = []
    for text in texts:
        if text is None or not text.get_text():
            continue
        extent = text.get_window_extent(renderer)
        if extent.x0 < box.x0 - 1 or extent.x1 > box.x1 + 1 or extent.y1 > box.y1 + 1:
            out.append(text.get_text())
    return out


def test_a_long_title_sticks_out_unless_it_is_fitted() -> None:
    def figure() -> Figure:
        fig = Figure(figsize=(4, 3), layout="constrained")
        axes = fig.subplots()
        axes.set_title(LONG)
        fig.suptitle(LONG)
        return fig

    assert len(titles_inside(figure())) == 2  # the failure this guards against is real
    fitted = figure()
    fit_titles(fitted)
    assert titles_inside(fitted) == []
    assert fitted.axes[0].title.get_text().replace("\n", " ") == LONG  # wrapped, not cut


def test_a_short_title_is_left_alone() -> None:
    fig = Figure(figsize=(6, 3))
    fig.subplots().set_title("return per episode")
    fit_titles(fig)
    assert fig.axes[0].title.get_text() == "return per episode"


@pytest.fixture
def saved_figures(monkeypatch: pytest.MonkeyPatch) -> list[Figure]:
    figures: list[Figure] = []
    original = _figures._save

    def capture(figure: Figure, path: Any) -> Path:
        result = original(figure, path)
        figures.append(figure)
        return result

    monkeypatch.setattr(_figures, "_save", capture)
    return figures


def test_the_core_figures_wrap_long_titles(tmp_path: Path, saved_figures: list[Figure]) -> None:
    rng = np.random.default_rng(0)
    _figures.plot_prototypes(
        rng.uniform(1, 8, (6, 180)),
        np.linspace(-1.5, 1.5, 180),
        8.0,
        tmp_path / "p.png",
        title=LONG,
    )
    _figures.plot_learning_curves(
        {"primitive": rng.normal(size=(3, 20)), "options": rng.normal(size=(3, 20))},
        tmp_path / "c.png",
        title=LONG,
    )
    assert len(saved_figures) == 2
    for figure in saved_figures:
        assert titles_inside(figure) == []


def test_figure_5_of_the_laser_world_wraps_its_title(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sopta_plugins.laser_maze import render

    seen: list[Figure] = []
    original = render._figure

    def capture(*args: Any, **kwargs: Any) -> Any:
        fig, ax = original(*args, **kwargs)
        seen.append(fig)
        return fig, ax

    monkeypatch.setattr(render, "_figure", capture)
    registry = sopta.get_registry()
    world = registry.build("world", registry.get("world", "laser_maze").spec.config_model())
    world.reset(np.random.default_rng(0))
    world.render(tmp_path / "f5.png", trajectory=np.array([world.pose]), title=LONG)
    assert (tmp_path / "f5.png").is_file() and len(seen) == 1
    assert titles_inside(seen[0]) == []
