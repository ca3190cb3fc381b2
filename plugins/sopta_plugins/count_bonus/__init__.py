"""Built-in sopta plugin: ``count_bonus``, a count-based exploration bonus (MBIE-EB) on top of
any learner, SARSA(lambda) by default.

MBIE-EB (Strehl and Littman 2008) treats rarely tried (state, action) pairs as rewarding: the
reward of an execution of (s, o) gets the bonus ``beta / sqrt(n(s, o))``, so the agent is
driven to what it has not tried. The learner underneath is built through the registry from
``inner`` (composition through the public API: no plugin imports another), so with
``beta: 0`` it is exactly that learner. docs/exploration.md measures it.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

import sopta
from sopta import BuildContext, ComponentConfig, ComponentSpec, ConfigFieldError

from ._learner import CountBonus

__all__ = ["CountBonus", "CountBonusConfig"]


class CountBonusConfig(ComponentConfig):
    """Config of the ``count_bonus`` learner."""

    type: Literal["count_bonus"] = "count_bonus"
    beta: float = Field(
        10.0,
        ge=0.0,
        description="bonus scale: the reward of the n-th execution of (state, option) gets "
        "beta / sqrt(n) added (MBIE-EB); 0 is the inner learner alone",
    )
    inner: dict[str, Any] = Field(
        default_factory=lambda: {"type": "sarsa_lambda"},
        description="the learner that learns from reward plus bonus: a learner section "
        "(type and its settings) of any registered learner",
    )


def build_count_bonus(config: CountBonusConfig, ctx: BuildContext) -> CountBonus:
    """Factory: the inner learner from the same context, the counts ``n_states x n_actions``."""
    if ctx.n_states is None or ctx.n_actions is None:
        raise sopta.ConfigError(
            "count_bonus needs the number of states and actions (BuildContext.n_states and "
            f".n_actions), got {ctx.n_states} and {ctx.n_actions}"
        )
    name = config.inner.get("type")
    if name == "count_bonus":
        raise ConfigFieldError("inner.type", "count_bonus cannot wrap itself")
    registry = sopta.get_registry()
    if not isinstance(name, str) or name not in registry.components("learner"):
        known = ", ".join(sorted(registry.components("learner")))
        raise ConfigFieldError("inner.type", f"{name!r} is not a registered learner ({known})")
    model = registry.get("learner", name).spec.config_model
    try:
        inner_config = model.model_validate(config.inner)
    except ValueError as exc:  # pydantic's ValidationError is a ValueError
        raise ConfigFieldError("inner", str(exc)) from None
    inner = registry.build("learner", inner_config, ctx)
    return CountBonus(inner, ctx.n_states, ctx.n_actions, beta=config.beta, inner_name=name)


@sopta.hookimpl
def sopta_learners() -> list[ComponentSpec]:
    return [
        ComponentSpec(
            name="count_bonus",
            factory=build_count_bonus,
            config_model=CountBonusConfig,
            description="MBIE-EB count bonus beta/sqrt(n(s, o)) on the reward of an inner "
            "learner (default sarsa_lambda)",
        )
    ]
