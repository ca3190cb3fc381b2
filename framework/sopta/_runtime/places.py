"""The topological level of the Spatial Semantic Hierarchy: places that explain views.

The causal level keeps <view, action, view> triples: a *view* is the winner of the feature
learner at a distinctive state, where an option ended. A view is not a place: one view is seen
at several places (aliasing), and one place can show several views. The topological level
"infers places and paths that explain" the causal level's triples, "by abduction" (Kuipers,
AIJ 119, 2000). A :class:`PlaceModel` learns that from recorded episodes of views and options,
estimates the current place online from the history of one episode, and hands the learner and
the causal map a place instead of the raw winner.

Between the features and the learner::

    sensation -> FeatureLearner.winner (the view) -> PlaceModel.step (the place) -> Learner
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .._base.errors import SoptaError
from .interfaces import FloatArray, IntArray

__all__ = ["PlaceModel", "ViewEpisode"]


@dataclass(frozen=True, slots=True, eq=False)
class ViewEpisode:
    """One episode at the causal level: the views at its distinctive states and the options
    taken between them.

    Attributes:
        views: ``(n + 1,)`` the view (winner) where each option started, then the view where
            the last one ended.
        options: ``(n,)`` the option taken from each view.
        steps: ``(n,)`` the primitive steps each option took.
        observations: ``(n + 1, dim)`` the sensation at each of those distinctive states
            (``dim`` may be 0 where they were not kept).
        odometry: ``(n + 1, 3)`` the robot's odometry (``World.odometry``: dead reckoning in
            the frame of the episode's start) at each of those distinctive states, or
            ``(0, 3)`` where it was not kept.
    """

    views: IntArray
    options: IntArray
    steps: IntArray
    observations: FloatArray
    odometry: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        n = len(self.options)
        if len(self.views) != n + 1 or len(self.steps) != n or len(self.observations) != n + 1:
            raise SoptaError(
                f"ViewEpisode: {len(self.views)} views, {n} options, {len(self.steps)} steps "
                f"and {len(self.observations)} observations; expected n + 1, n, n and n + 1"
            )
        shape = np.shape(self.odometry)
        if len(shape) != 2 or shape[1] != 3 or shape[0] not in (0, n + 1):
            raise SoptaError(
                f"ViewEpisode: odometry of shape {shape}; expected ({n + 1}, 3), one (x, y, "
                "theta) per distinctive state, or (0, 3) where none was kept"
            )

    @property
    def executions(self) -> int:
        return len(self.options)


class PlaceModel(ABC):
    """Places that explain the causal level's <view, option, view> triples.

    The core collects :class:`ViewEpisode`\\ s (random options from the world's start, after
    the features are learned; ``agent.places.exploration_episodes``), calls :meth:`fit` once,
    and then, in every episode of the task, :meth:`reset` at its first distinctive state and
    :meth:`step` after every option: the place they return is ``State.winner`` for the learner,
    the initiation rules and the causal map. Hill climbing still climbs the view's unit: the
    control level is unchanged.

    A model that sets :attr:`uses_odometry` is also told where the robot believes it is: the
    core then calls ``reset(view, observation, odometry)`` and ``step(option, view,
    observation, odometry)`` with ``World.odometry`` at that distinctive state (the robot's
    dead reckoning since the episode's start), and its recorded episodes carry
    ``ViewEpisode.odometry``. Nothing else of the world reaches a place model: never the pose.
    """

    #: the core passes the odometry to :meth:`reset` and :meth:`step` (a third argument)
    uses_odometry: ClassVar[bool] = False

    @property
    @abstractmethod
    def n_places(self) -> int:
        """Upper bound on the place indices :meth:`reset` and :meth:`step` return (the
        learner's number of states)."""

    def fit(self, episodes: Sequence[ViewEpisode], rng: np.random.Generator) -> dict[str, Any]:
        """Learn from recorded episodes; returns a JSON-able report. Default: learns nothing."""
        return {}

    @abstractmethod
    def reset(self, view: int, observation: FloatArray) -> int:
        """A new episode starts at ``view``: the place there."""

    @abstractmethod
    def step(self, option: int, view: int, observation: FloatArray) -> int:
        """``option`` ended at ``view``: the current place (filtered from the episode's
        history)."""

    @abstractmethod
    def predict_views(self, option: int) -> FloatArray:
        """``P(next view | the episode's history since reset, option)``: shape ``(n_views,)``,
        non-negative, sums to 1. Changes nothing (the held-out log-likelihood of the place
        quality measure asks it before every :meth:`step`)."""

    def save(self, path: Path) -> None:
        """Write the fitted model (``sopta.save_state``: npz, no pickle)."""
        raise SoptaError(f"{type(self).__name__} cannot be saved")


def view_log_likelihood(
    model: PlaceModel, episodes: Sequence[ViewEpisode], *, floor: float = 1e-6
) -> float | None:
    """Mean natural-log probability per execution that ``model`` gave the next view of
    ``episodes`` (filtering through each one), each probability floored at ``floor`` so
    that one impossible view does not give minus infinity. None without executions."""
    total, count = 0.0, 0
    for episode in episodes:
        motion = odometry_arguments(model, episode)
        model.reset(int(episode.views[0]), episode.observations[0], *motion[0])
        for i, option in enumerate(episode.options.tolist()):
            p = model.predict_views(option)
            total += float(np.log(max(float(p[episode.views[i + 1]]), floor)))
            count += 1
            model.step(
                option, int(episode.views[i + 1]), episode.observations[i + 1], *motion[i + 1]
            )
    return total / count if count else None


def odometry_arguments(model: PlaceModel, episode: ViewEpisode) -> list[tuple[FloatArray, ...]]:
    """Per distinctive state of ``episode``, the extra arguments of ``model.reset`` / ``step``:
    ``(odometry,)`` for a model that uses it (refused when the episode kept none), else ``()``."""
    if not model.uses_odometry:
        return [()] * len(episode.views)
    if len(episode.odometry) != len(episode.views):
        raise SoptaError(
            f"{type(model).__name__} uses odometry, but a recorded episode kept none "
            "(ViewEpisode.odometry is empty)"
        )
    return [(row,) for row in np.asarray(episode.odometry, dtype=np.float64)]


class WinnerCounts(PlaceModel):
    """The paper's state as a place model: the place is the view itself, and the next view is
    predicted from counts of ``(view, option) -> next view`` (first order: no history), with
    ``pseudocount`` added to every view. The place-quality measure's reference."""

    def __init__(self, n_views: int, n_options: int, pseudocount: float = 0.1) -> None:
        if n_views < 1 or n_options < 1 or pseudocount <= 0:
            raise SoptaError(
                f"WinnerCounts: needs n_views, n_options >= 1 and pseudocount > 0, got "
                f"{n_views}, {n_options}, {pseudocount}"
            )
        self.counts = np.zeros((n_views, n_options, n_views))
        self.pseudocount = float(pseudocount)
        self._view = 0

    @property
    def n_places(self) -> int:
        return self.counts.shape[0]

    def fit(self, episodes: Sequence[ViewEpisode], rng: np.random.Generator) -> dict[str, Any]:
        self.counts[:] = 0.0
        for episode in episodes:
            np.add.at(self.counts, (episode.views[:-1], episode.options, episode.views[1:]), 1.0)
        return {"executions": int(self.counts.sum())}

    def reset(self, view: int, observation: FloatArray) -> int:
        self._view = int(view)
        return self._view

    def step(self, option: int, view: int, observation: FloatArray) -> int:
        self._view = int(view)
        return self._view

    def predict_views(self, option: int) -> FloatArray:
        row = self.counts[self._view, option] + self.pseudocount
        return np.asarray(row / row.sum())
