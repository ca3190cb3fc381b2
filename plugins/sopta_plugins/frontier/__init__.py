"""Built-in sopta plugin: ``frontier``, a frontier-return explorer (Go-Explore style) over the
learner's own model of its options: plan over the counts to the least-tried state, then
explore from there; the task's values are SMDP backups over the same model.

It sees only integer states and option indices, so it works over any state model (the
winner, or a place model's places). docs/exploration.md measures it.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec, ConfigError

from ._learner import Frontier

__all__ = ["Frontier", "FrontierConfig"]


class FrontierConfig(ComponentConfig):
    """Config of the ``frontier`` learner."""

    type: Literal["frontier"] = "frontier"
    gamma: float = Field(1.0, ge=0.0, le=1.0, description="discount per primitive step")
    explore: float = Field(
        1.0, ge=0.0, le=1.0, description="probability that an episode goes to the frontier"
    )
    explore_decay: float = Field(
        0.99, gt=0.0, le=1.0, description="that probability is multiplied by this per episode"
    )
    explore_min: float = Field(0.0, ge=0.0, le=1.0, description="its lower bound")
    epsilon: float = Field(
        0.05, ge=0.0, le=1.0, description="epsilon-greedy rate of the episodes that do not explore"
    )
    return_decisions: int = Field(
        50, ge=0, description="decisions spent going to the target before exploring anyway"
    )
    budget: int = Field(
        10, ge=0, description="prioritized-sweeping backups of the task values per decision"
    )
    threshold: float = Field(
        1e-4, ge=0.0, description="a pair is backed up only while its priority exceeds this"
    )
    episode_sweeps: int = Field(
        100, ge=0, description="full sweeps of the task values at the end of every episode"
    )
    initial_q: float = Field(0.0, description="the task value of a pair never tried")
    accelerate: bool = Field(
        True, description="prioritized sweeping by the numba kernel (true) or the numpy reference"
    )


def build_frontier(config: FrontierConfig, ctx: BuildContext) -> Frontier:
    if ctx.n_states is None or ctx.n_actions is None:
        raise ConfigError(
            "frontier needs the number of states and actions (BuildContext.n_states and "
            f".n_actions), got {ctx.n_states} and {ctx.n_actions}"
        )
    return Frontier(
        ctx.n_states,
        ctx.n_actions,
        seed=ctx.seed or 0,
        gamma=config.gamma,
        explore=config.explore,
        explore_decay=config.explore_decay,
        explore_min=config.explore_min,
        epsilon=config.epsilon,
        return_decisions=config.return_decisions,
        budget=config.budget,
        threshold=config.threshold,
        episode_sweeps=config.episode_sweeps,
        initial_q=config.initial_q,
        accelerate=config.accelerate,
        config=config.model_dump(mode="json"),
    )


@sopta.hookimpl
def sopta_learners() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="frontier",
            factory=build_frontier,
            config_model=FrontierConfig,
            description="Go-Explore style: plan over the counts to the least-tried state, "
            "explore from there; task values by prioritized sweeping",
        )
    ]
