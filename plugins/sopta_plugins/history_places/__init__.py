"""Built-in sopta plugin ``history_places``: ``history``, places from the view and the last
(view, option) that led to it: the topological level's cheap baseline (docs/places.md).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec, ConfigError

from ._history import HistoryPlaces

__all__ = ["HistoryPlaces", "HistoryPlacesConfig"]


class HistoryPlacesConfig(ComponentConfig):
    """Config of ``history``: a place per frequent (previous view, option, view)."""

    type: Literal["history"] = Field("history", description="component type")
    min_count: int = Field(
        10, ge=1, le=1_000_000, description="a context seen fewer times is not a place"
    )
    max_contexts: int = Field(
        200, ge=0, le=100_000, description="at most this many contexts become places"
    )
    pseudocount: float = Field(
        0.1, gt=0, le=1000, description="added to every next-view count when predicting"
    )


def build_history(config: HistoryPlacesConfig, ctx: BuildContext) -> HistoryPlaces:
    if ctx.n_states is None or ctx.n_actions is None:
        raise ConfigError(
            "history needs the number of views and options (BuildContext.n_states and "
            f".n_actions), got {ctx.n_states} and {ctx.n_actions}"
        )
    return HistoryPlaces(
        ctx.n_states,
        ctx.n_actions,
        min_count=config.min_count,
        max_contexts=config.max_contexts,
        pseudocount=config.pseudocount,
    )


@sopta.hookimpl
def sopta_place_models() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="history",
            factory=build_history,
            config_model=HistoryPlacesConfig,
            description="a place per frequent (previous view, option, view); else the view",
            load=HistoryPlaces.load,
        )
    ]
