"""History states: the cheap baseline of the topological level.

A view seen after a given (previous view, option) is often a different place from the same
view seen after another: the previous distinctive state and the option that left it are the
shortest history that can tell aliased places apart. Each context ``(previous view, option,
view)`` seen at least ``min_count`` times in the exploration gets a place of its own (the
``max_contexts`` most frequent); any other view is its own place, as in the paper.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sopta import (
    FloatArray,
    PlaceModel,
    SoptaError,
    ViewEpisode,
    arrays_like,
    load_state,
    save_state,
)

__all__ = ["HistoryPlaces"]

_NAME = "history"


class HistoryPlaces(PlaceModel):
    """Places from the view and the last (view, option) that led to it.

    Args:
        n_views: views (the feature learner's units).
        n_options: options.
        min_count: a context seen fewer times in the fitted episodes is not a place.
        max_contexts: at most this many contexts become places (the most frequent).
        pseudocount: added to every next-view count when predicting.
    """

    def __init__(
        self,
        n_views: int,
        n_options: int,
        *,
        min_count: int = 10,
        max_contexts: int = 200,
        pseudocount: float = 0.1,
    ) -> None:
        self.n_views, self.n_options = int(n_views), int(n_options)
        self.min_count, self.max_contexts = int(min_count), int(max_contexts)
        self.pseudocount = float(pseudocount)
        # context id of (previous view, option, view); -1: not a place of its own
        self.context = np.full((self.n_views, self.n_options, self.n_views), -1, dtype=np.int64)
        self.counts = np.zeros((self.n_places, self.n_options, self.n_views))
        self._view = 0
        self._place = 0

    @property
    def n_places(self) -> int:
        return self.n_views + self.max_contexts

    def _place_of(self, previous: int, option: int, view: int) -> int:
        context = int(self.context[previous, option, view])
        return view if context < 0 else self.n_views + context

    def places_of(self, episode: ViewEpisode) -> np.ndarray:
        """The place of each distinctive state of ``episode`` (``(n + 1,)``)."""
        places = episode.views.copy()
        if episode.executions:
            contexts = self.context[episode.views[:-1], episode.options, episode.views[1:]]
            places[1:] = np.where(contexts < 0, episode.views[1:], self.n_views + contexts)
        return places

    def fit(self, episodes: Sequence[ViewEpisode], rng: np.random.Generator) -> dict[str, Any]:
        seen = np.zeros(self.context.shape, dtype=np.int64)
        for e in episodes:
            np.add.at(seen, (e.views[:-1], e.options, e.views[1:]), 1)
        flat = seen.ravel()
        frequent = np.flatnonzero(flat >= self.min_count)
        # the most frequent first; ties by index, so the fit is deterministic
        frequent = frequent[np.lexsort((frequent, -flat[frequent]))][: self.max_contexts]
        self.context.fill(-1)
        self.context.ravel()[frequent] = np.arange(len(frequent))
        self.counts[:] = 0.0
        for e in episodes:
            places = self.places_of(e)
            np.add.at(self.counts, (places[:-1], e.options, e.views[1:]), 1.0)
        return {"contexts": len(frequent), "places_used": int(len(frequent) + self.n_views)}

    def reset(self, view: int, observation: FloatArray) -> int:
        self._view = self._place = int(view)
        return self._place

    def step(self, option: int, view: int, observation: FloatArray) -> int:
        self._place = self._place_of(self._view, int(option), int(view))
        self._view = int(view)
        return self._place

    def predict_views(self, option: int) -> FloatArray:
        row = self.counts[self._place, option]
        if not row.any():  # a place never left by this option: back off to its view
            row = self.counts[self._view, option]
        row = row + self.pseudocount
        return np.asarray(row / row.sum())

    def save(self, path: str | Path) -> None:
        save_state(
            path,
            kind="place_model",
            name=_NAME,
            arrays={"context": self.context, "counts": self.counts},
            meta={
                "n_views": self.n_views,
                "n_options": self.n_options,
                "min_count": self.min_count,
                "max_contexts": self.max_contexts,
                "pseudocount": self.pseudocount,
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> HistoryPlaces:
        arrays, meta = load_state(path, kind="place_model", name=_NAME)
        try:
            model = cls(
                int(meta["n_views"]),
                int(meta["n_options"]),
                min_count=int(meta["min_count"]),
                max_contexts=int(meta["max_contexts"]),
                pseudocount=float(meta["pseudocount"]),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise SoptaError(f"{path}: history place model metadata is incomplete") from error
        expected = {"context": model.context, "counts": model.counts}
        for name, array in arrays_like(path, arrays, expected, who=_NAME).items():
            setattr(model, name, array)
        if model.context.max() >= model.max_contexts or model.counts.min() < 0:
            raise SoptaError(f"{path}: the history place model's tables are out of range")
        return model
