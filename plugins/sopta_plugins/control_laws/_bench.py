"""``sopta bench hill_climbing``: the hill-climbing gradient step (4 lookahead scans of 180
readings against one prototype), numba kernel vs the numpy reference (the baseline, measured in
the same run). The world's lookahead itself (ray casting) is not included: see
``sopta bench agent`` for the full option."""

from __future__ import annotations

import numpy as np

from sopta.bench import BenchRecord, measure, ratio_record

from ._laws import _climb_direction, activation_gradients

__all__ = ["run_hill_climbing_benchmark"]


def run_hill_climbing_benchmark(quick: bool) -> list[BenchRecord]:
    rng = np.random.default_rng(0)
    batch = 200 if quick else 2000
    rows = [rng.random((5, 180)) * 8.0 for _ in range(batch)]
    prototype = rng.random(180) * 8.0

    def fast() -> None:
        for r in rows:
            _climb_direction(r, prototype)

    def reference() -> None:
        for r in rows:
            gradients = activation_gradients(r, prototype)
            best = int(np.argmax(gradients))
            float(gradients[best])

    repeats = 3 if quick else 5
    return [
        ratio_record(
            "hill-climbing gradients, 4 actions x 180 readings (numba)",
            measure(fast, batch, repeats=repeats),
            "evaluations/s",
            "numpy reference",
            measure(reference, batch, repeats=repeats),
        )
    ]
