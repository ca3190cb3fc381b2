"""``sopta.figures``: helpers for plugins that draw figures (a world's ``render``, say).

:func:`fit_titles` wraps every title that would not fit the figure's width onto as many lines
as it needs, so that a long title (a condition name, a run label, counts) is never cut off at
the figure's edge; call it after setting the titles and before the layout is computed
(``tight_layout`` or a constrained layout then makes room for the extra lines).
"""

from __future__ import annotations

import textwrap

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text

__all__ = ["fit_titles"]

#: share of the figure's width a title may use
_USABLE = 0.96


def fit_titles(figure: Figure) -> None:
    """Wrap the suptitle and every axes title of ``figure`` that is wider than the figure."""
    if not isinstance(figure.canvas, FigureCanvasAgg):
        FigureCanvasAgg(figure)  # a renderer to measure text with
    renderer = figure.canvas.get_renderer()  # type: ignore[attr-defined]
    available = figure.bbox.width * _USABLE
    texts: list[Text] = []
    if getattr(figure, "_suptitle", None) is not None:
        texts.append(figure._suptitle)  # type: ignore[attr-defined]
    for axes in figure.axes:
        texts += [axes.title, axes._left_title, axes._right_title]  # type: ignore[attr-defined]
    for text in texts:
        raw = text.get_text()
        if not raw:
            continue
        one_line = " ".join(raw.split())
        text.set_text(one_line)
        width = text.get_window_extent(renderer).width
        if width <= available:
            continue
        chars = max(10, int(len(one_line) * available / width))
        while chars > 10:
            text.set_text(textwrap.fill(one_line, chars))
            if text.get_window_extent(renderer).width <= available:
                break
            chars -= 2
