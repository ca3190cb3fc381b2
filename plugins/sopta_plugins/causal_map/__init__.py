"""Built-in sopta plugin ``causal_map``: ``transition_counts``, the tabular causal map that
records every option an agent executes (the SSH causal level). See docs/learning.md.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec, ConfigError

from ._counts import TransitionCounts

__all__ = ["TransitionCounts", "TransitionCountsConfig"]


class TransitionCountsConfig(ComponentConfig):
    """Config of ``transition_counts``: counts of (state, option) -> next state."""

    type: Literal["transition_counts"] = Field("transition_counts", description="component type")


def build_transition_counts(config: TransitionCountsConfig, ctx: BuildContext) -> TransitionCounts:
    if ctx.n_states is None or ctx.n_actions is None:
        raise ConfigError(
            "transition_counts needs the number of states and options (BuildContext.n_states "
            f"and .n_actions), got {ctx.n_states} and {ctx.n_actions}"
        )
    return TransitionCounts(ctx.n_states, ctx.n_actions)


@sopta.hookimpl
def sopta_causal_maps() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="transition_counts",
            factory=build_transition_counts,
            config_model=TransitionCountsConfig,
            description="counts of (state, option) -> next state, durations, rewards, poses",
            load=TransitionCounts.load,
        )
    ]
