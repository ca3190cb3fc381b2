"""The paper's claims on the real system (docs/reproduction.md has the full-budget numbers).

The default run checks the central claim at a reduced budget; ``-m slow`` runs the paper's
full experiment (20 runs x 500 episodes, about 5 minutes on 2 cores) and checks every claim
that our reproduction supports."""

from __future__ import annotations

from pathlib import Path

import pytest

from sopta._config import load_experiment
from sopta._experiment import run_experiment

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


@pytest.mark.slow
def test_the_paper_experiment_reproduces(tmp_path: Path) -> None:
    summary = _run(tmp_path)
    options = summary["conditions"]["options"]
    primitive = summary["conditions"]["primitive"]
    assert summary["wall_s"] < 600  # the budget: 10 minutes on this 2-core machine
    # claim 1: higher final return with non-overlapping 95% intervals
    assert options["final_return"]["ci95"][0] > primitive["final_return"]["ci95"][1]
    # the greedy high-level policy solves the task in some runs, in about 10 decisions and
    # hundreds of primitive steps (claim 2 holds only partially: see docs/reproduction.md)
    assert options["greedy"]["reached_goal"] >= 0.2
    assert options["greedy"]["decisions_to_goal"] <= 12
    assert options["greedy"]["steps_to_goal"] >= 250
    assert primitive["greedy"]["reached_goal"] == 0.0
