"""Built-in sopta plugin ``odometry_places``: ``odometry``, places from the view and the
robot's odometry (the hybrid SSH's local metrical map at a view; docs/places.md, "Places from
views and odometry").
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec, ConfigError

from ._model import OdometryPlaces

__all__ = ["OdometryPlaces", "OdometryPlacesConfig"]


class OdometryPlacesConfig(ComponentConfig):
    """Config of ``odometry``: a place per (view, basin of the odometry where options ended in
    it), recognised from the view and the re-anchored odometry."""

    type: Literal["odometry"] = Field("odometry", description="component type")
    radius: float = Field(
        1.0,
        gt=0,
        le=100,
        description="metres: a pose farther from every basin of its view "
        "starts a new basin (DP-means)",
    )
    heading_scale: float = Field(
        0.5,
        ge=0,
        le=100,
        description="metres per radian of heading difference in the pose distance",
    )
    max_basins: int = Field(4, ge=1, le=64, description="places per view at most")
    min_count: int = Field(
        5, ge=1, le=100_000, description="a basin of fewer poses joins its nearest neighbour"
    )
    anchor_radius: float = Field(
        0.75,
        ge=0,
        le=100,
        description="metres: a recognised basin this near re-anchors the odometry",
    )
    anchor_gain: float = Field(
        1.0,
        ge=0,
        le=1,
        description="how far a re-anchoring moves the corrected pose to the "
        "basin's centre (0: never re-anchor)",
    )
    fit_iterations: int = Field(3, ge=1, le=100, description="rounds of (filter, cluster) per fit")
    pseudocount: float = Field(
        0.1, gt=0, le=1000, description="added to every next-view count when predicting"
    )
    refit_window: int = Field(
        200, ge=0, le=1_000_000, description="a refit uses the last this many task episodes"
    )
    refit_exploration: bool = Field(
        True, description="a refit keeps the exploration's episodes beside the task's"
    )
    accelerate: bool = Field(
        True, description="numba filter (else the plain loop; the same places)"
    )


def build_odometry(config: OdometryPlacesConfig, ctx: BuildContext) -> OdometryPlaces:
    if ctx.n_states is None or ctx.n_actions is None:
        raise ConfigError(
            "odometry needs the number of views and options (BuildContext.n_states and "
            f".n_actions), got {ctx.n_states} and {ctx.n_actions}"
        )
    return OdometryPlaces(
        ctx.n_states,
        ctx.n_actions,
        radius=config.radius,
        heading_scale=config.heading_scale,
        max_basins=config.max_basins,
        min_count=config.min_count,
        anchor_radius=config.anchor_radius,
        anchor_gain=config.anchor_gain,
        fit_iterations=config.fit_iterations,
        pseudocount=config.pseudocount,
        refit_window=config.refit_window,
        refit_exploration=config.refit_exploration,
        accelerate=config.accelerate,
    )


@sopta.hookimpl
def sopta_place_models() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="odometry",
            factory=build_odometry,
            config_model=OdometryPlacesConfig,
            description="a place per (view, basin of the re-anchored odometry where options "
            "ended in it)",
            load=OdometryPlaces.load,
        )
    ]
