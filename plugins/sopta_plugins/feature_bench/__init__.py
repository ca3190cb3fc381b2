"""Built-in sopta plugin ``feature_bench``: the ``sopta bench features`` benchmark."""

from __future__ import annotations

import sopta

from ._bench import collect_tmaze_scans, measure_feature_learners, run_features_benchmark

__all__ = [
    "collect_tmaze_scans",
    "measure_feature_learners",
    "run_features_benchmark",
    "sopta_benchmarks",
]


@sopta.hookimpl
def sopta_benchmarks() -> list[sopta.BenchmarkSpec]:
    return [
        sopta.BenchmarkSpec(
            name="features",
            run=run_features_benchmark,
            description="GNG/SOM training and winner lookups on 20,000 T-maze scans vs MiniSom",
        )
    ]
