"""More than one greedy episode per run (``evaluation.greedy_episodes``), from the world's
start or from random starts (a teleport: a privilege of the evaluation), and the summary's
share of greedy episodes reaching the goal with its interval over runs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import sopta
from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment
from sopta._experiment.summary import _aggregate, format_summary

pytestmark = pytest.mark.filterwarnings("ignore:random_walk. exploration covered")

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs" / "paper.yaml"
SMALL = [
    "runs=2",
    "episodes=6",
    "agent.explorer.steps=3000",
    "agent.world.max_steps=300",
    "runner.workers=1",
]


def _results(out: Path, condition: str) -> list[dict]:  # type: ignore[type-arg]
    files = sorted((out / "conditions" / condition).glob("run-*/result.json"))
    return [json.loads(f.read_text()) for f in files]


def _greedy_files(out: Path, condition: str) -> list[dict]:  # type: ignore[type-arg]
    files = sorted((out / "conditions" / condition).glob("run-*/greedy.json"))
    return [json.loads(f.read_text()) for f in files]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[dict, Path]]:  # type: ignore[type-arg]
    """The same small experiment with one greedy episode, three from the start and three from
    random starts."""
    root = tmp_path_factory.mktemp("greedy")
    variants = {
        "one": [],
        "start": ["evaluation.greedy_episodes=3"],
        "random": ["evaluation.greedy_episodes=3", "evaluation.greedy_starts=random"],
    }
    return {
        name: (
            run_experiment(load_experiment(PAPER, [*SMALL, *extra]), root / name, quiet=True),
            root / name,
        )
        for name, extra in variants.items()
    }


def test_greedy_episodes_change_no_training_number_and_keep_the_first_episode(
    runs: dict[str, tuple[dict, Path]],  # type: ignore[type-arg]
) -> None:
    (one, one_out), (three, three_out) = runs["one"], runs["start"]
    for condition in ("primitive", "options"):
        assert (
            one["conditions"][condition]["final_returns"]
            == three["conditions"][condition]["final_returns"]
        )
        # the first greedy episode is the one a single greedy episode was: same numbers, same
        # recorded trajectory
        assert [r["greedy"] for r in _results(one_out, condition)] == [
            r["greedy"] for r in _results(three_out, condition)
        ]
        assert _greedy_files(one_out, condition) == _greedy_files(three_out, condition)
        for result in _results(three_out, condition):
            evaluation = result["greedy_episodes"]
            assert evaluation["starts"] == "start" and len(evaluation["episodes"]) == 3
            assert evaluation["episodes"][0] == result["greedy"]
        for result in _results(one_out, condition):
            assert len(result["greedy_episodes"]["episodes"]) == 1


def test_the_summary_reports_the_share_of_greedy_episodes_and_its_interval_over_runs(
    runs: dict[str, tuple[dict, Path]],  # type: ignore[type-arg]
) -> None:
    for variant in ("start", "random"):
        summary, out = runs[variant]
        for condition, entry in summary["conditions"].items():
            shares = [
                np.mean([e["reached_goal"] for e in r["greedy_episodes"]["episodes"]])
                for r in _results(out, condition)
            ]
            greedy = entry["greedy"]
            assert greedy["episodes_per_run"] == 3 and greedy["starts"] == variant
            assert greedy["goal_shares"] == pytest.approx(shares)
            assert greedy["goal_share"]["mean"] == pytest.approx(np.mean(shares))
        assert "of 3 greedy episodes per run" in format_summary(summary)
    # one greedy episode: the summary says nothing new
    assert "greedy episodes per run" not in format_summary(runs["one"][0])


def test_random_starts_teleport_the_robot_and_are_seeded(
    runs: dict[str, tuple[dict, Path]],  # type: ignore[type-arg]
    tmp_path: Path,
) -> None:
    _, start_out = runs["start"]
    summary, random_out = runs["random"]
    experiment = load_experiment(PAPER, SMALL)
    world = sopta.get_registry().build(
        "world",
        experiment.conditions["primitive"].world,
        sopta.BuildContext(config_dir=PAPER.parent, seed=0),
    )
    world.reset(np.random.default_rng(0))
    start = world.pose[:2]
    for condition in ("primitive", "options"):
        from_start = [g["trajectory"][0][:2] for g in _greedy_files(start_out, condition)]
        from_random = [g["trajectory"][0][:2] for g in _greedy_files(random_out, condition)]
        assert all(np.allclose(p, start) for p in from_start)
        assert not any(np.allclose(p, start) for p in from_random)
        assert from_random[0] != from_random[1]  # each run draws its own
    again = run_experiment(
        load_experiment(
            PAPER, [*SMALL, "evaluation.greedy_episodes=3", "evaluation.greedy_starts=random"]
        ),
        tmp_path / "again",
        quiet=True,
    )
    assert {k: v for k, v in again.items() if k != "wall_s"} == {
        k: v for k, v in summary.items() if k != "wall_s"
    }


def test_the_interval_is_students_t_over_runs_clipped_to_zero_and_one() -> None:
    def record(reached: list[bool]) -> dict:  # type: ignore[type-arg]
        episodes = [{"reached_goal": r, "decisions": 5, "steps": 9, "ret": 0.0} for r in reached]
        return {
            "episodes": 10,
            "peeks": 0.0,
            "final_return": 1.0,
            "final_goal_share": 0.0,
            "greedy_curve": None,
            "greedy": episodes[0],
            "greedy_episodes": {"starts": "random", "episodes": episodes},
        }

    half_reached = [True, True, False, False]
    runs = [[True, False, False, False], [True, True, True, False], *[half_reached] * 4]
    greedy = _aggregate([record(r) for r in runs])["greedy"]
    shares = [0.25, 0.75, 0.5, 0.5, 0.5, 0.5]
    half = stats.t.ppf(0.975, 5) * np.std(shares, ddof=1) / math.sqrt(6)
    assert greedy["goal_shares"] == shares
    assert greedy["goal_share"]["mean"] == pytest.approx(0.5)
    assert greedy["goal_share"]["ci95"] == pytest.approx([0.5 - half, 0.5 + half])
    assert greedy["reached_goal"] == 1.0  # every run's first greedy episode reached it
    near_one = _aggregate([record([True] * 4), record([True] * 3 + [False])])["greedy"]
    assert near_one["goal_share"]["ci95"][1] == 1.0  # t's upper bound is above 1: clipped
    assert near_one["goal_share"]["ci95"][0] < 0.875


def test_with_feature_sets_the_interval_is_over_the_sets_not_the_runs() -> None:
    # feature_sets: 3 of 6 runs: runs 0-1 share set 0, 2-3 set 1, 4-5 set 2; the runs that
    # share a set are not independent, so the interval is t over the 3 set means (2 df)
    def record(reached: list[bool]) -> dict:  # type: ignore[type-arg]
        episodes = [{"reached_goal": r, "decisions": 5, "steps": 9, "ret": 0.0} for r in reached]
        return {
            "episodes": 10,
            "peeks": 0.0,
            "final_return": float(len(episodes)),
            "final_goal_share": 0.0,
            "greedy_curve": None,
            "greedy": episodes[0],
            "greedy_episodes": {"starts": "random", "episodes": episodes},
        }

    two, three = [True, True, False, False], [True, True, True, False]
    records = [record(r) for r in (two, two, three, three, two, three)]
    pooled = _aggregate(records, clusters=3)["greedy"]["goal_share"]
    set_means = [0.5, 0.75, 0.625]
    half = stats.t.ppf(0.975, 2) * np.std(set_means, ddof=1) / math.sqrt(3)
    centre = float(np.mean(set_means))
    assert pooled["mean"] == pytest.approx(centre)
    assert pooled["ci95"] == pytest.approx([centre - half, centre + half])  # inside [0, 1]
    assert (pooled["interval_over"], pooled["independent_units"]) == ("feature sets", 3)
    # wider than the interval that treats the 6 runs as independent
    naive = _aggregate(records)["greedy"]["goal_share"]
    assert naive["interval_over"] == "runs"
    assert pooled["ci95"][0] < naive["ci95"][0]


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("evaluation.greedy_episodes=0", "evaluation.greedy_episodes: Input should be greater"),
        ("evaluation.greedy_episodes=5000", "evaluation.greedy_episodes: Input should be less"),
        ("evaluation.greedy_starts=sideways", "evaluation.greedy_starts: Input should be"),
    ],
)
def test_bad_greedy_settings_are_located(override: str, fragment: str) -> None:
    with pytest.raises(sopta.ConfigError, match=fragment) as info:
        load_experiment(PAPER, [override])
    assert f"<command line '{override}'>" in str(info.value)


def test_greedy_episodes_without_greedy_is_refused() -> None:
    with pytest.raises(sopta.ConfigError, match="greedy_episodes: 3 with greedy: false"):
        load_experiment(PAPER, ["evaluation.greedy=false", "evaluation.greedy_episodes=3"])
