"""What the shipped configs promise in their comments and in the docs, held by tests.

configs/sopta.yaml says it uses only what a robot has: learned hill climbing (no lookahead),
one exploration walk without restarts (no teleports). Every config under configs/ loads.
"""

from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sopta._config.models import load_experiment
from sopta._experiment import jobs
from sopta._experiment.driver import run_experiment
from sopta_plugins.laser_maze.world import LaserMazeWorld

pytestmark = pytest.mark.filterwarnings("ignore:random_walk. exploration covered")

ROOT = Path(__file__).resolve().parents[1]
SOPTA = ROOT / "configs" / "sopta.yaml"
CONFIGS = sorted(
    [*(ROOT / "configs").glob("*.yaml"), *(ROOT / "configs" / "ablations").glob("*.yaml")]
)


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: str(p.relative_to(ROOT / "configs")))
def test_every_shipped_config_loads(path: Path) -> None:
    experiment = load_experiment(path)
    assert experiment.conditions, f"{path}: no condition"
    for name, agent in experiment.conditions.items():
        assert agent.model_dump(mode="json"), f"{path}: condition {name} resolves to nothing"


def test_sopta_yaml_resolves_to_an_agent_without_privileges() -> None:
    experiment = load_experiment(SOPTA)
    options = experiment.conditions["options"].model_dump(mode="json")
    # one plain walk from the start: no restarts, which teleport the robot
    assert options["explorer"]["restart_every"] is None
    # trajectory following, then hill climbing on gradients predicted from the sensation
    laws = options["actions"]["laws"]
    assert [law["type"] for law in laws] == ["trajectory_following", "learned_hill_climbing"]
    # no law looks ahead (hill_climbing's and compound_hill_climbing's default mode does)
    assert all(law.get("mode", "none") != "lookahead" for law in laws)
    for agent in experiment.conditions.values():
        data = agent.model_dump(mode="json")
        assert data["explorer"]["restart_every"] is None
    # the evaluation may teleport (random greedy starts); sopta.yaml's does not
    assert experiment.config.evaluation.greedy_starts == "start"


class Privileges:
    """Counts the laser world's privileged calls (lookahead, placing the robot, random starts)
    while the real world runs on; not while the feature report probes the features at random
    free poses of a world of its own (a diagnostic, docs/experiments.md)."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.calls: Counter[str] = Counter()
        self.probing = False
        for name in ("peek", "place", "sample_free_pose"):
            monkeypatch.setattr(LaserMazeWorld, name, self._counted(name))
        reset = LaserMazeWorld.reset

        def counted_reset(world: Any, rng: np.random.Generator, **kwargs: Any) -> Any:
            if kwargs.get("random_start") and not self.probing:
                self.calls["reset(random_start=True)"] += 1
            return reset(world, rng, **kwargs)

        monkeypatch.setattr(LaserMazeWorld, "reset", counted_reset)
        probe = jobs.feature_quality

        def uncounted_probe(*args: Any, **kwargs: Any) -> Any:
            self.probing = True
            try:
                return probe(*args, **kwargs)
            finally:
                self.probing = False

        monkeypatch.setattr(jobs, "feature_quality", uncounted_probe)

    def _counted(self, name: str) -> Any:
        original = getattr(LaserMazeWorld, name)

        def counted(world: Any, *args: Any, **kwargs: Any) -> Any:
            if not self.probing:
                self.calls[name] += 1
            return original(world, *args, **kwargs)

        return counted


def test_a_tiny_sopta_run_records_zero_peeks_and_zero_teleports(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    privileges = Privileges(monkeypatch)
    experiment = load_experiment(
        SOPTA,
        [
            "runs=1",
            "episodes=2",
            "agent.explorer.steps=2000",
            "agent.world.max_steps=200",
            "runner.workers=1",  # every job in this process, where the world is counted
            "conditions.primitive=null",
        ],
    )
    out = tmp_path / "out"
    run_experiment(experiment, out, quiet=True)
    run = out / "conditions" / "options" / "run-0"
    with (run / "episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and all(int(row["peeks"]) == 0 for row in rows)
    assert json.loads((run / "greedy.json").read_text())["peeks"] == 0
    (report,) = [json.loads(p.read_text()) for p in (out / "features").glob("*/set-0.json")]
    assert report["restarts"] == 0
    # and the world itself was never asked to look ahead or to move the robot by magic
    assert privileges.calls == Counter(), dict(privileges.calls)
