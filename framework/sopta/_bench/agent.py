"""``sopta bench agent``: the full agent step (sense, winner, learner update, act), every
condition of configs/paper.yaml and configs/sopta.yaml, on both episode paths (the compiled
one and the Python loop), on the paper's T-maze.

Baseline, measured in the same run: the world's own step rate (random actions, no features,
no learning), so the ratio shows what the agent layers cost on top of the simulator. The
paper's primitive condition also runs without the causal map (``agent.causal_map: null``),
which shows what recording it costs per decision. The compiled path is timed after one
warm-up episode (the compile, or the load of numba's cache, is reported apart: the first
episode's wall time).

``sopta bench experiment``: configs/paper.yaml end to end (``sopta run``: features, both
conditions, evaluation, figures) on each path, from a fresh results directory.
"""

from __future__ import annotations

import copy
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from .._config.models import build_models, load_experiment
from .._config.records import BenchRecord
from .._config.registry import get_registry
from .._experiment.assembly import build_agent, build_world, learn_features, seeds_for
from .._experiment.driver import run_experiment
from .._experiment.jobs import fit_law, law_key, laws_to_fit, recorder_for
from .._runtime.agent import learned_laws, run_episode
from .._runtime.compiled import episode_path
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

#: the repository's configs (the benchmark runs their conditions)
_CONFIGS = Path(__file__).resolve().parents[3] / "configs"


def _world_rate(world: Any, steps: int, rng: np.random.Generator) -> float:
    actions = rng.integers(0, world.n_actions, size=steps).tolist()
    world.reset(rng)
    start = time.perf_counter()
    for action in actions:
        if world.step(action).done:
            world.reset(rng)
    return steps / (time.perf_counter() - start)


def _conditions(explore_steps: int) -> dict[str, dict[str, Any]]:
    """Each condition's agent config (as data): configs/paper.yaml's and configs/sopta.yaml's,
    with a shorter walk in quick mode, and the paper's primitive one without the causal map.
    sopta.yaml's options agent is taken over the winner (``agent.places: null``): its place
    model is fitted by a run's task job, which a loop benchmark does not have, and runs in
    Python on either path."""
    found: dict[str, dict[str, Any]] = {}
    over_the_winner = {"sopta.yaml": ["agent.places=null", "agent.places_refit_every=null"]}
    for config in ("paper.yaml", "sopta.yaml"):
        overrides = [f"agent.explorer.steps={explore_steps}", *over_the_winner.get(config, [])]
        experiment = load_experiment(_CONFIGS / config, overrides)
        for name, agent in experiment.conditions.items():
            found[f"{config[:-5]} {name}"] = agent.model_dump(mode="json")
    found["paper primitive without causal map"] = {
        **found["paper primitive"],
        "causal_map": None,
    }
    return found


def _prepared(config: dict[str, Any], registry: Any, models: Any, seed: int) -> Any:
    """An agent of ``config`` ready for the task: features learned, learned laws fitted."""
    agent_config = models.agent.model_validate(config)
    laws = laws_to_fit(registry, tuple(config["actions"].get("laws", [])), _CONFIGS, seed)
    recorder = recorder_for(laws)
    features, _ = learn_features(agent_config, registry, _CONFIGS, seed, recorder=recorder)
    agent = build_agent(
        agent_config, registry, copy.deepcopy(features), config_dir=_CONFIGS, seeds=seeds_for(0, 0)
    )
    specs = config["actions"].get("laws", [])
    for index, law in learned_laws(agent.options):
        assert recorder is not None
        fit_law(law, law_key(specs[index]), recorder, agent.features, seed)
    return agent


def _agent_rates(agent: Any, min_steps: int, repeats: int) -> tuple[Rate, Rate, float]:
    episode_rng = np.random.default_rng(1)
    start = time.perf_counter()
    run_episode(agent, episode_rng)  # warm-up: the compile (or numba's cache) for this path
    first = time.perf_counter() - start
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
    return Rate.of(step_rates), Rate.of(decision_rates), first


def run_agent_benchmark(quick: bool) -> list[BenchRecord]:
    registry = get_registry()
    models = build_models(registry)
    explore_steps = 5_000 if quick else 50_000
    min_steps = 4_000 if quick else 40_000
    repeats = 1 if quick else 5
    base = {**PAPER_AGENT, "explorer": {"type": "random_walk", "steps": explore_steps}}
    world = build_world(models.agent.model_validate(base), registry, _CONFIGS)
    rng = np.random.default_rng(0)
    _world_rate(world, 1_000, rng)  # warm-up (compilation)
    world_rate = Rate.of([_world_rate(world, min_steps, rng) for _ in range(repeats)])
    records = [ratio_record("world.step alone (random actions)", world_rate, "steps/s")]
    for condition, config in _conditions(explore_steps).items():
        agent = _prepared(config, registry, models, seed=0)
        for path in ("compiled", "interpreted"):
            agent.compiled = "auto" if path == "compiled" else "off"
            taken = episode_path(agent)
            label = f"{condition}, {taken['path']}"
            if path == "compiled" and taken["path"] != "compiled":
                label += f" ({taken['reason']})"
            steps, decisions, first = _agent_rates(agent, min_steps, repeats)
            records.append(
                ratio_record(
                    f"{label}: primitive steps/s", steps, "steps/s", "world.step alone", world_rate
                )
            )
            records.append(ratio_record(f"{label}: decisions/s", decisions, "decisions/s"))
            if path == "compiled":
                records.append(
                    ratio_record(f"{label}: first episode (compile or cache)", first, "s")
                )
    return records


def run_experiment_benchmark(quick: bool) -> list[BenchRecord]:
    """configs/paper.yaml end to end on each path (quick: 2 runs x 50 episodes); the ratio is
    the Python loop's wall time over the compiled path's (how many times faster)."""
    overrides = ["runs=2", "episodes=50"] if quick else []
    walls: dict[str, float] = {}
    for setting in ("auto", "off"):
        experiment = load_experiment(_CONFIGS / "paper.yaml", [*overrides, f"compiled={setting}"])
        with tempfile.TemporaryDirectory(prefix="sopta-bench-") as tmp:
            start = time.perf_counter()
            run_experiment(experiment, Path(tmp) / "paper", quiet=True)
            walls[setting] = time.perf_counter() - start
    size = "2 runs x 50 episodes" if quick else "20 runs x 500 episodes"
    return [
        ratio_record(f"sopta run configs/paper.yaml ({size}), compiled: auto", walls["auto"], "s"),
        ratio_record(
            f"sopta run configs/paper.yaml ({size}), compiled: off",
            walls["off"],
            "s",
            "compiled: auto",
            walls["auto"],
        ),
    ]
