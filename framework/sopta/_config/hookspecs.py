"""The hooks a sopta plugin implements, one per component kind.

A plugin is a module registered under the entry-point group ``sopta.plugins``; it implements
any of these hooks with ``@sopta.hookimpl``, each returning a list of records.
"""

from __future__ import annotations

import pluggy

from .records import BenchmarkSpec, ComponentSpec

PROJECT = "sopta"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

#: component kind -> name of the hook that provides it
KIND_HOOKS: dict[str, str] = {
    "world": "sopta_worlds",
    "explorer": "sopta_explorers",
    "feature_learner": "sopta_feature_learners",
    "control_law": "sopta_control_laws",
    "learner": "sopta_learners",
    "runner": "sopta_runners",
    "causal_map": "sopta_causal_maps",
    "place_model": "sopta_place_models",
    "tracker": "sopta_trackers",
}
#: every hook a plugin may implement
HOOK_NAMES: tuple[str, ...] = (*KIND_HOOKS.values(), "sopta_benchmarks")


@hookspec
def sopta_worlds() -> list[ComponentSpec]:  # type: ignore[empty-body]
    """Worlds: a robot, its environment and task (``sopta.World``)."""


@hookspec
def sopta_explorers() -> list[ComponentSpec]:  # type: ignore[empty-body]
    """Explorers for the feature-learning phase (``sopta.Explorer``)."""


@hookspec
def sopta_feature_learners() -> list[ComponentSpec]:  # type: ignore[empty-body]
    """Self-organizing feature learners (``sopta.FeatureLearner``)."""


@hookspec
def sopta_control_laws() -> list[ComponentSpec]:  # type: ignore[empty-body]
    """Control laws that options are built from (``sopta.ControlLaw``)."""


@hookspec
def sopta_learners() -> list[ComponentSpec]:  # type: ignore[empty-body]
    """Reinforcement learners over options (``sopta.Learner``)."""


@hookspec
def sopta_runners() -> list[ComponentSpec]:  # type: ignore[empty-body]
    """Runners that execute many runs (``sopta.Runner``)."""


@hookspec
def sopta_causal_maps() -> list[ComponentSpec]:  # type: ignore[empty-body]
    """Causal maps that record what the options do (``sopta.CausalMap``)."""


@hookspec
def sopta_place_models() -> list[ComponentSpec]:  # type: ignore[empty-body]
    """Place models of the topological level (``sopta.PlaceModel``)."""


@hookspec
def sopta_trackers() -> list[ComponentSpec]:  # type: ignore[empty-body]
    """Trackers that follow an experiment as it runs (``sopta.tracking.Tracker``)."""


@hookspec
def sopta_benchmarks() -> list[BenchmarkSpec]:  # type: ignore[empty-body]
    """Benchmarks for ``sopta bench NAME``."""
