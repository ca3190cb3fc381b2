"""Built-in sopta plugin ``gng``: the Growing Neural Gas feature learner (Fritzke 1995)."""

from __future__ import annotations

import sopta

from ._config import GNGConfig
from ._learner import GrowingNeuralGas

__all__ = ["GNGConfig", "GrowingNeuralGas", "build_gng", "sopta_feature_learners"]


def build_gng(config: GNGConfig, ctx: sopta.BuildContext) -> GrowingNeuralGas:
    """Factory: a fresh network for the world's observation size."""
    if ctx.observation_size is None:
        raise sopta.SoptaError("gng: the build context has no observation_size (input dimension)")
    return GrowingNeuralGas(config, ctx.observation_size)


@sopta.hookimpl
def sopta_feature_learners() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            name="gng",
            factory=build_gng,
            config_model=GNGConfig,
            description="Growing Neural Gas (Fritzke 1995): grows to max_nodes, never anneals",
            load=GrowingNeuralGas.load,
        )
    ]
