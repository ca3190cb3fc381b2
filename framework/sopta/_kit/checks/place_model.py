"""``check_place_model``: the contract of :class:`sopta.PlaceModel`."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from ..._runtime.interfaces import BuildContext
from ..._runtime.places import PlaceModel, ViewEpisode, odometry_arguments
from ._core import Maker, bad_state_files, expect, expect_built, expect_soptaerror

__all__ = ["place_model_checks", "random_view_episodes"]


def random_view_episodes(
    n_views: int, n_options: int, count: int, seed: int, *, dim: int = 3
) -> list[ViewEpisode]:
    """``count`` episodes of a small aliased world: ``n_views`` views over twice as many
    places on a ring, option ``o`` moves ``o + 1`` places on (so the history tells the two
    places of a view apart), with 10% of the views replaced by a random one. The odometry is
    the place's point on a ring of radius 1 m relative to the episode's first place, with
    0.05 m of drift per option."""
    rng = np.random.default_rng(seed)
    episodes = []
    for _ in range(count):
        length = int(rng.integers(5, 30))
        options = rng.integers(0, n_options, length)
        place = np.concatenate([[rng.integers(0, 2 * n_views)], options + 1]).cumsum()
        views = place % (2 * n_views) // 2
        noisy = rng.random(length + 1) < 0.1
        views = np.where(noisy, rng.integers(0, n_views, length + 1), views)
        angle = 2 * np.pi * place / (2 * n_views)
        ring = np.stack([np.cos(angle), np.sin(angle), angle], axis=1)
        odometry = (
            ring
            - ring[0]
            + np.concatenate([np.zeros((1, 3)), rng.normal(0.0, 0.05, (length, 3)).cumsum(axis=0)])
        )
        episodes.append(
            ViewEpisode(
                views=views.astype(np.int64),
                options=options.astype(np.int64),
                steps=rng.integers(1, 50, length),
                observations=rng.normal(size=(length + 1, dim)),
                odometry=odometry,
            )
        )
    return episodes


class _PlaceModelChecks:
    def __init__(self, make: Maker, *, n_views: int, n_options: int, seed: int) -> None:
        self.make = make
        self.context = BuildContext(
            seed=seed, n_states=n_views, n_actions=n_options, observation_size=3
        )
        self.n_views, self.n_options, self.seed = n_views, n_options, seed

    def fresh(self) -> PlaceModel:
        model = self.make(self.context)
        expect_built(model, PlaceModel)
        return model

    def fitted(self) -> PlaceModel:
        model = self.fresh()
        model.fit(self.episodes(), np.random.default_rng(self.seed))
        return model

    def episodes(self) -> list[ViewEpisode]:
        return random_view_episodes(self.n_views, self.n_options, 40, self.seed)

    def trace(self, model: PlaceModel) -> list[tuple[object, ...]]:
        """Places and predictions along a few episodes, as comparable tuples."""
        rows: list[tuple[object, ...]] = []
        for episode in random_view_episodes(self.n_views, self.n_options, 3, self.seed + 1):
            motion = odometry_arguments(model, episode)
            rows.append((model.reset(int(episode.views[0]), episode.observations[0], *motion[0]),))
            for i, option in enumerate(episode.options.tolist()):
                p = np.asarray(model.predict_views(option))
                rows.append((tuple(np.round(p, 9).tolist()),))
                seen = episode.observations[i + 1]
                rows.append((model.step(option, int(episode.views[i + 1]), seen, *motion[i + 1]),))
        return rows

    def places_are_in_range(self) -> None:
        model = self.fitted()
        n = model.n_places
        expect(isinstance(n, int) and n >= 1, f"PlaceModel.n_places is {n!r}, not an int >= 1")
        places = [row[0] for row in self.trace(model) if len(row) == 1 and isinstance(row[0], int)]
        bad = [p for p in places if not 0 <= p < n]
        expect(
            not bad and all(isinstance(p, int) for p in places),
            f"PlaceModel.reset/step returned {bad[:3]} outside range({n}) or not an int",
        )

    def predictions_are_distributions(self) -> None:
        model = self.fitted()
        episode = self.episodes()[0]
        start = odometry_arguments(model, episode)[0]
        model.reset(int(episode.views[0]), episode.observations[0], *start)
        for option in range(self.n_options):
            p = np.asarray(model.predict_views(option), dtype=float)
            expect(
                p.shape == (self.n_views,),
                f"PlaceModel.predict_views({option}) has shape {p.shape}, expected "
                f"({self.n_views},) (one probability per view)",
            )
            expect(
                bool(np.all(np.isfinite(p)) and np.all(p >= 0) and abs(p.sum() - 1) < 1e-6),
                f"PlaceModel.predict_views({option}) is not a probability distribution "
                f"(min {p.min():.3g}, sum {p.sum():.6g})",
            )

    def predicting_changes_nothing(self) -> None:
        model = self.fitted()
        episode = self.episodes()[1]
        start = odometry_arguments(model, episode)[0]
        model.reset(int(episode.views[0]), episode.observations[0], *start)
        first = np.asarray(model.predict_views(0)).copy()
        for option in range(self.n_options):
            model.predict_views(option)
        expect(
            np.array_equal(first, np.asarray(model.predict_views(0))),
            "PlaceModel.predict_views changed what it predicts next: it must change nothing",
        )

    def fit_is_deterministic(self) -> None:
        a, b = self.fitted(), self.fitted()
        expect(
            self.trace(a) == self.trace(b),
            "two place models fitted on the same episodes with the same seed disagree",
        )

    def save_load_round_trip(self) -> None:
        model = self.fitted()
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "places.npz"
            model.save(path)
            loaded = type(model).load(path)  # type: ignore[attr-defined]
        expect(isinstance(loaded, PlaceModel), "PlaceModel.load did not give a PlaceModel")
        expect(
            self.trace(loaded) == self.trace(model),
            "the loaded place model estimates or predicts differently from the saved one",
        )

    def refuses_foreign_files(self) -> None:
        model = self.fitted()
        problems = []
        with tempfile.TemporaryDirectory() as tmp:
            root = Path(tmp)
            good = root / "good.npz"
            model.save(good)
            loader = type(model).load  # type: ignore[attr-defined]
            for what, path in bad_state_files(root, good, foreign_kind="learner"):
                problems.append(
                    expect_soptaerror(partial(loader, path), f"PlaceModel.load({what})")
                )
        found = [p for p in problems if p is not None]
        expect(not found, "; ".join(found))


def place_model_checks(
    make: Maker, *, n_views: int, n_options: int, seed: int
) -> list[tuple[str, Callable[[], None]]]:
    c = _PlaceModelChecks(make, n_views=n_views, n_options=n_options, seed=seed)
    return [
        ("check_place_model_places_are_in_range", c.places_are_in_range),
        ("check_place_model_predictions_are_distributions", c.predictions_are_distributions),
        ("check_place_model_predicting_changes_nothing", c.predicting_changes_nothing),
        ("check_place_model_fit_is_deterministic", c.fit_is_deterministic),
        ("check_place_model_save_load_round_trip", c.save_load_round_trip),
        ("check_place_model_refuses_foreign_files", c.refuses_foreign_files),
    ]
