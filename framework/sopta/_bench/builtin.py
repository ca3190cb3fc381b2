"""Benchmarks the core itself contributes, registered through the same hook as plugins."""

from __future__ import annotations

from .._config.hookspecs import hookimpl
from .._config.records import BenchmarkSpec


@hookimpl
def sopta_benchmarks() -> list[BenchmarkSpec]:
    from .agent import run_agent_benchmark, run_experiment_benchmark

    return [
        BenchmarkSpec(
            name="agent",
            run=run_agent_benchmark,
            description="decisions/s and primitive steps/s of the full agent, every condition "
            "of configs/paper.yaml and configs/sopta.yaml, compiled and interpreted",
        ),
        BenchmarkSpec(
            name="experiment",
            run=run_experiment_benchmark,
            description="configs/paper.yaml end to end (sopta run), compiled and interpreted",
        ),
    ]
