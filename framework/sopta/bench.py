"""``sopta.bench``: the benchmark harness for ``sopta bench NAME``.

A benchmark plugin returns :class:`BenchRecord` rows from its ``run(quick)``. Throughputs are
measured by :func:`measure`: warm-up calls, then ``repeats`` timed samples, reported as the
median with the spread of the samples (slowest and fastest), so that a noisy machine shows in
the numbers. Every baseline is measured in the same run, and :func:`ratio_record` states the
result as ``value / baseline`` (medians). :func:`machine_load` is what ``sopta bench`` prints
beside the table: the load average before and after the run and the number of cores.
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ._config.records import BenchRecord
from .jobs import available_cores

__all__ = ["BenchRecord", "Rate", "machine_load", "measure", "measure_rate", "ratio_record"]


@dataclass(frozen=True, slots=True)
class Rate:
    """A throughput measured over repeats (items per second).

    Attributes:
        median: the median of the samples: the number a table reports.
        slowest, fastest: the smallest and largest sample: the spread.
        samples: every sample, in the order measured.
    """

    median: float
    slowest: float
    fastest: float
    samples: tuple[float, ...]

    @classmethod
    def of(cls, samples: Sequence[float]) -> Rate:
        """A Rate from per-repeat samples (at least one)."""
        if not samples:
            raise ValueError("a Rate needs at least one sample")
        values = tuple(float(s) for s in samples)
        return cls(statistics.median(values), min(values), max(values), values)


def measure(
    fn: Callable[[], object],
    items_per_call: float,
    *,
    warmup: int = 1,
    repeats: int = 5,
    min_time: float = 0.05,
) -> Rate:
    """Throughput of ``fn`` in items per second over ``repeats`` samples.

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
    return Rate.of(rates)


def measure_rate(
    fn: Callable[[], object],
    items_per_call: float,
    *,
    warmup: int = 1,
    repeats: int = 5,
    min_time: float = 0.05,
) -> float:
    """The median of :func:`measure` (kept for benchmarks that need one number)."""
    return measure(fn, items_per_call, warmup=warmup, repeats=repeats, min_time=min_time).median


def ratio_record(
    name: str,
    value: float | Rate,
    unit: str,
    baseline: str | None = None,
    baseline_value: float | Rate | None = None,
) -> BenchRecord:
    """A BenchRecord with ``ratio = value / baseline_value`` (medians) where a baseline exists;
    a :class:`Rate` also fills in the spread (slowest, fastest sample) and the repeats."""
    number, spread, repeats = _split(value)
    base_number, base_spread, _ = _split(baseline_value)
    ratio = None
    if base_number is not None and number is not None and base_number > 0:
        ratio = number / base_number
    return BenchRecord(
        name=name,
        value=float(number) if number is not None else float("nan"),
        unit=unit,
        baseline=baseline,
        baseline_value=base_number,
        ratio=ratio,
        spread=spread,
        baseline_spread=base_spread,
        repeats=repeats,
    )


def _split(
    value: float | Rate | None,
) -> tuple[float | None, tuple[float, float] | None, int | None]:
    if value is None:
        return None, None, None
    if isinstance(value, Rate):
        return value.median, (value.slowest, value.fastest), len(value.samples)
    return float(value), None, None


def machine_load() -> dict[str, Any]:
    """What else the machine was doing: the 1, 5 and 15 minute load averages (runnable
    processes; above ``cores`` means benchmarks waited for a core) and the usable cores."""
    try:
        one, five, fifteen = os.getloadavg()
    except OSError:  # not available on this platform
        one = five = fifteen = float("nan")
    return {"cores": available_cores(), "load_1m": one, "load_5m": five, "load_15m": fifteen}
