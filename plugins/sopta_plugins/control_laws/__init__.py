"""Built-in sopta plugin: ``control_laws``, the paper's trajectory-following and hill-climbing
control laws, and hill climbing on learned gradient predictions (``learned_hill_climbing``, the
paper's Future Work). The core composes them into options (``sopta.ControlLawOption``): the
paper's ``tf-<action>-then-hillclimb``. See docs/learning.md.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

import sopta
from sopta import BenchmarkSpec, BuildContext, ComponentConfig, ComponentSpec

from ._laws import HillClimbing, TrajectoryFollowing
from ._learned import LearnedHillClimbing
from ._predictors import RidgeGradientPredictor

__all__ = [
    "HillClimbing",
    "HillClimbingConfig",
    "LearnedHillClimbing",
    "LearnedHillClimbingConfig",
    "RidgeGradientPredictor",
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
    """Config of ``hill_climbing``: climb the winning unit's activation on measured gradients
    (the world's lookahead, or sampled by moving there and back)."""

    type: Literal["hill_climbing"] = "hill_climbing"
    mode: Literal["lookahead", "sampled"] = Field(
        "lookahead",
        description="measure each gradient by the world's lookahead (peek: free, counted) or "
        "by executing the primitive and its inverse (sampled: real steps, as a robot would)",
    )
    max_steps: int = Field(
        200,
        ge=1,
        description="cap on climbing moves per run of the law (one primitive step each; "
        "sampled mode adds up to 2 per primitive to measure the gradients)",
    )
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
    forbid_inverse: bool = Field(
        False,
        description="never take (or look at) the inverse of the option's primitive, so the "
        "climb cannot undo what trajectory following did",
    )


class RidgeModelConfig(BaseModel):
    """The gradient predictor: one ridge regression per primitive on the sensation."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    type: Literal["ridge"] = Field("ridge", description="model family")
    predicts: Literal["sensation", "activation", "value"] = Field(
        "sensation",
        description="sensation: a forward model of the sensation change, gradients computed "
        "from the predicted sensation; activation: the change of every unit's activation; "
        "value: hill climbing as RL, Q values of rising activation by fitted Q iteration",
    )
    ridge: float = Field(
        1e-4,
        ge=0.0,
        description="L2 penalty, relative to the mean diagonal of X'X (free of sensor units)",
    )
    gamma: float = Field(
        0.9, ge=0.0, lt=1.0, description="predicts: value -- discount of the rises"
    )
    iterations: int = Field(
        10, ge=0, description="predicts: value -- fitted Q iterations after the gamma-0 fit"
    )


class LearnedHillClimbingConfig(ComponentConfig):
    """Config of ``learned_hill_climbing``: climb the winning unit's activation on gradients
    predicted from the sensation by a model fitted on the exploration walk (no lookahead)."""

    type: Literal["learned_hill_climbing"] = "learned_hill_climbing"
    model: RidgeModelConfig = Field(
        default_factory=RidgeModelConfig, description="the gradient predictor"
    )
    holdout: float = Field(
        0.2,
        ge=0.0,
        lt=1.0,
        description="share of the walk's transitions (the last ones) held out of the fit to "
        "measure its error (fit report)",
    )
    max_transitions: int | None = Field(
        100_000,
        ge=1,
        le=100_000_000,
        description="fit on at most the walk's first this many transitions",
    )
    max_steps: int = Field(200, ge=1, description="cap on climbing moves per run of the law")
    tolerance: float = Field(
        0.0, ge=0.0, description="predicted gradients within this of zero count as zero"
    )
    target: Literal["current_winner", "start_winner"] = Field(
        "current_winner",
        description="climb the unit winning at each step, or the unit that won when the "
        "climb started",
    )
    on_drop: Literal["stop", "undo", "retry"] = Field(
        "stop",
        description="when a move lowers the activation it was predicted to raise: stop there "
        "(stop; chosen on tuning seeds, docs/learning.md), step back with the inverse "
        "primitive and stop (undo), or step back and try the next-best predicted primitive "
        "(retry)",
    )
    forbid_inverse: bool = Field(
        False,
        description="never take the inverse of the option's primitive (as hill_climbing's "
        "forbid_inverse), so the climb cannot undo what trajectory following did",
    )
    accelerate: bool = Field(
        True, description="numba prediction kernel (true) or the numpy reference (false)"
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
        mode=config.mode,
        forbid_inverse=config.forbid_inverse,
    )


def build_learned_hill_climbing(
    config: LearnedHillClimbingConfig, ctx: BuildContext
) -> LearnedHillClimbing:
    return LearnedHillClimbing(
        predicts=config.model.predicts,
        ridge=config.model.ridge,
        holdout=config.holdout,
        max_transitions=config.max_transitions,
        max_steps=config.max_steps,
        tolerance=config.tolerance,
        target=config.target,
        on_drop=config.on_drop,
        accelerate=config.accelerate,
        gamma=config.model.gamma,
        iterations=config.model.iterations,
        forbid_inverse=config.forbid_inverse,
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
            default_order=0,  # the paper's high-level action: trajectory following first...
            short_name="tf",
        ),
        ComponentSpec(
            name="hill_climbing",
            factory=build_hill_climbing,
            config_model=HillClimbingConfig,
            description="climb the winning unit's activation on gradients measured by "
            "lookahead (peek) or sampled by moving there and back",
            default_order=1,  # ...then hill climbing
            short_name="hillclimb",
        ),
        ComponentSpec(
            name="learned_hill_climbing",
            factory=build_learned_hill_climbing,
            config_model=LearnedHillClimbingConfig,
            description="climb the winning unit's activation on gradients predicted from "
            "the sensation, learned from the exploration walk (no lookahead)",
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
