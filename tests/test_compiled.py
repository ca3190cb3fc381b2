"""The compiled episode path gives the numbers of the Python loop, bit for bit (issue 25).

The same config and seed run once with ``compiled: auto`` (every condition below takes the
compiled path, which the test asserts first, so that it cannot pass by running Python twice)
and once with ``compiled: off``; every episode log (all columns but the wall-clock one), every
run's result (values, greedy evaluation, the sha256 of every file it wrote: policy, causal map,
greedy trajectory) and the summary must be the same.
"""

from __future__ import annotations

import copy
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sopta import run_episode
from sopta._config.models import build_models, load_experiment
from sopta._config.registry import get_registry
from sopta._experiment.assembly import build_agent, learn_features, seeds_for
from sopta._experiment.driver import run_experiment
from sopta.compiled import episode_path

pytestmark = pytest.mark.filterwarnings("ignore:random_walk. exploration covered")

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["runs=2", "episodes=12", "agent.explorer.steps=4000", "runner.workers=1"]


#: what holds a wall-clock time: the episode log's sha256 (its wall_s column is compared
#: apart, without it) and the sealed record's
_WALL_CLOCK = ("episode_path", "episodes.csv", "record_sha256")


def _strip_wall(data: Any) -> Any:
    """``data`` without wall-clock times and the path record (the only things that differ)."""
    if isinstance(data, dict):
        return {
            k: _strip_wall(v)
            for k, v in data.items()
            if not k.endswith("wall_s") and k not in _WALL_CLOCK
        }
    if isinstance(data, list):
        return [_strip_wall(v) for v in data]
    return data


def _logs(out: Path) -> dict[str, list[dict[str, str]]]:
    found = {}
    for log in sorted(out.glob("conditions/*/run-*/episodes.csv")):
        with log.open() as handle:
            rows = [
                {k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(handle)
            ]
        found[str(log.relative_to(out))] = rows
    return found


def _results(out: Path) -> dict[str, Any]:
    return {
        str(p.relative_to(out)): json.loads(p.read_text())
        for p in sorted(out.glob("conditions/*/run-*/result.json"))
    }


def _run(config: str, tmp: Path, setting: str, extra: list[str]) -> Path:
    out = tmp / setting
    experiment = load_experiment(ROOT / "configs" / config, [*SMALL, *extra, f"compiled={setting}"])
    run_experiment(experiment, out, quiet=True)
    return out


@pytest.mark.slow
@pytest.mark.parametrize(
    ("config", "extra"),
    [
        ("paper.yaml", []),
        # sopta's agent: learned hill climbing, the initiation rules, a noisy motor
        ("sopta.yaml", ["agent.explorer.steps=6000"]),
    ],
)
def test_both_conditions_give_the_same_numbers_on_both_paths(
    config: str, extra: list[str], tmp_path: Path
) -> None:
    compiled = _run(config, tmp_path, "auto", extra)
    python = _run(config, tmp_path, "off", extra)
    paths = {k: r["episode_path"] for k, r in _results(compiled).items()}
    assert set(paths) and all(p == {"path": "compiled", "reason": None} for p in paths.values())
    assert all(r["episode_path"]["path"] == "interpreted" for r in _results(python).values())
    assert _logs(compiled) == _logs(python)
    assert _strip_wall(_results(compiled)) == _strip_wall(_results(python))
    summary = [json.loads((out / "summary.json").read_text()) for out in (compiled, python)]
    assert _strip_wall(summary[0]) == _strip_wall(summary[1])


def _agent(actions: dict[str, Any], world: dict[str, Any] | None = None) -> Any:
    registry = get_registry()
    models = build_models(registry)
    base = {
        "world": {"type": "laser_maze", "map": "tmaze", **(world or {})},
        "explorer": {"type": "random_walk", "steps": 1500},
        "feature_learner": {"type": "gng", "max_nodes": 12, "insertion_interval": 100},
        "actions": actions,
        "learner": {"type": "sarsa_lambda", "epsilon": 0.3},
    }
    config = models.agent.model_validate(base)
    features, _ = learn_features(config, registry, ROOT, seed=0)
    return lambda: build_agent(
        config, registry, copy.deepcopy(features), config_dir=ROOT, seeds=seeds_for(0, 0)
    )


def _episodes(agent: Any, n: int, **kwargs: Any) -> list[Any]:
    rng = np.random.default_rng(3)
    rows = []
    for e in range(n):
        record = run_episode(agent, rng, episode=e, **kwargs)
        row = record.row()
        row.pop("wall_s")
        rows.append((row, None if record.views is None else record.views))
    return rows


def _same_views(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is b
    return all(
        np.array_equal(getattr(a, f), getattr(b, f))
        for f in ("views", "options", "steps", "observations", "odometry")
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    "actions",
    [
        {"type": "primitive"},
        {
            "type": "options",
            "laws": [
                {"type": "trajectory_following"},
                {"type": "hill_climbing", "forbid_inverse": True, "stop_rule": "negative"},
            ],
            "block_self_loops": True,
            "max_repeats": 2,
        },
    ],
    ids=["primitive", "options-rules"],
)
def test_training_and_greedy_episodes_agree_with_the_views(actions: dict[str, Any]) -> None:
    make = _agent(actions, {"motion_noise": {"translation": 0.05, "rotation": 0.05}})
    python, compiled = make(), make()
    python.compiled = "off"
    assert episode_path(compiled)["path"] == "compiled"
    assert episode_path(python) == {"path": "interpreted", "reason": "forced off (compiled: off)"}
    for kwargs in (
        {"views": True},
        {"learn": False},
        {"views": True, "random_start": True},
    ):
        a, b = _episodes(python, 3, **kwargs), _episodes(compiled, 3, **kwargs)
        assert [r for r, _ in a] == [r for r, _ in b]
        assert all(_same_views(x, y) for (_, x), (_, y) in zip(a, b, strict=True))
    assert np.array_equal(python.learner.q, compiled.learner.q)
    assert np.array_equal(python.world.pose, compiled.world.pose)
    assert np.array_equal(python.world.odometry, compiled.world.odometry)
    assert python.learner._rng.bit_generator.state == compiled.learner._rng.bit_generator.state
    assert np.array_equal(python.causal_map.count, compiled.causal_map.count)
    # a copy makes its own plan: its episodes change the copy, never the original
    q = compiled.learner.q.copy()
    clone = copy.deepcopy(compiled)
    _episodes(clone, 1)
    assert np.array_equal(compiled.learner.q, q)
    assert clone.learner.episodes == compiled.learner.episodes + 1
    assert episode_path(clone)["path"] == "compiled"


def test_a_world_without_a_compiled_form_here_falls_back_and_says_why() -> None:
    make = _agent({"type": "primitive"}, {"laser": {"noise_std": 0.01}})
    agent = make()
    path = episode_path(agent)
    assert path["path"] == "interpreted"
    assert "laser noise" in path["reason"]
    record = run_episode(agent, np.random.default_rng(0))  # the Python loop runs it
    assert record.steps > 0


def test_the_switch_reads_yaml_off_and_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    experiment = load_experiment(ROOT / "configs" / "paper.yaml", ["compiled=off"])
    assert experiment.config.compiled == "off"
    make = _agent({"type": "primitive"})
    agent = make()
    monkeypatch.setenv("SOPTA_COMPILED", "off")
    assert episode_path(agent) == {
        "path": "interpreted",
        "reason": "forced off (SOPTA_COMPILED=off)",
    }
