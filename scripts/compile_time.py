"""Compile time of the composed episode: first episode with an empty SOPTA_CACHE_DIR
(compiles), then in a fresh process with the cache filled (loads)."""
import copy, sys, time
import numpy as np
from pathlib import Path
from sopta._config.models import build_models
from sopta._config.registry import get_registry
from sopta._experiment.assembly import build_agent, learn_features, seeds_for
from sopta._runtime.agent import run_episode
from sopta._bench.agent import PAPER_AGENT
registry = get_registry(); models = build_models(registry)
for cond in ("primitive", "options"):
    base = {**PAPER_AGENT, "explorer": {"type": "random_walk", "steps": 2000}, "actions": {"type": cond}}
    cfg = models.agent.model_validate(base)
    features, _ = learn_features(cfg, registry, Path.cwd(), seed=0)
    agent = build_agent(cfg, registry, features, config_dir=Path.cwd(), seeds=seeds_for(0, 0))
    rng = np.random.default_rng(1)
    t = time.perf_counter(); r = run_episode(agent, rng); first = time.perf_counter() - t
    t = time.perf_counter(); r2 = run_episode(agent, rng); second = time.perf_counter() - t
    print(f"{cond}: first episode {first:.2f} s ({r.steps} steps), second {second:.3f} s ({r2.steps} steps)")
