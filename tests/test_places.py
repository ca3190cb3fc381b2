"""The topological level: sopta.PlaceModel, the built-in ``history`` place model, the place
quality measure, and a real experiment whose learner sees places."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import sopta
from sopta import SoptaError, ViewEpisode
from sopta._analysis.places import place_quality, split_held_out
from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment
from sopta._runtime.places import WinnerCounts, view_log_likelihood
from sopta.testing import check_place_model
from sopta_plugins.history_places import HistoryPlaces, sopta_place_models

ROOT = Path(__file__).resolve().parents[1]


def _episode(views: list[int], options: list[int]) -> ViewEpisode:
    return ViewEpisode(
        views=np.array(views),
        options=np.array(options),
        steps=np.ones(len(options), dtype=np.int64),
        observations=np.zeros((len(views), 0)),
    )


def aliased_corridor(repeats: int) -> list[ViewEpisode]:
    """Two places show view 1: the one after view 0 (option 0 leads on to view 2), the one
    after view 3 (option 0 leads on to view 4). Only the history tells them apart."""
    return [_episode([0, 1, 2], [0, 0]), _episode([3, 1, 4], [0, 0])] * repeats


def test_a_view_episode_refuses_mismatched_lengths() -> None:
    with pytest.raises(SoptaError, match="expected n \\+ 1, n, n and n \\+ 1"):
        _episode([0, 1], [0, 0])


def test_winner_counts_predict_the_next_view_from_counts() -> None:
    model = WinnerCounts(n_views=5, n_options=1, pseudocount=0.5)
    model.fit(aliased_corridor(4), np.random.default_rng(0))
    model.reset(1, np.zeros(0))
    p = model.predict_views(0)
    # 4 times 1 -> 2 and 4 times 1 -> 4, plus 0.5 on each of 5 views: (4.5, ..)/10.5
    assert p[2] == pytest.approx(4.5 / 10.5) and p[4] == pytest.approx(4.5 / 10.5)
    assert p.sum() == pytest.approx(1.0)


def test_history_places_tell_the_aliased_places_apart_and_predict_better() -> None:
    model = HistoryPlaces(5, 1, min_count=2, max_contexts=10, pseudocount=0.01)
    model.fit(aliased_corridor(5), np.random.default_rng(0))
    model.reset(0, np.zeros(0))
    after_0 = model.step(0, 1, np.zeros(0))
    assert model.predict_views(0)[2] > 0.99
    model.reset(3, np.zeros(0))
    after_3 = model.step(0, 1, np.zeros(0))
    assert model.predict_views(0)[4] > 0.99
    assert after_0 != after_3 and min(after_0, after_3) >= 5  # places of their own, not view 1
    held_out = aliased_corridor(2)
    reference = WinnerCounts(5, 1, pseudocount=0.01)
    reference.fit(aliased_corridor(5), np.random.default_rng(0))
    history, first_order = (view_log_likelihood(m, held_out) for m in (model, reference))
    assert history is not None and first_order is not None
    assert history > first_order + 0.3  # log(2) of the aliased view's next view is won back


def test_a_context_seen_too_rarely_is_no_place() -> None:
    model = HistoryPlaces(5, 1, min_count=6, max_contexts=10)
    report = model.fit(aliased_corridor(5), np.random.default_rng(0))
    assert report["contexts"] == 0
    model.reset(0, np.zeros(0))
    assert model.step(0, 1, np.zeros(0)) == 1  # the view itself


def test_the_history_place_model_conforms() -> None:
    [spec] = sopta_place_models()
    check_place_model(spec, {"min_count": 2})


def test_the_kit_catches_a_place_model_that_predicts_no_distribution() -> None:
    class Broken(sopta.PlaceModel):
        n_places = 3

        def reset(self, view: int, observation: np.ndarray) -> int:
            return view

        def step(self, option: int, view: int, observation: np.ndarray) -> int:
            return view + 10  # outside range(n_places)

        def predict_views(self, option: int) -> np.ndarray:
            return np.ones(6)  # sums to 6

    results = check_place_model(lambda ctx: Broken(), on_fail="return")
    failed = {r.check for r in results if r.status == "failed"}
    assert "check_place_model_places_are_in_range" in failed
    assert "check_place_model_predictions_are_distributions" in failed


def test_place_quality_holds_out_every_fifth_episode() -> None:
    episodes = aliased_corridor(5)  # 10 episodes: 4 and 9 are held out
    fit, held = split_held_out(episodes)
    assert len(fit) == 8 and len(held) == 2
    quality = place_quality(None, episodes, n_views=5, n_options=1)
    assert quality["held_out_executions"] == 4
    # the first-order model cannot tell the two places of view 1 apart: log(1/2) on those
    assert quality["view_loglik"] == pytest.approx(quality["view_loglik_winner"])
    assert -0.5 < quality["view_loglik"] < -0.3


def test_an_experiment_over_places_fits_them_and_reports_place_quality(tmp_path: Path) -> None:
    experiment = load_experiment(
        ROOT / "configs" / "sopta.yaml",
        [
            "runs=1",
            "episodes=5",  # episode 4 is held out
            "agent.explorer.steps=3000",
            "agent.explorer.restart_every=300",
            "agent.places={type: scan_clusters, places: 8}",
            "agent.place_exploration_episodes=2",
            "conditions={options: {}}",
        ],
    )
    run_experiment(experiment, tmp_path / "out", quiet=True)
    result = json.loads((tmp_path / "out/conditions/options/run-0/result.json").read_text())
    fit = result["places_fit"]
    # a place model that reads the sensations: the held-out episodes must carry them too
    assert fit["episodes"] == 2 and fit["executions"] > 0 and fit["places_used"] >= 2
    quality = result["place_quality"]
    assert quality["view_loglik"] is not None and quality["view_loglik"] <= 0
    assert set(quality) >= {"position_spread_m", "heading_spread_deg", "top_next_share"}
    # the learner's table covers the 8 places, not the 40 views
    policy = sopta.load_state(tmp_path / "out/conditions/options/run-0/policy.npz", kind="learner")
    assert any(a.shape[0] == 8 for a in policy[0].values() if a.ndim >= 1)


def test_scan_clusters_recognise_a_place_from_its_scan_without_history() -> None:
    from sopta_plugins.scan_places import ScanClusters, kmeans

    rng = np.random.default_rng(0)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    points = np.concatenate([c + rng.normal(scale=0.1, size=(50, 2)) for c in centres])
    found = kmeans(points, 3, np.random.default_rng(1))
    assert np.allclose(np.sort(found[:, 0] + 3 * found[:, 1]), [0.0, 10.0, 30.0], atol=0.1)
    # one view (0) at three places; option 0 leads from each place to view 1, 2 or 3
    episodes = [
        ViewEpisode(
            views=np.array([0, 1 + j]),
            options=np.array([0]),
            steps=np.array([3]),
            observations=np.stack([centres[j], centres[j] + 0.05]),
        )
        for j in range(3)
        for _ in range(4)
    ]
    model = ScanClusters(4, 1, 2, places=3, pseudocount=0.01)
    model.fit(episodes, np.random.default_rng(2))
    for j in range(3):
        place = model.reset(0, centres[j] + 0.02)
        assert model.predict_views(0)[1 + j] > 0.9, j
        assert place == model.step(0, 0, centres[j])  # the same scan: the same place


def test_scan_clusters_conform_and_refuse_too_few_scans() -> None:
    from sopta_plugins.scan_places import ScanClusters
    from sopta_plugins.scan_places import sopta_place_models as scan_models

    [spec] = scan_models()
    check_place_model(spec, {"places": 5})
    from sopta._kit.checks.place_model import random_view_episodes

    few = random_view_episodes(6, 3, 1, seed=0)[:1]  # at most 30 scans
    with pytest.raises(SoptaError, match="cannot make 50 places"):
        ScanClusters(6, 3, 3, places=50).fit(few, np.random.default_rng(0))
    with pytest.raises(SoptaError, match="no episodes"):
        ScanClusters(6, 3, 3, places=5).fit([], np.random.default_rng(0))
