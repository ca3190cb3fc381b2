"""SB3's DQN over sopta's options against sopta's SARSA(lambda), same features, same budget.

For each run r of an experiment's condition (the T-maze's ``options`` of configs/sopta.yaml by
default), both learners get run r's learned features (the same GNG: ``OptionsEnv`` learns them
exactly as ``sopta run`` does) and the same options:

1. sopta's SARSA(lambda), the condition's learner, learns for ``--episodes`` episodes through
   sopta's own loop (``sopta.run_episode``, as ``sopta run`` does), then one greedy episode;
2. Stable-Baselines3's DQN learns in ``sopta.envs.OptionsEnv`` (observation: the winner, which
   SB3 one-hot encodes, i.e. a table; or ``--observation activations``) until it has taken as
   many primitive steps as SARSA took, then one greedy episode from the same start.

Run (numbers in docs/envs.md)::

    .venv/bin/python scripts/sb3_vs_sarsa.py --runs 5 --episodes 300

DQN does not see the initiation sets: it may choose an option its state does not offer
(the env runs it and says so in ``info["available"]``); SARSA chooses among offered options.
DQN discounts per decision (``--dqn-gamma``), SARSA per primitive step (``gamma**k``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def sarsa_run(env: Any, episodes: int, seeds: dict[str, int]) -> dict[str, Any]:
    """sopta's learner over the env's agent, through sopta's own episode loop."""
    import sopta

    agent = env.agent
    rng = np.random.default_rng(seeds["world"])
    start = time.perf_counter()
    records = [sopta.run_episode(agent, rng, episode=e) for e in range(episodes)]
    greedy = sopta.run_episode(agent, np.random.default_rng(seeds["evaluation"]), learn=False)
    return {
        "steps": sum(r.steps for r in records),
        "decisions": sum(r.decisions for r in records),
        "episodes": episodes,
        "goals": sum(r.reached_goal for r in records),
        "greedy_goal": greedy.reached_goal,
        "greedy_steps": greedy.steps,
        "greedy_decisions": greedy.decisions,
        "wall_s": time.perf_counter() - start,
    }


def dqn_run(
    env: Any,
    steps: int,
    decisions: int,
    seed: int,
    seeds: dict[str, int],
    gamma: float,
    explore: float,
) -> dict[str, Any]:
    """SB3's DQN in the env until it has taken ``steps`` primitive steps.

    Its epsilon falls from 1 to 0.02 over the first ``explore * decisions`` decisions (SB3's
    schedule is a fraction of ``total_timesteps``, which is only a cap here: the primitive
    budget ends learning, normally long before ``10 * decisions`` decisions).
    """
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)  # tiny networks: threads only fight over a shared machine

    class PrimitiveBudget(BaseCallback):
        """Stops learning once the options took ``steps`` primitive steps; counts episodes."""

        def __init__(self) -> None:
            super().__init__()
            self.steps = self.episodes = self.goals = self.decisions = 0

        def _on_step(self) -> bool:
            info = self.locals["infos"][0]
            self.steps += int(info["duration"])
            self.decisions += 1
            if self.locals["dones"][0]:
                self.episodes += 1
                # SB3's DummyVecEnv marks a truncation; an episode that ends otherwise ended
                # at the goal
                self.goals += int(not info.get("TimeLimit.truncated", False))
            return self.steps < steps

    budget = PrimitiveBudget()
    horizon = 10 * max(decisions, 1)
    model = DQN(
        "MlpPolicy",
        env,
        learning_rate=1e-3,
        buffer_size=50_000,
        learning_starts=100,
        batch_size=64,
        gamma=gamma,
        train_freq=4,
        target_update_interval=250,
        exploration_fraction=explore / 10,
        exploration_final_eps=0.02,
        seed=seed,
        device="cpu",
    )
    start = time.perf_counter()
    model.learn(total_timesteps=horizon, callback=budget)
    obs, _ = env.reset(seed=seeds["evaluation"])
    decisions, greedy_steps, done, terminated = 0, 0, False, False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(int(action))
        decisions += 1
        greedy_steps = info["episode_steps"]
        done = terminated or truncated
    return {
        "steps": budget.steps,
        "decisions": budget.decisions,
        "episodes": budget.episodes,
        "goals": budget.goals,
        "greedy_goal": bool(terminated),
        "greedy_steps": greedy_steps,
        "greedy_decisions": decisions,
        "wall_s": time.perf_counter() - start,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default=str(ROOT / "configs" / "sopta.yaml"))
    parser.add_argument("--condition", default="options")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seed", type=int, default=None, help="default: the config's seed")
    parser.add_argument("--observation", default="winner", choices=["winner", "activations"])
    parser.add_argument("--dqn-gamma", type=float, default=0.99)
    parser.add_argument(
        "--dqn-explore",
        type=float,
        default=0.5,
        help="DQN's epsilon anneals over this share of SARSA's decisions",
    )
    parser.add_argument("--override", action="append", default=[], help="key=value, repeatable")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    args = parser.parse_args(argv)

    from sopta.envs import OptionsEnv

    rows = []
    for run in range(args.runs):
        common = {
            "condition": args.condition,
            "seed": args.seed,
            "run": run,
            "overrides": tuple(args.override),
        }
        sarsa_env = OptionsEnv(args.config, **common)
        seeds = sarsa_env.seeds
        sarsa = sarsa_run(sarsa_env, args.episodes, seeds)
        dqn_env = OptionsEnv(args.config, observation=args.observation, **common)
        dqn = dqn_run(
            dqn_env,
            sarsa["steps"],
            sarsa["decisions"],
            seeds["learner"],
            seeds,
            args.dqn_gamma,
            args.dqn_explore,
        )
        rows.append({"run": run, "sarsa": sarsa, "dqn": dqn})
        print(f"run {run}: sarsa {sarsa}\n       dqn   {dqn}", file=sys.stderr, flush=True)
    result = {"args": {k: str(v) for k, v in vars(args).items()}, "rows": rows}
    print(table(rows))
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2), encoding="utf-8")
    return result


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| learner | runs | primitive steps (mean) | decisions (mean) | training episodes (mean) | "
        "training episodes at the goal | greedy episode at the goal | greedy decisions "
        "(mean, at the goal) | greedy steps (mean, at the goal) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in ("sarsa", "dqn"):
        results = [row[name] for row in rows]
        goals = [r for r in results if r["greedy_goal"]]

        def mean(key: str, of: list[dict[str, Any]]) -> str:
            return f"{np.mean([r[key] for r in of]):.0f}" if of else "-"

        label = "sopta SARSA(lambda)" if name == "sarsa" else "SB3 DQN"
        lines.append(
            f"| {label} | {len(results)} | {mean('steps', results)} | "
            f"{mean('decisions', results)} | "
            f"{mean('episodes', results)} | "
            f"{sum(r['goals'] for r in results)} of {sum(r['episodes'] for r in results)} | "
            f"{len(goals)} of {len(results)} | {mean('greedy_decisions', goals)} | "
            f"{mean('greedy_steps', goals)} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    main()
