"""``sopta bench agent``: the full agent step (sense, winner, learner update, act), both
conditions, on the paper's T-maze with the paper's feature learner and learner.

Baseline, measured in the same run: the world's own step rate (random actions, no features,
no learning), so the ratio shows what the agent layers cost on top of the simulator. The
primitive condition also runs without the causal map (``agent.causal_map: null``), which shows
what recording it costs per decision.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .._config.models import build_models
from .._config.records import BenchRecord
from .._config.registry import get_registry
from .._experiment.assembly import build_agent, build_world, learn_features, seeds_for
from .._runtime.agent import run_episode
from ..bench import Rate, ratio_record

#: the paper's agent (configs/paper.yaml states the same values)
PAPER_AGENT: dict[str, Any] = {
    "world": {"type": "laser_maze", "map": "tmaze"},
    "explorer": {"type": "random_walk"},
    "feature_learner": {
        "type": "gng",
        "eps_b": 0.05,
        "eps_n": 0.0006,
        "insertion_interval": 200,
        "max_edge_age": 100,
        "max_nodes": 40,
    },
    "actions": {"type": "options"},
    "learner": {"type": "sarsa_lambda"},
}


def _world_rate(world: Any, steps: int, rng: np.random.Generator) -> float:
    actions = rng.integers(0, world.n_actions, size=steps).tolist()
    world.reset(rng)
    start = time.perf_counter()
    for action in actions:
        if world.step(action).done:
            world.reset(rng)
    return steps / (time.perf_counter() - start)


def run_agent_benchmark(quick: bool) -> list[BenchRecord]:
    registry = get_registry()
    models = build_models(registry)
    explore_steps = 5_000 if quick else 50_000
    min_steps = 4_000 if quick else 40_000
    repeats = 1 if quick else 5
    base = {**PAPER_AGENT, "explorer": {"type": "random_walk", "steps": explore_steps}}
    config_dir = Path.cwd()
    agent_config = models.agent.model_validate(base)
    features, _ = learn_features(agent_config, registry, config_dir, seed=0)
    world = build_world(agent_config, registry, config_dir)
    rng = np.random.default_rng(0)
    _world_rate(world, 1_000, rng)  # warm-up (compilation)
    world_rate = Rate.of([_world_rate(world, min_steps, rng) for _ in range(repeats)])
    records = [ratio_record("world.step alone (random actions)", world_rate, "steps/s")]
    # the primitive condition once more without recording the causal map (agent.causal_map:
    # null): what the recording costs a loop that decides on every step
    variants: dict[str, dict[str, Any]] = {
        "primitive": {"actions": {"type": "primitive"}},
        "primitive without causal map": {"actions": {"type": "primitive"}, "causal_map": None},
        "options": {"actions": {"type": "options"}},
    }
    for condition, changes in variants.items():
        config = models.agent.model_validate({**base, **changes})
        agent = build_agent(
            config, registry, features, config_dir=config_dir, seeds=seeds_for(0, 0)
        )
        episode_rng = np.random.default_rng(1)
        run_episode(agent, episode_rng)  # warm-up
        step_rates, decision_rates = [], []
        for _ in range(repeats):
            steps = decisions = 0
            start = time.perf_counter()
            while steps < min_steps:
                record = run_episode(agent, episode_rng)
                steps += record.steps
                decisions += record.decisions
            elapsed = time.perf_counter() - start
            step_rates.append(steps / elapsed)
            decision_rates.append(decisions / elapsed)
        records.append(
            ratio_record(
                f"{condition}: primitive steps/s (full agent)",
                Rate.of(step_rates),
                "steps/s",
                "world.step alone",
                world_rate,
            )
        )
        records.append(
            ratio_record(f"{condition}: decisions/s", Rate.of(decision_rates), "decisions/s")
        )
    return records
