"""Places from views and odometry: the hybrid Spatial Semantic Hierarchy's answer to aliasing.

Kuipers, Modayil, Beeson, MacMahon and Savelli, "Local metrical and global topological maps in
the Hybrid Spatial Semantic Hierarchy" (ICRA 2004): a local metrical map within a place, a
global topological map of places, and a view that the sensor alone cannot place is told apart
by the motion that led to it. Here a view is the winner of the feature learner at a
distinctive state; the options that end in one view end in a few *basins* metres apart, each
tight (docs/places.md), and the robot's odometry, which the scan cannot give, says which.

A place is a view together with one basin: a cluster of the (corrected) odometry poses where
options that ended in that view ended. The model

* fits the basins of every view on recorded episodes (DP-means with a radius), alternating
  with a filter that re-anchors each episode's odometry at the places it recognises, so that
  the poses it clusters do not carry an episode's whole drift;
* recognises the current place from the view and the corrected odometry (the nearest basin of
  the view), and re-anchors the odometry there (an offset kept over the episode);
* refits on the task's own executions (``PlaceModel.refit``, called by the core every
  ``agent.places_refit_every`` episodes), keeping each basin's place index where a new basin
  lies near an old one, so that what the learner learned at a place stays with it.

The odometry's frame is the episode's start: where every episode starts at one pose (the
T-maze's task), the frames agree across episodes. A task with several starts would need the
start's place first (its view and the first re-anchoring), which this model does not do.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from sopta import (
    FloatArray,
    PlaceModel,
    SoptaError,
    ViewEpisode,
    load_state,
    save_state,
    state_int,
)

from ._kernels import (
    IDENTITY,
    _locate,
    cluster_poses,
    filter_kernel,
    filter_reference,
    pose_distances,
)

__all__ = ["OdometryPlaces"]

_NAME = "odometry"
_KIND = "place_model"


class OdometryPlaces(PlaceModel):
    """A place per (view, basin of the odometry poses where options ended in that view).

    Args:
        n_views: views (the feature learner's units).
        n_options: options.
        radius: metres: a pose farther than this from every basin of its view starts a new
            basin (DP-means' lambda).
        heading_scale: metres per radian of heading difference in the pose distance.
        max_basins: basins (places) per view at most; place ``view * max_basins + slot``.
        min_count: a basin of fewer poses is dissolved into its nearest neighbour.
        anchor_radius: metres: a recognised basin this near re-anchors the odometry.
        anchor_gain: how far (0..1) a re-anchoring moves the corrected pose to the basin.
        fit_iterations: rounds of (filter, cluster) per fit.
        pseudocount: added to every next-view count when predicting.
        refit_window: a refit uses the last this many task episodes (with the exploration
            when ``refit_exploration``).
        refit_exploration: a refit keeps the exploration's episodes beside the task's.
        accelerate: the numba filter (else the plain loop; they agree to rounding).
    """

    uses_odometry: ClassVar[bool] = True

    def __init__(
        self,
        n_views: int,
        n_options: int,
        *,
        radius: float = 1.0,
        heading_scale: float = 0.5,
        max_basins: int = 4,
        min_count: int = 5,
        anchor_radius: float = 0.75,
        anchor_gain: float = 1.0,
        fit_iterations: int = 3,
        pseudocount: float = 0.1,
        refit_window: int = 200,
        refit_exploration: bool = True,
        accelerate: bool = True,
    ) -> None:
        if n_views < 1 or n_options < 1 or max_basins < 1 or min_count < 1:
            raise SoptaError(
                f"odometry places: n_views, n_options, max_basins and min_count must be >= 1, "
                f"got {n_views}, {n_options}, {max_basins}, {min_count}"
            )
        if not (radius > 0 and heading_scale >= 0 and anchor_radius >= 0 and pseudocount > 0):
            raise SoptaError(
                "odometry places: radius and pseudocount must be > 0, heading_scale and "
                f"anchor_radius >= 0, got {radius}, {pseudocount}, {heading_scale}, "
                f"{anchor_radius}"
            )
        if not 0.0 <= anchor_gain <= 1.0:
            raise SoptaError(f"odometry places: anchor_gain must be in [0, 1], got {anchor_gain}")
        self.n_views, self.n_options = int(n_views), int(n_options)
        self.radius, self.heading_scale = float(radius), float(heading_scale)
        self.max_basins, self.min_count = int(max_basins), int(min_count)
        self.anchor_radius, self.anchor_gain = float(anchor_radius), float(anchor_gain)
        self.fit_iterations, self.pseudocount = int(fit_iterations), float(pseudocount)
        self.refit_window, self.refit_exploration = int(refit_window), bool(refit_exploration)
        self.accelerate = bool(accelerate)
        self.centres = np.zeros((self.n_views, self.max_basins, 3))
        self.active = np.zeros((self.n_views, self.max_basins), dtype=bool)
        self.counts = np.zeros((self.n_places, self.n_options, self.n_views))
        self.view_counts = np.zeros((self.n_views, self.n_options, self.n_views))
        self._view, self._place = 0, 0
        self._offset = IDENTITY.copy()
        self.anchorings = 0

    @property
    def n_places(self) -> int:
        return self.n_views * self.max_basins

    # -- recognising the place online -------------------------------------------------------

    def _here(self, view: int, odometry: FloatArray) -> int:
        if not 0 <= view < self.n_views:
            raise SoptaError(f"odometry places: view {view} outside range({self.n_views})")
        odometry = np.asarray(odometry, dtype=np.float64).reshape(3)
        slot, self._offset, anchored = _locate(
            view,
            odometry,
            self._offset,
            self.centres,
            self.active,
            self.heading_scale,
            self.anchor_radius,
            self.anchor_gain,
        )
        self.anchorings += int(anchored)
        self._view, self._place = view, view * self.max_basins + slot
        return self._place

    def reset(self, view: int, observation: FloatArray, odometry: FloatArray = IDENTITY) -> int:
        self._offset = IDENTITY.copy()
        return self._here(int(view), odometry)

    def step(
        self, option: int, view: int, observation: FloatArray, odometry: FloatArray = IDENTITY
    ) -> int:
        return self._here(int(view), odometry)

    @property
    def offset(self) -> FloatArray:
        """The current correction: the corrected pose is ``offset (+) odometry``."""
        return self._offset.copy()

    def predict_views(self, option: int) -> FloatArray:
        row = self.counts[self._place, option]
        if not row.any():  # a place never left by this option: back off to its view
            row = self.view_counts[self._view, option]
        row = row + self.pseudocount
        return np.asarray(row / row.sum())

    # -- fitting ----------------------------------------------------------------------------

    def _filter(self, flat: _Flat) -> tuple[np.ndarray, FloatArray]:
        run = filter_kernel if self.accelerate else filter_reference
        slots, corrected = run(
            flat.views,
            flat.odometry,
            flat.starts,
            self.centres,
            self.active,
            self.heading_scale,
            self.anchor_radius,
            self.anchor_gain,
        )
        return np.asarray(slots, dtype=np.int64), np.asarray(corrected)

    def _cluster(self, flat: _Flat, corrected: FloatArray) -> None:
        """New basins for every view from the corrected poses, each kept in the slot of the
        old basin it lies nearest to (within ``2 * radius``), so place indices stay put."""
        order = np.argsort(flat.views, kind="stable")
        bounds = np.searchsorted(flat.views[order], np.arange(self.n_views + 1))
        for view in range(self.n_views):
            members = order[bounds[view] : bounds[view + 1]]
            old = np.flatnonzero(self.active[view])
            if len(members) == 0:
                continue  # nothing seen: the old basins stand
            centres, _ = cluster_poses(
                corrected[members],
                radius=self.radius,
                heading_scale=self.heading_scale,
                max_basins=self.max_basins,
                min_count=self.min_count,
                start=self.centres[view, old],
            )
            self._assign_slots(view, centres)

    def _assign_slots(self, view: int, centres: FloatArray) -> None:
        old = np.flatnonzero(self.active[view])
        slot_of = np.full(len(centres), -1, dtype=np.int64)
        if len(old):
            d = pose_distances(centres, self.centres[view, old], self.heading_scale)
            # greedy matching, nearest pairs first (ties by index: deterministic)
            for flat_index in np.argsort(d, axis=None, kind="stable"):
                i, j = divmod(int(flat_index), len(old))
                if d[i, j] > 2 * self.radius:
                    break
                if slot_of[i] < 0 and old[j] not in slot_of:
                    slot_of[i] = old[j]
        free = [s for s in range(self.max_basins) if s not in slot_of]
        for unmatched in np.flatnonzero(slot_of < 0).tolist():
            slot_of[unmatched] = free.pop(0)
        self.active[view] = False
        self.active[view, slot_of] = True
        self.centres[view, slot_of] = centres

    def _count(self, flat: _Flat, slots: np.ndarray) -> None:
        places = flat.views * self.max_basins + slots
        self.counts[:] = 0.0
        self.view_counts[:] = 0.0
        leave = flat.leaving
        np.add.at(self.counts, (places[leave], flat.options, flat.views[leave + 1]), 1.0)
        np.add.at(self.view_counts, (flat.views[leave], flat.options, flat.views[leave + 1]), 1.0)

    def _fit(self, episodes: Sequence[ViewEpisode], *, fresh: bool) -> dict[str, Any]:
        flat = _Flat.of(episodes, self.n_views, self.n_options)
        if fresh:
            self.active[:] = False
            self.centres[:] = 0.0
        for _ in range(self.fit_iterations):
            _, corrected = self._filter(flat)
            self._cluster(flat, corrected)
        slots, _ = self._filter(flat)
        self._count(flat, slots)
        basins = self.active.sum(axis=1)
        return {
            "states": len(flat.views),
            "places": int(basins.sum()),
            "views_split": int((basins > 1).sum()),
            "max_basins_used": int(basins.max()),
        }

    def fit(self, episodes: Sequence[ViewEpisode], rng: np.random.Generator) -> dict[str, Any]:
        return self._fit(episodes, fresh=True)

    def refit(
        self,
        explored: Sequence[ViewEpisode],
        task: Sequence[ViewEpisode],
        rng: np.random.Generator,
    ) -> dict[str, Any]:
        """Fit again on the task's own executions (the last ``refit_window`` episodes, beside
        the exploration's when ``refit_exploration``), starting from the current basins."""
        recent = list(task)[-self.refit_window :] if self.refit_window else []
        episodes = [*explored, *recent] if self.refit_exploration else recent
        if not episodes:
            return {"states": 0}
        return self._fit(episodes, fresh=False)

    # -- files ------------------------------------------------------------------------------

    def _meta(self) -> dict[str, Any]:
        return {
            "n_views": self.n_views,
            "n_options": self.n_options,
            "radius": self.radius,
            "heading_scale": self.heading_scale,
            "max_basins": self.max_basins,
            "min_count": self.min_count,
            "anchor_radius": self.anchor_radius,
            "anchor_gain": self.anchor_gain,
            "fit_iterations": self.fit_iterations,
            "pseudocount": self.pseudocount,
            "refit_window": self.refit_window,
            "refit_exploration": self.refit_exploration,
            "accelerate": self.accelerate,
        }

    def save(self, path: str | Path) -> None:
        save_state(
            path,
            kind=_KIND,
            name=_NAME,
            arrays={
                "centres": self.centres,
                "active": self.active,
                "counts": self.counts,
                "view_counts": self.view_counts,
            },
            meta=self._meta(),
        )

    @classmethod
    def load(cls, path: str | Path) -> OdometryPlaces:
        """Read a model written by :meth:`save`; a foreign, corrupted or inconsistent file
        raises SoptaError naming the file and what is wrong."""
        arrays, meta = load_state(path, kind=_KIND, name=_NAME)
        n_views = state_int(meta, "n_views", path, minimum=1)
        n_options = state_int(meta, "n_options", path, minimum=1)
        max_basins = state_int(meta, "max_basins", path, minimum=1)
        if n_views * max_basins * n_options * n_views > 50_000_000:
            raise SoptaError(f"{path}: {_NAME} place model sizes out of range")
        try:
            model = cls(
                n_views,
                n_options,
                radius=float(meta["radius"]),
                heading_scale=float(meta["heading_scale"]),
                max_basins=max_basins,
                min_count=state_int(meta, "min_count", path, minimum=1),
                anchor_radius=float(meta["anchor_radius"]),
                anchor_gain=float(meta["anchor_gain"]),
                fit_iterations=state_int(meta, "fit_iterations", path),
                pseudocount=float(meta["pseudocount"]),
                refit_window=state_int(meta, "refit_window", path),
                refit_exploration=bool(meta["refit_exploration"]),
                accelerate=bool(meta["accelerate"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise SoptaError(f"{path}: {_NAME} metadata is incomplete or invalid ({exc})") from None
        for name in ("centres", "active", "counts", "view_counts"):
            expected, array = getattr(model, name), arrays.get(name)
            if array is None or array.shape != expected.shape or array.dtype != expected.dtype:
                raise SoptaError(f"{path}: {name!r} is missing or has the wrong shape or dtype")
            if array.dtype != bool and not np.all(np.isfinite(array)):
                raise SoptaError(f"{path}: {name!r} holds non-finite values")
            setattr(model, name, np.array(array))
        if model.counts.min() < 0 or model.view_counts.min() < 0:
            raise SoptaError(f"{path}: the odometry place model's counts are negative")
        return model


class _Flat:
    """Recorded episodes end to end: every distinctive state's view and odometry, each
    episode's first state, and per execution the option and the state it left."""

    __slots__ = ("leaving", "odometry", "options", "starts", "views")

    def __init__(
        self,
        views: np.ndarray,
        odometry: FloatArray,
        starts: np.ndarray,
        options: np.ndarray,
        leaving: np.ndarray,
    ) -> None:
        self.views, self.odometry, self.starts = views, odometry, starts
        self.options, self.leaving = options, leaving

    @classmethod
    def of(cls, episodes: Sequence[ViewEpisode], n_views: int, n_options: int) -> _Flat:
        if any(len(e.odometry) != len(e.views) for e in episodes):
            raise SoptaError(
                "odometry places: a recorded episode kept no odometry (ViewEpisode.odometry "
                "is empty)"
            )
        lengths = np.array([len(e.views) for e in episodes], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
        if not episodes:
            empty = np.zeros(0, dtype=np.int64)
            return cls(empty, np.zeros((0, 3)), empty, empty, empty)
        views = np.concatenate([e.views for e in episodes]).astype(np.int64)
        options = np.concatenate([e.options for e in episodes]).astype(np.int64)
        if views.size and (views.min() < 0 or views.max() >= n_views):
            raise SoptaError(f"odometry places: a recorded view lies outside range({n_views})")
        if options.size and (options.min() < 0 or options.max() >= n_options):
            raise SoptaError(f"odometry places: a recorded option lies outside range({n_options})")
        odometry = np.concatenate([e.odometry for e in episodes]).astype(np.float64)
        # the state each execution left: every state but each episode's last
        last = starts + lengths - 1
        leaving = np.setdiff1d(np.arange(len(views)), last)
        return cls(views, np.ascontiguousarray(odometry), starts, options, leaving)
