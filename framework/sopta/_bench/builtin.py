"""Benchmarks the core itself contributes, registered through the same hook as plugins."""

from __future__ import annotations

from .._config.hookspecs import hookimpl
from .._config.records import BenchmarkSpec


@hookimpl
def sopta_benchmarks() -> list[BenchmarkSpec]:
    from .agent import run_agent_benchmark

    return [
        BenchmarkSpec(
            name="agent",
            run=run_agent_benchmark,
            description="decisions/s and primitive steps/s of the full agent, both conditions",
        )
    ]
