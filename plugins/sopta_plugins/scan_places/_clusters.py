"""Places recognised from the scan alone: the last step of Kuipers and Beeson's bootstrap.

"Bootstrap learning for place recognition" (AAAI 2002) clusters the scans seen at distinctive
states, tells aliased ones apart with the map, and then trains a classifier from the raw scan
to the places, so that the robot recognises a place without history. With an 8 m laser in a
10 m x 6 m maze the scan itself nearly determines the pose, so here the places are clusters of
the scans at distinctive states themselves (k-means, Lloyd's algorithm, k-means++ seeding),
finer than the feature learner's views, and the classifier is the nearest cluster centre.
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

__all__ = ["ScanClusters", "kmeans"]

_NAME = "scan_clusters"


def kmeans(
    points: FloatArray, k: int, rng: np.random.Generator, iterations: int = 50
) -> FloatArray:
    """``k`` centres of ``points`` (k-means++ seeding, then Lloyd's iterations, vectorised)."""
    n = len(points)
    if n < k:
        raise SoptaError(f"scan_clusters: {n} scans cannot make {k} places")
    squared = (points**2).sum(axis=1)
    centres = np.empty((k, points.shape[1]))
    centres[0] = points[rng.integers(n)]
    nearest = squared - 2 * points @ centres[0] + centres[0] @ centres[0]
    for j in range(1, k):
        weights = np.maximum(nearest, 0.0)
        total = weights.sum()
        pick = rng.choice(n, p=weights / total) if total > 0 else rng.integers(n)
        centres[j] = points[pick]
        nearest = np.minimum(nearest, squared - 2 * points @ centres[j] + centres[j] @ centres[j])
    for _ in range(iterations):
        label = _nearest(points, centres)
        sums = np.zeros_like(centres)
        np.add.at(sums, label, points)
        counts = np.bincount(label, minlength=k)
        moved = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], centres)
        if np.allclose(moved, centres):
            break
        centres = moved
    return centres


def _nearest(points: FloatArray, centres: FloatArray) -> np.ndarray:
    distances = (points**2).sum(axis=1)[:, None] - 2 * points @ centres.T + (centres**2).sum(axis=1)
    return np.argmin(distances, axis=1)


class ScanClusters(PlaceModel):
    """A place per cluster of the scans at distinctive states; the place of a scan is its
    nearest centre, whatever the history.

    Args:
        n_views: views (the feature learner's units), for the next-view prediction.
        n_options: options.
        places: clusters (the learner's states).
        pseudocount: added to every next-view count when predicting.
    """

    def __init__(
        self, n_views: int, n_options: int, dim: int, *, places: int = 120, pseudocount: float = 0.1
    ) -> None:
        self.n_views, self.n_options, self.dim = int(n_views), int(n_options), int(dim)
        self.places, self.pseudocount = int(places), float(pseudocount)
        self.centres = np.zeros((self.places, self.dim))
        self.counts = np.zeros((self.places, self.n_options, self.n_views))
        self._place = 0

    @property
    def n_places(self) -> int:
        return self.places

    def recognise(self, observations: FloatArray) -> np.ndarray:
        return _nearest(np.atleast_2d(observations), self.centres)

    def fit(self, episodes: Sequence[ViewEpisode], rng: np.random.Generator) -> dict[str, Any]:
        if not episodes:
            raise SoptaError("scan_clusters: no episodes to find places in")
        scans = np.concatenate([e.observations for e in episodes])
        if scans.ndim != 2 or scans.shape[1] != self.dim:
            raise SoptaError(
                f"scan_clusters: the episodes' sensations have shape {scans.shape[1:]}, "
                f"expected ({self.dim},)"
            )
        self.centres = kmeans(scans, self.places, rng)
        self.counts[:] = 0.0
        for e in episodes:
            place = self.recognise(e.observations)
            np.add.at(self.counts, (place[:-1], e.options, e.views[1:]), 1.0)
        used = len(np.unique(self.recognise(scans)))
        return {"scans": len(scans), "places_used": used}

    def reset(self, view: int, observation: FloatArray) -> int:
        self._place = int(self.recognise(observation)[0])
        return self._place

    def step(self, option: int, view: int, observation: FloatArray) -> int:
        return self.reset(view, observation)

    def predict_views(self, option: int) -> FloatArray:
        row = self.counts[self._place, option] + self.pseudocount
        return np.asarray(row / row.sum())

    def save(self, path: str | Path) -> None:
        save_state(
            path,
            kind="place_model",
            name=_NAME,
            arrays={"centres": self.centres, "counts": self.counts},
            meta={
                "n_views": self.n_views,
                "n_options": self.n_options,
                "dim": self.dim,
                "places": self.places,
                "pseudocount": self.pseudocount,
            },
        )

    @classmethod
    def load(cls, path: str | Path) -> ScanClusters:
        arrays, meta = load_state(path, kind="place_model", name=_NAME)
        try:
            model = cls(
                int(meta["n_views"]),
                int(meta["n_options"]),
                int(meta["dim"]),
                places=int(meta["places"]),
                pseudocount=float(meta["pseudocount"]),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise SoptaError(f"{path}: scan_clusters metadata is incomplete") from error
        expected = {"centres": model.centres, "counts": model.counts}
        for name, array in arrays_like(path, arrays, expected, who=_NAME).items():
            setattr(model, name, array)
        if model.counts.min() < 0:
            raise SoptaError(f"{path}: scan_clusters counts are negative")
        return model
