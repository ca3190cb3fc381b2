"""Built-in sopta plugin: ``control_laws``, the paper's trajectory-following and hill-climbing
control laws. The core composes them into options (``sopta.ControlLawOption``): the paper's
``tf-<action>-then-hillclimb``. See docs/learning.md.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BenchmarkSpec, BuildContext, ComponentConfig, ComponentSpec

from ._laws import HillClimbing, TrajectoryFollowing

__all__ = [
    "HillClimbing",
    "HillClimbingConfig",
    "TrajectoryFollowing",
    "TrajectoryFollowingConfig",
]


class TrajectoryFollowingConfig(ComponentConfig):
    """Config of ``trajectory_following``: repeat the option's primitive until a new winner."""

    type: Literal["trajectory_following"] = "trajectory_following"
    max_steps: int = Field(500, ge=1, description="cap on primitive steps per run of the law")
    stop_on_collision: bool = Field(
        True, description="stop when a step collides (the move was undone)"
    )


class HillClimbingConfig(ComponentConfig):
    """Config of ``hill_climbing``: climb the winning unit's activation with lookahead."""

    type: Literal["hill_climbing"] = "hill_climbing"
    max_steps: int = Field(200, ge=1, description="cap on primitive steps per run of the law")
    stop_rule: Literal["nonpositive", "negative"] = Field(
        "nonpositive",
        description="stop when every gradient is <= tolerance (nonpositive) or, the paper's "
        "literal rule, < -tolerance (negative: flat moves are taken)",
    )
    tolerance: float = Field(0.0, ge=0.0, description="gradients within this of zero count as zero")
    target: Literal["current_winner", "start_winner"] = Field(
        "current_winner",
        description="climb the unit winning at each step, or the unit that won when the "
        "climb started",
    )
    accelerate: bool = Field(
        True, description="numba gradient kernel (true) or the numpy reference (false)"
    )


def build_trajectory_following(
    config: TrajectoryFollowingConfig, ctx: BuildContext
) -> TrajectoryFollowing:
    return TrajectoryFollowing(
        max_steps=config.max_steps, stop_on_collision=config.stop_on_collision
    )


def build_hill_climbing(config: HillClimbingConfig, ctx: BuildContext) -> HillClimbing:
    return HillClimbing(
        max_steps=config.max_steps,
        stop_rule=config.stop_rule,
        tolerance=config.tolerance,
        target=config.target,
        accelerate=config.accelerate,
    )


@sopta.hookimpl
def sopta_control_laws() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="trajectory_following",
            factory=build_trajectory_following,
            config_model=TrajectoryFollowingConfig,
            description="repeat the option's primitive until a new prototype wins (or a "
            "collision, or a cap)",
        ),
        ComponentSpec(
            name="hill_climbing",
            factory=build_hill_climbing,
            config_model=HillClimbingConfig,
            description="climb the winning unit's activation by lookahead on every primitive",
        ),
    ]


@sopta.hookimpl
def sopta_benchmarks() -> list[BenchmarkSpec]:
    from ._bench import run_hill_climbing_benchmark

    return [
        BenchmarkSpec(
            name="hill_climbing",
            run=run_hill_climbing_benchmark,
            description="hill-climbing gradient evaluations/s, numba kernel vs numpy reference",
        )
    ]
