"""sopta plugin ``ssh_anchor``: the Spatial Semantic Hierarchy's hand-made distinctive states,
the anchor sopta's learned places are measured against (docs/places.md, "The SSH anchor").

* ``ssh_path`` (a control law): "follow the path leaving in direction d", the option's
  primitive naming d: turn to face it, follow the corridor's midline until the local topology
  of free space changes, then hill-climb on a distinctiveness measure to an isolated point.
* ``ssh_places`` (a place model): the learner's state is the local topology at that point
  (which ways are open), told apart by the robot's odometry where it looks the same.

Both read only the robot's scan, bumper, motion commands and odometry; never the pose.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec, ConfigError

from ._laws import DistinctivenessClimb, MidlineFollowing, PathFollowing, TopologyChange
from ._places import TopologyPlaces, topology_signature
from ._scan import FIELDS, ScanGeometry, summarise, summarise_reference

__all__ = [
    "FIELDS",
    "DistinctivenessClimb",
    "MidlineFollowing",
    "PathFollowing",
    "PathFollowingConfig",
    "ScanGeometry",
    "TopologyChange",
    "TopologyPlaces",
    "TopologyPlacesConfig",
    "summarise",
    "summarise_reference",
    "topology_signature",
]


class PathFollowingConfig(ComponentConfig):
    """Config of ``ssh_path``: follow the path leaving in the option's direction to the next
    distinctive state (the SSH's path following, then hill climbing)."""

    type: Literal["ssh_path"] = "ssh_path"
    step_m: float = Field(
        0.025,
        gt=0.0,
        le=1.0,
        description="nominal translation of one 'ahead' (m): the robot's "
        "own motion command, what its odometry integrates",
    )
    turn_deg: float = Field(
        9.0, gt=0.0, le=90.0, description="nominal turn of one 'left' or 'right' (degrees)"
    )
    open_factor: float = Field(
        2.0,
        gt=1.0,
        le=10.0,
        description="a side or the way ahead is open beyond this many "
        "times the corridor's half-width",
    )
    gain_deg_per_m: float = Field(
        90.0,
        ge=0.0,
        le=1000.0,
        description="midline: heading towards the midline per metre "
        "of lateral error (degrees per m)",
    )
    max_heading_deg: float = Field(
        18.0, ge=0.0, le=80.0, description="midline: the most heading towards the midline"
    )
    leave_steps: int = Field(
        200, ge=1, le=100_000, description="cap on steps to leave a distinctive state"
    )
    follow_steps: int = Field(400, ge=1, le=100_000, description="cap on steps of path following")
    climb_steps: int = Field(100, ge=1, le=100_000, description="cap on hill-climbing moves")
    accelerate: bool = Field(
        True, description="numba scan kernel (true) or the numpy reference (false)"
    )


class TopologyPlacesConfig(ComponentConfig):
    """Config of ``ssh_places``: a place per local topology (open ways) at a distinctive state,
    told apart by the odometry."""

    type: Literal["ssh_places"] = "ssh_places"
    max_places: int = Field(64, ge=8, le=100_000, description="the most places: learner states")
    open_factor: float = Field(
        2.0, gt=1.0, le=10.0, description="a way is open beyond this many times the nearest wall"
    )
    separation_m: float = Field(
        1.0,
        gt=0.0,
        le=1000.0,
        description="places of one signature and heading nearer than "
        "this in the odometry are one place (m)",
    )
    use_odometry: bool = Field(
        True,
        description="tell same-looking places apart by the odometry (false: the topology alone)",
    )
    fov_deg: float = Field(180.0, gt=0.0, le=360.0, description="the scan's field of view")
    pseudocount: float = Field(
        0.1, gt=0, le=1000, description="added to every next-view count when predicting"
    )


def build_path_following(config: PathFollowingConfig, ctx: BuildContext) -> PathFollowing:
    return PathFollowing(
        step_m=config.step_m,
        turn_deg=config.turn_deg,
        open_factor=config.open_factor,
        gain_deg_per_m=config.gain_deg_per_m,
        max_heading_deg=config.max_heading_deg,
        leave_steps=config.leave_steps,
        follow_steps=config.follow_steps,
        climb_steps=config.climb_steps,
        accelerate=config.accelerate,
    )


def build_topology_places(config: TopologyPlacesConfig, ctx: BuildContext) -> TopologyPlaces:
    if ctx.n_states is None or ctx.n_actions is None or ctx.observation_size is None:
        raise ConfigError(
            "ssh_places needs the number of views and options and the scan's length "
            "(BuildContext.n_states, .n_actions, .observation_size), got "
            f"{ctx.n_states}, {ctx.n_actions}, {ctx.observation_size}"
        )
    return TopologyPlaces(
        ctx.n_states,
        ctx.n_actions,
        ctx.observation_size,
        max_places=config.max_places,
        open_factor=config.open_factor,
        separation_m=config.separation_m,
        use_odometry=config.use_odometry,
        fov_deg=config.fov_deg,
        pseudocount=config.pseudocount,
    )


@sopta.hookimpl
def sopta_control_laws() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="ssh_path",
            factory=build_path_following,
            config_model=PathFollowingConfig,
            description="the SSH's 'follow the path leaving in direction d': midline path "
            "following until the topology changes, then hill climbing to an isolated point",
            short_name="ssh",
        )
    ]


@sopta.hookimpl
def sopta_place_models() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="ssh_places",
            factory=build_topology_places,
            config_model=TopologyPlacesConfig,
            description="a place per local topology (open ways) at a distinctive state, told "
            "apart by the odometry",
            load=TopologyPlaces.load,
        )
    ]
