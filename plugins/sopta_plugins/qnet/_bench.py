"""``sopta bench qnet``: decisions per second of the Q-network learner (40 features, 4 options,
the default 64-64 MLP on the CPU), learning on every decision and acting greedily.

Baseline, measured in the same run: the same learning loop with torch's default thread count
(the machine's cores) instead of the learner's default ``num_threads: 1``."""

from __future__ import annotations

import numpy as np

from sopta import BenchRecord, State, measure_rate, ratio_record

from . import QNetConfig

__all__ = ["run_qnet_benchmark"]


def run_qnet_benchmark(quick: bool) -> list[BenchRecord]:
    import torch

    from ._learner import QNetLearner

    count = 20 if quick else 500
    repeats = 3 if quick else 5
    rng = np.random.default_rng(0)
    states = [State(0, -8.0 * rng.random(40)) for _ in range(count)]
    default_threads = torch.get_num_threads()

    def learning_rate(num_threads: int) -> tuple[QNetLearner, float]:
        learner = QNetLearner(
            40, 4, QNetConfig(learning_starts=32, num_threads=num_threads), seed=0
        )
        learner.begin_episode(states[0])
        for _ in range(40):  # fill past learning_starts: every later step trains
            learner.step(0.0, 1, states[0])

        def learn() -> None:
            for state in states:
                learner.step(0.0, 1, state)

        return learner, measure_rate(learn, count, repeats=repeats)

    try:
        _, many = learning_rate(default_threads)
        learner, one = learning_rate(1)
    finally:
        torch.set_num_threads(default_threads)

    def act() -> None:
        for state in states:
            learner.greedy(state)

    return [
        ratio_record(
            "qnet step() with one gradient step per decision (1 thread)",
            one,
            "decisions/s",
            f"torch default ({default_threads} threads)",
            many,
        ),
        ratio_record(
            "qnet greedy() (one forward pass)",
            measure_rate(act, count, repeats=repeats),
            "decisions/s",
        ),
    ]
