"""``sopta bench agent``: the full agent step, both conditions, on the T-maze."""

from __future__ import annotations

from ._errors import SoptaError
from ._records import BenchRecord


def run_agent_benchmark(quick: bool) -> list[BenchRecord]:
    raise SoptaError("the agent benchmark is not implemented yet")
