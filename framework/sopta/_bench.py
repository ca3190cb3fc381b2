"""The benchmark harness: warm-up, repeats, median. Every baseline is measured in the same run."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

from ._records import BenchRecord

__all__ = ["measure_rate", "ratio_record"]


def measure_rate(
    fn: Callable[[], object],
    items_per_call: float,
    *,
    warmup: int = 1,
    repeats: int = 5,
    min_time: float = 0.05,
) -> float:
    """Median throughput of ``fn`` in items per second.

    ``fn`` is called ``warmup`` times untimed (compilation, caches), then timed ``repeats``
    times; each timed sample loops ``fn`` until ``min_time`` seconds pass, so that fast calls
    are not dominated by timer resolution.
    """
    for _ in range(warmup):
        fn()
    rates = []
    for _ in range(repeats):
        calls = 0
        start = time.perf_counter()
        while True:
            fn()
            calls += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_time:
                break
        rates.append(calls * items_per_call / elapsed)
    return statistics.median(rates)


def ratio_record(
    name: str,
    value: float,
    unit: str,
    baseline: str | None = None,
    baseline_value: float | None = None,
) -> BenchRecord:
    """A BenchRecord with ``ratio = value / baseline_value`` filled in when a baseline exists."""
    ratio = None
    if baseline_value is not None and baseline_value > 0:
        ratio = value / baseline_value
    return BenchRecord(
        name=name,
        value=value,
        unit=unit,
        baseline=baseline,
        baseline_value=baseline_value,
        ratio=ratio,
    )
