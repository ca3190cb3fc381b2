"""``sopta bench clone_graph``: one Baum-Welch E-step of the clone graph in option executions per
second, numba kernel vs the numpy reference (the baseline, measured in the same run), at the
T-maze's size (40 views, 4 options) with 3 and 10 clones per view."""

from __future__ import annotations

import numpy as np

from sopta.bench import BenchRecord, Rate, measure, ratio_record

from ._kernels import Sequences, e_step, e_step_numpy

__all__ = ["run_clone_graph_benchmark"]

_VIEWS, _OPTIONS = 40, 4


def _episodes(executions: int) -> Sequences:
    """Random episodes of 100 executions (a fixed stream)."""
    rng = np.random.default_rng(0)
    episodes = [
        (rng.integers(_VIEWS, size=101), rng.integers(_OPTIONS, size=100))
        for _ in range(max(executions // 100, 1))
    ]
    return Sequences.from_episodes(episodes, _VIEWS, _OPTIONS)


def _e_steps(seqs: Sequences, n_clones: int, accelerate: bool) -> Rate:
    hidden = _VIEWS * n_clones
    T = np.random.default_rng(1).random((_OPTIONS, hidden, hidden))
    T /= T.sum(axis=2, keepdims=True)
    pi = np.full(hidden, 1.0 / hidden)
    step = e_step if accelerate else e_step_numpy
    return measure(lambda: step(T, pi, seqs, n_clones), seqs.n_transitions, repeats=3)


def run_clone_graph_benchmark(quick: bool) -> list[BenchRecord]:
    seqs = _episodes(500 if quick else 5000)
    records = []
    for n_clones in (3, 10):
        fast = _e_steps(seqs, n_clones, True)
        reference = _e_steps(seqs, n_clones, False)
        records.append(
            ratio_record(
                f"clone_graph E-step, {_VIEWS} views x {n_clones} clones x {_OPTIONS} options "
                "(numba)",
                fast,
                "executions/s",
                "numpy reference",
                reference,
            )
        )
    return records
