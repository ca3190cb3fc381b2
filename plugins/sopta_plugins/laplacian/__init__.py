"""Built-in sopta plugin ``laplacian``: features whose maxima are meant to be places.

An encoding of the scan learned from the exploration walk by the Laplacian's graph-drawing
objective (Wu, Tucker and Nachum 2019), so that distance in it follows how many steps apart two
scans were seen, with a GNG or SOM learned on top of it through the public registry (issue 16,
item 3; docs/features.md, "Features whose maxima are places").
"""

from __future__ import annotations

import sopta

from ._config import LaplacianConfig
from ._encoder import LaplacianEncoder, fit_laplacian_encoder
from ._learner import LaplacianFeatures

__all__ = [
    "LaplacianConfig",
    "LaplacianEncoder",
    "LaplacianFeatures",
    "build_laplacian",
    "fit_laplacian_encoder",
    "sopta_feature_learners",
]


def build_laplacian(config: LaplacianConfig, ctx: sopta.BuildContext) -> LaplacianFeatures:
    """Factory: a fresh encoder and quantizer for the world's observation size."""
    if ctx.observation_size is None:
        raise sopta.SoptaError(
            "laplacian: the build context has no observation_size (input dimension)"
        )
    return LaplacianFeatures(config, ctx.observation_size, ctx.seed)


@sopta.hookimpl
def sopta_feature_learners() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            name="laplacian",
            factory=build_laplacian,
            config_model=LaplacianConfig,
            description="a GNG or SOM over a graph-drawing (Laplacian) encoding of the scan "
            "learned from the walk: distance follows the walk's temporal distance",
            load=LaplacianFeatures.load,
        )
    ]
