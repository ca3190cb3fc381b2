"""Built-in sopta plugin ``random_walk``: the exploration phase that trains the features."""

from __future__ import annotations

import sopta

from ._explorer import LowCoverageWarning, RandomWalkConfig, RandomWalkExplorer

__all__ = [
    "LowCoverageWarning",
    "RandomWalkConfig",
    "RandomWalkExplorer",
    "build_random_walk",
    "sopta_explorers",
]


def build_random_walk(config: RandomWalkConfig, ctx: sopta.BuildContext) -> RandomWalkExplorer:
    """Factory (the walk's randomness comes from the generator passed to ``explore``)."""
    return RandomWalkExplorer(config)


@sopta.hookimpl
def sopta_explorers() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            name="random_walk",
            factory=build_random_walk,
            config_model=RandomWalkConfig,
            description="random walk with held actions and restarts at random free poses",
        )
    ]
