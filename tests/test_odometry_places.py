"""The ``odometry`` place model: a view split into the basins of the odometry where options
ended in it, recognised from the view and the re-anchored odometry, refitted by the core on
the task's own episodes (PlaceModel.refit, agent.places_refit_every)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sopta import SoptaError, ViewEpisode
from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment
from sopta._runtime.places import WinnerCounts, view_log_likelihood
from sopta.testing import check_place_model
from sopta_plugins.odometry_places import OdometryPlaces, sopta_place_models
from sopta_plugins.odometry_places._kernels import (
    cluster_poses,
    compose,
    filter_kernel,
    filter_reference,
    invert,
)

ROOT = Path(__file__).resolve().parents[1]

#: view 1 is seen at two places 4 m apart: at (2, 0) after option 0 from the start (view 0),
#: at (2, 4) after option 1; option 0 from the first leads to view 2, from the second to view 3
WEST, EAST = np.array([2.0, 0.0, 0.0]), np.array([2.0, 4.0, 0.0])


def _two_basins(repeats: int, seed: int = 0, jitter: float = 0.1) -> list[ViewEpisode]:
    rng = np.random.default_rng(seed)
    episodes = []
    for i in range(repeats):
        first, after = (0, WEST) if i % 2 == 0 else (1, EAST)
        end = after + np.array([1.0, 0.0, 0.0])
        poses = np.stack([np.zeros(3), after, end])
        poses[1:] += rng.normal(0.0, jitter, (2, 3)) * [1, 1, 0.1]
        episodes.append(
            ViewEpisode(
                views=np.array([0, 1, 2 if first == 0 else 3]),
                options=np.array([first, 0]),
                steps=np.ones(2, dtype=np.int64),
                observations=np.zeros((3, 0)),
                odometry=poses,
            )
        )
    return episodes


def test_two_basins_of_one_view_become_two_places_that_predict_their_own_next_view() -> None:
    model = OdometryPlaces(4, 2, radius=1.0, min_count=3, pseudocount=0.01)
    report = model.fit(_two_basins(20), np.random.default_rng(0))
    assert report["views_split"] == 1  # view 1, and only view 1
    centres = model.centres[1, model.active[1]]
    assert len(centres) == 2
    found = sorted(centres[:, 1].tolist())
    assert found == pytest.approx([0.0, 4.0], abs=0.15)  # the two basins, 4 m apart
    model.reset(0, np.zeros(0), np.zeros(3))
    west = model.step(0, 1, np.zeros(0), WEST + np.array([0.2, -0.1, 0.0]))
    assert model.predict_views(0)[2] > 0.95
    model.reset(0, np.zeros(0), np.zeros(3))
    east = model.step(1, 1, np.zeros(0), EAST + np.array([-0.1, 0.2, 0.0]))
    assert model.predict_views(0)[3] > 0.95
    assert west != east and west // model.max_basins == east // model.max_basins == 1
    # the winner's counts cannot tell the two apart: log(2) per execution from view 1 is lost
    held_out = _two_basins(6, seed=1)
    reference = WinnerCounts(4, 2, pseudocount=0.01)
    reference.fit(_two_basins(20), np.random.default_rng(0))
    ours, winner = view_log_likelihood(model, held_out), view_log_likelihood(reference, held_out)
    assert ours is not None and winner is not None and ours > winner + 0.25


def test_a_drifted_odometry_is_re_anchored_at_a_recognised_place() -> None:
    model = OdometryPlaces(4, 2, radius=1.0, min_count=3, anchor_radius=0.75, anchor_gain=1.0)
    model.fit(_two_basins(20, jitter=0.0), np.random.default_rng(0))
    model.reset(0, np.zeros(0), np.zeros(3))
    # the robot is at the west basin, but its odometry has drifted by 0.5 m and 0.1 rad
    drift = np.array([0.3, -0.4, 0.1])
    drifted = compose(drift, WEST)
    model.step(0, 1, np.zeros(0), drifted)
    centre = model.centres[1, model._place % model.max_basins]
    corrected = compose(model.offset, drifted)
    assert corrected == pytest.approx(centre, abs=1e-9)  # snapped back onto the basin
    assert model.anchorings == 2  # the start and the west basin
    # the drift does not carry on: a further metre of odometry is read from the basin
    ahead = compose(drifted, np.array([1.0, 0.0, 0.0]))
    assert compose(model.offset, ahead) == pytest.approx(compose(centre, [1.0, 0.0, 0.0]))


def test_a_basin_too_far_does_not_re_anchor_and_gain_zero_never_does() -> None:
    model = OdometryPlaces(4, 2, radius=1.0, min_count=3, anchor_radius=0.2)
    model.fit(_two_basins(20, jitter=0.0), np.random.default_rng(0))
    model.reset(0, np.zeros(0), np.zeros(3))
    model.step(0, 1, np.zeros(0), WEST + np.array([0.5, 0.0, 0.0]))
    assert model.offset == pytest.approx(np.zeros(3))
    never = OdometryPlaces(4, 2, radius=1.0, min_count=3, anchor_gain=0.0)
    never.fit(_two_basins(20, jitter=0.0), np.random.default_rng(0))
    never.reset(0, np.zeros(0), np.zeros(3))
    never.step(0, 1, np.zeros(0), WEST + np.array([0.1, 0.0, 0.0]))
    assert never.offset == pytest.approx(np.zeros(3)) and never.anchorings == 0


def test_compose_and_invert_are_se2() -> None:
    a = np.array([1.0, -2.0, 0.7])
    assert compose(a, invert(a)) == pytest.approx(np.zeros(3))
    assert compose(np.array([0.0, 0.0, np.pi / 2]), np.array([1.0, 0.0, 0.0])) == pytest.approx(
        [0.0, 1.0, np.pi / 2]
    )


def test_clusters_split_at_the_radius_and_dissolve_small_basins() -> None:
    rng = np.random.default_rng(3)
    blobs = [np.array([0.0, 0.0, 0.0]), np.array([3.0, 0.0, 0.0]), np.array([0.0, 3.0, 0.0])]
    poses = np.concatenate([c + rng.normal(0, 0.1, (30, 3)) * [1, 1, 0.1] for c in blobs])
    lone = np.array([[10.0, 10.0, 0.0]])  # one pose far away: too few to be a place
    centres, labels = cluster_poses(
        np.vstack([poses, lone]), radius=1.0, heading_scale=0.5, max_basins=5, min_count=3
    )
    assert len(centres) == 3 and len(np.unique(labels[:90])) == 3
    centres, _ = cluster_poses(poses, radius=5.0, heading_scale=0.5, max_basins=5, min_count=3)
    assert len(centres) == 1  # all within the radius of one centre
    centres, _ = cluster_poses(poses, radius=1.0, heading_scale=0.5, max_basins=2, min_count=3)
    assert len(centres) == 2  # the cap


def test_the_compiled_filter_agrees_with_the_reference() -> None:
    model = OdometryPlaces(6, 3, min_count=2)
    from sopta._kit.checks.place_model import random_view_episodes

    episodes = random_view_episodes(6, 3, 30, seed=4)
    model.fit(episodes, np.random.default_rng(0))
    views = np.concatenate([e.views for e in episodes])
    odometry = np.concatenate([e.odometry for e in episodes])
    starts = np.cumsum([0] + [len(e.views) for e in episodes[:-1]])
    args = (model.centres, model.active, 0.5, 0.75, 0.6)
    slots, corrected = filter_reference(views, odometry, starts, *args)
    fast_slots, fast_corrected = filter_kernel(views, odometry, starts, *args)
    assert np.array_equal(slots, fast_slots)
    assert np.allclose(corrected, fast_corrected, atol=1e-9)
    assert model.active.sum() > model.n_views  # the ring world's views were split


def test_a_refit_keeps_the_place_indices_of_basins_that_stay() -> None:
    model = OdometryPlaces(4, 2, radius=1.0, min_count=3)
    model.fit(_two_basins(20), np.random.default_rng(0))
    model.reset(0, np.zeros(0), np.zeros(3))
    before = model.step(1, 1, np.zeros(0), EAST)
    moved = _two_basins(40, seed=5)  # the task's own: the same basins, other samples
    report = model.refit([], moved, np.random.default_rng(0))
    assert report["views_split"] == 1
    model.reset(0, np.zeros(0), np.zeros(3))
    assert model.step(1, 1, np.zeros(0), EAST) == before


def test_the_odometry_place_model_conforms_and_refuses_bad_values() -> None:
    [spec] = sopta_place_models()
    check_place_model(spec, {"min_count": 2})
    with pytest.raises(SoptaError, match="anchor_gain"):
        OdometryPlaces(4, 2, anchor_gain=1.5)
    no_odometry = ViewEpisode(
        views=np.array([0, 1]),
        options=np.array([0]),
        steps=np.ones(1, dtype=np.int64),
        observations=np.zeros((2, 0)),
    )
    with pytest.raises(SoptaError, match="kept no odometry"):
        OdometryPlaces(4, 2).fit([no_odometry], np.random.default_rng(0))


def test_an_experiment_refits_the_odometry_places_on_the_task(tmp_path: Path) -> None:
    experiment = load_experiment(
        ROOT / "configs" / "sopta.yaml",
        [
            "runs=1",
            "episodes=6",
            "agent.explorer.steps=3000",
            "agent.places={type: odometry, min_count: 2}",
            "agent.place_exploration_episodes=2",
            "agent.places_refit_every=2",
            "conditions={options: {}}",
        ],
    )
    run_experiment(experiment, tmp_path / "out", quiet=True)
    result = json.loads((tmp_path / "out/conditions/options/run-0/result.json").read_text())
    fit = result["places_fit"]
    # refits after episodes 2 and 4 (not after the last), on the episodes not held out
    assert [r["episode"] for r in fit["refits"]] == [2, 4]
    assert [r["task_episodes"] for r in fit["refits"]] == [2, 4]
    assert fit["refits"][0]["report"]["states"] > 0
    assert result["place_quality"]["view_loglik"] is not None
