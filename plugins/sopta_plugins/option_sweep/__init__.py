"""Built-in sopta plugin: ``option_sweep``, prioritized sweeping (and Dyna's full sweeps) over
the learner's own model of its options, with MBIE-EB's bonus and R-max's optimism.

"Dyna and prioritized sweeping (Sutton 1990; Moore and Atkeson 1993) back a found reward up
through a learned model at once instead of over many episodes" (issue 24). The model is
``sopta.OptionModel``: counts of (state, option) -> next state, the mean discounted return and
``gamma^k``, so the backups are SMDP backups. It sees only integer states and option
indices, so it works over any state model. docs/exploration.md measures it.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec, ConfigError

from ._learner import OptionSweep

__all__ = ["OptionSweep", "OptionSweepConfig"]


class OptionSweepConfig(ComponentConfig):
    """Config of the ``option_sweep`` learner."""

    type: Literal["option_sweep"] = "option_sweep"
    gamma: float = Field(1.0, ge=0.0, le=1.0, description="discount per primitive step")
    epsilon: float = Field(0.05, ge=0.0, le=1.0, description="epsilon-greedy exploration rate")
    epsilon_decay: float = Field(
        1.0, gt=0.0, le=1.0, description="epsilon is multiplied by this after every episode"
    )
    epsilon_min: float = Field(0.0, ge=0.0, le=1.0, description="lower bound of epsilon")
    beta: float = Field(
        0.0,
        ge=0.0,
        description="MBIE-EB bonus scale: the values the agent explores by add beta / "
        "sqrt(n(s, o)) to each pair's mean return (0: no bonus)",
    )
    untried_value: float = Field(
        0.0,
        description="R-max optimism: the value of a pair never tried, in the values the agent "
        "explores by",
    )
    initial_q: float = Field(0.0, description="the task value of a pair never tried")
    accelerate: bool = Field(
        True, description="prioritized sweeping by the numba kernel (true) or the numpy reference"
    )
    budget: int = Field(
        10, ge=0, description="prioritized-sweeping backups after every decision, per table"
    )
    threshold: float = Field(
        1e-4, ge=0.0, description="a pair is backed up only while its priority exceeds this"
    )
    episode_sweeps: int = Field(
        100, ge=0, description="full sweeps of both tables at the end of every episode (Dyna)"
    )

    @model_validator(mode="after")
    def _schedule_bounds(self) -> OptionSweepConfig:
        if self.epsilon_min > self.epsilon:
            raise ValueError(f"epsilon_min {self.epsilon_min} exceeds epsilon {self.epsilon}")
        return self


def build_option_sweep(config: OptionSweepConfig, ctx: BuildContext) -> OptionSweep:
    if ctx.n_states is None or ctx.n_actions is None:
        raise ConfigError(
            "option_sweep needs the number of states and actions (BuildContext.n_states and "
            f".n_actions), got {ctx.n_states} and {ctx.n_actions}"
        )
    return OptionSweep(
        ctx.n_states,
        ctx.n_actions,
        seed=ctx.seed or 0,
        gamma=config.gamma,
        epsilon=config.epsilon,
        epsilon_decay=config.epsilon_decay,
        epsilon_min=config.epsilon_min,
        beta=config.beta,
        untried_value=config.untried_value,
        initial_q=config.initial_q,
        budget=config.budget,
        threshold=config.threshold,
        episode_sweeps=config.episode_sweeps,
        accelerate=config.accelerate,
        config=config.model_dump(mode="json"),
    )


@sopta.hookimpl
def sopta_learners() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="option_sweep",
            factory=build_option_sweep,
            config_model=OptionSweepConfig,
            description="prioritized sweeping over the learner's own (state, option) model, "
            "with an optional MBIE-EB bonus and R-max optimism",
        )
    ]
