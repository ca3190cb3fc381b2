"""A test plugin: the real built-in components under new names, each construction counted.

``counted_<name>`` is the built-in ``<name>`` (its config fields, its factory, its loader); its
factory adds one to :data:`BUILT` under ``(kind, name)`` before building the real component,
so a test can count how often a run builds each component (tests/test_assembly.py).
"""

from __future__ import annotations

from collections import Counter
from typing import Any, Literal

from pydantic import create_model

import sopta

#: constructions so far, by (kind, built-in name)
BUILT: Counter[tuple[str, str]] = Counter()

_BASE = {
    "world": ["laser_maze"],
    "explorer": ["random_walk"],
    "feature_learner": ["gng"],
    "control_law": ["trajectory_following", "hill_climbing"],
    "learner": ["sarsa_lambda"],
    "causal_map": ["transition_counts"],
}


def _counted(kind: str, name: str) -> sopta.ComponentSpec:
    base = sopta.get_registry().get(kind, name).spec
    counted = f"counted_{name}"
    model: Any = create_model(
        f"Counted_{name}",
        __base__=base.config_model,
        type=(Literal[counted], counted),  # type: ignore[valid-type]
    )

    def factory(config: Any, ctx: sopta.BuildContext) -> Any:
        BUILT[(kind, name)] += 1
        fields = {**config.model_dump(), "type": name}
        return base.factory(base.config_model.model_validate(fields), ctx)

    return sopta.ComponentSpec(
        counted, factory, model, f"{name}, counted", load=base.load, short_name=base.short_name
    )


def _specs(kind: str) -> list[sopta.ComponentSpec]:
    return [_counted(kind, name) for name in _BASE[kind]]


@sopta.hookimpl
def sopta_worlds() -> list[sopta.ComponentSpec]:
    return _specs("world")


@sopta.hookimpl
def sopta_explorers() -> list[sopta.ComponentSpec]:
    return _specs("explorer")


@sopta.hookimpl
def sopta_feature_learners() -> list[sopta.ComponentSpec]:
    return _specs("feature_learner")


@sopta.hookimpl
def sopta_control_laws() -> list[sopta.ComponentSpec]:
    return _specs("control_law")


@sopta.hookimpl
def sopta_learners() -> list[sopta.ComponentSpec]:
    return _specs("learner")


@sopta.hookimpl
def sopta_causal_maps() -> list[sopta.ComponentSpec]:
    return _specs("causal_map")
