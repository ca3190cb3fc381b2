"""sopta plugin ``place_climbing``: hill climbing that does not stop on a ridge, issue 16's
candidates for control laws whose climbs end at places (docs/places_control.md).

``compound_hill_climbing`` climbs over the primitives like the paper's law and, where no
primitive raises the activation, over compound moves (short sequences of primitives), by the
world's lookahead (a privilege, counted in peeks) or sampled by moving as a robot would.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec

from ._laws import CompoundHillClimbing, compound_distances, parse_move

__all__ = [
    "CompoundHillClimbing",
    "CompoundHillClimbingConfig",
    "compound_distances",
    "parse_move",
]


class CompoundHillClimbingConfig(ComponentConfig):
    """Config of ``compound_hill_climbing``: climb the winning unit's activation over the
    primitives and, where none raises it, over compound moves."""

    type: Literal["compound_hill_climbing"] = "compound_hill_climbing"
    moves: list[str] = Field(
        default_factory=list,
        description="compound moves tried where no primitive climbs, as primitives joined by "
        "'-' with 'name*k' for k repeats (e.g. 'left*10-ahead*4-right*10', a sidestep); "
        "empty: every pair of primitives but an action and its inverse",
    )
    mode: Literal["lookahead", "sampled"] = Field(
        "lookahead",
        description="measure each move by the world's lookahead (peek: a privilege, counted) "
        "or by executing it and undoing it with the inverse primitives (sampled: real steps, "
        "as a robot would)",
    )
    max_steps: int = Field(
        200, ge=1, description="cap on moves taken per run of the law (a compound move is one)"
    )
    tolerance: float = Field(0.0, ge=0.0, description="rises within this of zero count as zero")
    target: Literal["current_winner", "start_winner"] = Field(
        "current_winner",
        description="climb the unit winning at each move, or the unit that won when the "
        "climb started",
    )
    forbid_inverse: bool = Field(
        False,
        description="never take the inverse of the option's primitive, alone or inside a "
        "compound move, so the climb cannot undo what trajectory following did",
    )


def build_compound_hill_climbing(
    config: CompoundHillClimbingConfig, ctx: BuildContext
) -> CompoundHillClimbing:
    return CompoundHillClimbing(
        moves=config.moves,
        mode=config.mode,
        max_steps=config.max_steps,
        tolerance=config.tolerance,
        target=config.target,
        forbid_inverse=config.forbid_inverse,
    )


@sopta.hookimpl
def sopta_control_laws() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="compound_hill_climbing",
            factory=build_compound_hill_climbing,
            config_model=CompoundHillClimbingConfig,
            description="climb the winning unit's activation over the primitives and, where "
            "none climbs, over compound moves (lookahead or sampled)",
        )
    ]
