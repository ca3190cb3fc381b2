"""Built-in sopta plugin ``scan_places``: ``scan_clusters``, places recognised from the scan at
a distinctive state alone (clusters of the exploration's scans), without history
(docs/places.md).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec, ConfigError

from ._clusters import ScanClusters, kmeans

__all__ = ["ScanClusters", "ScanClustersConfig", "kmeans"]


class ScanClustersConfig(ComponentConfig):
    """Config of ``scan_clusters``: k-means of the scans at distinctive states."""

    type: Literal["scan_clusters"] = Field("scan_clusters", description="component type")
    places: int = Field(120, ge=1, le=10_000, description="clusters: the learner's states")
    pseudocount: float = Field(
        0.1, gt=0, le=1000, description="added to every next-view count when predicting"
    )


def build_scan_clusters(config: ScanClustersConfig, ctx: BuildContext) -> ScanClusters:
    if ctx.n_states is None or ctx.n_actions is None or ctx.observation_size is None:
        raise ConfigError(
            "scan_clusters needs the number of views and options and the sensation size "
            "(BuildContext.n_states, .n_actions, .observation_size), got "
            f"{ctx.n_states}, {ctx.n_actions}, {ctx.observation_size}"
        )
    return ScanClusters(
        ctx.n_states,
        ctx.n_actions,
        ctx.observation_size,
        places=config.places,
        pseudocount=config.pseudocount,
    )


@sopta.hookimpl
def sopta_place_models() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="scan_clusters",
            factory=build_scan_clusters,
            config_model=ScanClustersConfig,
            description="a place per cluster of the scans at distinctive states (no history)",
            load=ScanClusters.load,
        )
    ]
