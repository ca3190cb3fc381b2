"""The paper's claims on the real system (docs/reproduction.md has the full-budget numbers).

The default run checks the central claim at a reduced budget; ``-m slow`` runs the full
experiments of configs/paper.yaml and configs/sopta.yaml (20 runs x 500 episodes each; 654 to
1,862 s each on 2 shared cores, docs/reproduction.md and docs/places.md) and asserts each claim
as stated: those that do not hold are strict
xfails, so that they are reported as not holding and flagged the day they start to."""

from __future__ import annotations

from pathlib import Path

import pytest

from sopta._config.models import load_experiment
from sopta._experiment.driver import run_experiment

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"


def _run(tmp_path: Path, *overrides: str) -> dict:  # type: ignore[type-arg]
    return run_experiment(load_experiment(PAPER, overrides), tmp_path / "out", quiet=True)


def test_options_beat_primitives_at_reduced_budget(tmp_path: Path) -> None:
    summary = _run(tmp_path, "runs=4", "episodes=150")
    options = summary["conditions"]["options"]["final_return"]
    primitive = summary["conditions"]["primitive"]["final_return"]
    assert options["mean"] > primitive["mean"] + 50.0, (options, primitive)
    # primitives never solve the task at this budget (nor at the full one)
    assert summary["conditions"]["primitive"]["greedy"]["reached_goal"] == 0.0


# -- the full budget (-m slow): each claim as the paper or issue 9 states it ----------------------
SOPTA = PAPER.with_name("sopta.yaml")


@pytest.fixture(scope="module")
def paper_summary(tmp_path_factory: pytest.TempPathFactory) -> dict:  # type: ignore[type-arg]
    return _run_config(PAPER, tmp_path_factory.mktemp("paper"))


@pytest.fixture(scope="module")
def sopta_summary(tmp_path_factory: pytest.TempPathFactory) -> dict:  # type: ignore[type-arg]
    return _run_config(SOPTA, tmp_path_factory.mktemp("sopta"))


def _run_config(config: Path, tmp_path: Path) -> dict:  # type: ignore[type-arg]
    return run_experiment(load_experiment(config, []), tmp_path / "out", quiet=True)


def _claim_1(summary: dict) -> None:  # type: ignore[type-arg]
    # (the wall time, which depends on the machine and its load, is reported in the summary
    # and measured by `sopta bench`, never asserted by a test)
    options = summary["conditions"]["options"]
    primitive = summary["conditions"]["primitive"]
    # claim 1: higher final return with non-overlapping 95% intervals
    assert options["final_return"]["ci95"][0] > primitive["final_return"]["ci95"][1]


def _claim_2_few_decisions(summary: dict) -> None:  # type: ignore[type-arg]
    # the paper: the greedy high-level policy reaches the goal in "as few as 7", "fewer than
    # 10" actions; issue 9's target: a median of at most 10 decisions
    assert summary["conditions"]["options"]["greedy"]["decisions_to_goal"] <= 10


@pytest.mark.slow
def test_the_paper_experiment_reproduces(paper_summary: dict) -> None:  # type: ignore[type-arg]
    _claim_1(paper_summary)
    # the task takes hundreds of primitive steps (the paper: about 300)
    assert paper_summary["conditions"]["options"]["greedy"]["steps_to_goal"] >= 250


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="does not hold for the paper's method: its greedy policy reaches the goal in 5 of 20 "
    "runs (docs/reproduction.md)",
)
def test_the_papers_greedy_policy_solves_the_task_in_nearly_every_run(
    paper_summary: dict,  # type: ignore[type-arg]
) -> None:
    assert paper_summary["conditions"]["options"]["greedy"]["reached_goal"] >= 0.9


@pytest.mark.slow
def test_soptas_agent_meets_issue_9s_greedy_target(sopta_summary: dict) -> None:  # type: ignore[type-arg]
    _claim_1(sopta_summary)
    options = sopta_summary["conditions"]["options"]
    assert options["greedy"]["reached_goal"] >= 0.9  # greedy options reach the goal in >= 90%


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="does not hold since sopta.yaml dropped its privileges: 89% of the last 50 training "
    "episodes reach the goal on seeds 0 and 1 (docs/reproduction.md)",
)
def test_soptas_agent_meets_issue_9s_training_target(sopta_summary: dict) -> None:  # type: ignore[type-arg]
    options = sopta_summary["conditions"]["options"]
    assert options["final_goal_share"] >= 0.9  # >= 90% of the last 50 training episodes


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    reason="does not hold: median 11 decisions for the paper's agent, 16 for sopta's "
    "(docs/reproduction.md)",
)
@pytest.mark.parametrize("config", ["paper", "sopta"])
def test_the_greedy_policy_needs_at_most_10_decisions(
    config: str, request: pytest.FixtureRequest
) -> None:
    _claim_2_few_decisions(request.getfixturevalue(f"{config}_summary"))
