"""Built-in sopta plugin: ``sarsa_lambda``, tabular episodic SMDP SARSA(lambda).

The paper's learner ("standard, episodic, tabular SARSA(lambda) ... using the SOM winner as the
state"), adapted to options as in Sutton, Precup & Singh (1999). See docs/learning.md.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

import sopta
from sopta import BenchmarkSpec, BuildContext, ComponentConfig, ComponentSpec, ConfigError

from ._learner import SarsaLambda

__all__ = ["SarsaLambda", "SarsaLambdaConfig"]


class SarsaLambdaConfig(ComponentConfig):
    """Config of the ``sarsa_lambda`` learner (defaults: the probe's parameters)."""

    type: Literal["sarsa_lambda"] = "sarsa_lambda"
    alpha: float = Field(0.1, gt=0.0, le=1.0, description="step size alpha")
    alpha_decay: float = Field(
        1.0, gt=0.0, le=1.0, description="alpha is multiplied by this after every episode"
    )
    alpha_min: float = Field(0.0, ge=0.0, le=1.0, description="lower bound of the alpha schedule")
    gamma: float = Field(1.0, ge=0.0, le=1.0, description="discount per primitive step")
    lam: float = Field(0.9, ge=0.0, le=1.0, description="trace decay lambda")
    epsilon: float = Field(0.05, ge=0.0, le=1.0, description="epsilon-greedy exploration rate")
    epsilon_decay: float = Field(
        1.0, gt=0.0, le=1.0, description="epsilon is multiplied by this after every episode"
    )
    epsilon_min: float = Field(
        0.0, ge=0.0, le=1.0, description="lower bound of the epsilon schedule"
    )
    traces: Literal["replacing", "accumulating"] = Field(
        "replacing", description="replacing (e = 1) or accumulating (e += 1) eligibility traces"
    )
    trace_cutoff: float = Field(
        1e-8,
        ge=0.0,
        lt=1.0,
        description="traces that decay below this are set to zero (bounds the active traces "
        "and keeps them out of subnormal floats)",
    )
    initial_q: float = Field(0.0, description="initial value of every Q-table entry")
    bootstrap_on_truncation: bool = Field(
        False,
        description="bootstrap on Q(s', a') when the episode is cut by the step cap (default: "
        "treat the cut like the end of the task, the paper's episodic setting)",
    )
    accelerate: bool = Field(
        True, description="numba sparse-trace kernel (true) or the numpy reference (false)"
    )

    @model_validator(mode="after")
    def _schedule_bounds(self) -> SarsaLambdaConfig:
        if self.epsilon_min > self.epsilon:
            raise ValueError(f"epsilon_min {self.epsilon_min} exceeds epsilon {self.epsilon}")
        if self.alpha_min > self.alpha:
            raise ValueError(f"alpha_min {self.alpha_min} exceeds alpha {self.alpha}")
        return self


def build_sarsa_lambda(config: SarsaLambdaConfig, ctx: BuildContext) -> SarsaLambda:
    """Factory: the table is ``ctx.n_states x ctx.n_actions``."""
    if ctx.n_states is None or ctx.n_actions is None:
        raise ConfigError(
            "sarsa_lambda needs the number of states and actions (BuildContext.n_states and "
            f".n_actions), got {ctx.n_states} and {ctx.n_actions}"
        )
    return SarsaLambda(
        ctx.n_states,
        ctx.n_actions,
        seed=ctx.seed,
        alpha=config.alpha,
        alpha_decay=config.alpha_decay,
        alpha_min=config.alpha_min,
        gamma=config.gamma,
        lam=config.lam,
        epsilon=config.epsilon,
        epsilon_decay=config.epsilon_decay,
        epsilon_min=config.epsilon_min,
        accumulating=config.traces == "accumulating",
        trace_cutoff=config.trace_cutoff,
        initial_q=config.initial_q,
        bootstrap_on_truncation=config.bootstrap_on_truncation,
        accelerate=config.accelerate,
        config=config.model_dump(mode="json"),
    )


@sopta.hookimpl
def sopta_learners() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="sarsa_lambda",
            factory=build_sarsa_lambda,
            config_model=SarsaLambdaConfig,
            description="tabular episodic SARSA(lambda) over options (SMDP), state = winner",
        )
    ]


@sopta.hookimpl
def sopta_benchmarks() -> list[BenchmarkSpec]:
    from ._bench import run_sarsa_benchmark

    return [
        BenchmarkSpec(
            name="sarsa",
            run=run_sarsa_benchmark,
            description="SMDP SARSA(lambda) decisions/s, numba kernel vs numpy reference",
        )
    ]
