"""Built-in sopta plugin ``som``: the Kohonen self-organizing map feature learner."""

from __future__ import annotations

import sopta

from ._config import SOMConfig
from ._learner import SelfOrganizingMap

__all__ = ["SOMConfig", "SelfOrganizingMap", "build_som", "sopta_feature_learners"]


def build_som(config: SOMConfig, ctx: sopta.BuildContext) -> SelfOrganizingMap:
    """Factory: a fresh map for the world's observation size, seeded from the context."""
    if ctx.observation_size is None:
        raise sopta.SoptaError("som: the build context has no observation_size (input dimension)")
    return SelfOrganizingMap(config, ctx.observation_size, seed=ctx.seed)


@sopta.hookimpl
def sopta_feature_learners() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            name="som",
            factory=build_som,
            config_model=SOMConfig,
            description="Kohonen SOM: rectangular/hexagonal lattice, annealed on a schedule",
            load=SelfOrganizingMap.load,
        )
    ]
