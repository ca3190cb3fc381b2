"""``sopta bench sarsa``: SMDP SARSA(lambda) decisions per second, numba kernel vs the numpy
reference (the baseline, measured in the same run)."""

from __future__ import annotations

import numpy as np

from sopta import State
from sopta.bench import BenchRecord, Rate, measure, ratio_record

from ._learner import SarsaLambda

__all__ = ["run_sarsa_benchmark"]


def _decisions(n_states: int, accelerate: bool, count: int) -> Rate:
    """Decisions/s of ``step`` over a fixed random stream of winners (lambda 0.9, replacing)."""
    learner = SarsaLambda(n_states, 4, seed=0, accelerate=accelerate)
    rng = np.random.default_rng(0)
    empty = np.zeros(0)
    states = [State(int(w), empty) for w in rng.integers(0, n_states, count)]
    rewards = [float(r) for r in np.where(rng.random(count) < 0.05, -5.0, 0.0)]
    learner.begin_episode(states[0])

    def run() -> None:
        step = learner.step
        for state, reward in zip(states, rewards, strict=True):
            step(reward, 1, state)

    return measure(run, count, repeats=3 if count < 5000 else 5)


def run_sarsa_benchmark(quick: bool) -> list[BenchRecord]:
    count = 1000 if quick else 20_000
    records = []
    for n_states in (40, 1000):
        fast = _decisions(n_states, True, count)
        reference = _decisions(n_states, False, count)
        records.append(
            ratio_record(
                f"sarsa step, {n_states} states x 4 options (numba)",
                fast,
                "decisions/s",
                "numpy reference",
                reference,
            )
        )
    return records
