"""Every registered component passes the conformance kit of sopta.testing (the built-in
plugins are checked exactly as a third party's would be), and so do the kit's own fakes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import sopta
from sopta.testing import (
    Check,
    FakeControlLaw,
    FakeExplorer,
    FakeFeatureLearner,
    FakeLearner,
    FakeRunner,
    FakeWorld,
    Suite,
    check_control_law,
    check_explorer,
    check_feature_learner,
    check_learner,
    check_runner,
    check_world,
    conformance_checks,
    parametrize_with_checks,
)

KINDS = (
    "world",
    "explorer",
    "feature_learner",
    "control_law",
    "learner",
    "runner",
    "causal_map",
    "place_model",
)

#: small configs that keep a check quick, or that a contract needs (sklearn's
#: PER_ESTIMATOR_CHECK_PARAMS): the SOM initialises from its first init_samples samples
CHECK_CONFIGS: dict[tuple[str, str], dict[str, Any]] = {
    ("feature_learner", "som"): {"init_samples": 50},
    # the encoding is solved once this many samples have come (the kit trains on 400)
    ("feature_learner", "laplacian"): {"encoder_samples": 100, "basis": 32, "dims": 4},
    ("explorer", "random_walk"): {"steps": 300, "min_coverage": 0.0},
    ("runner", "local"): {"workers": 2},
    ("learner", "qnet"): {"learning_starts": 8, "batch_size": 8, "hidden_sizes": [16]},
}

#: known failures {(kind, name): {check: reason}}; empty: every built-in conforms
EXPECTED_FAILURES: dict[tuple[str, str], dict[str, str]] = {}

#: components checked in a test of their own (a Ray cluster takes tens of seconds to start)
SLOW = {("runner", "ray")}


def registered() -> list[Suite]:
    """The kit's checks of every registered component but the slow ones, one suite each."""
    registry = sopta.get_registry()
    return [
        conformance_checks(
            kind,
            name,
            CHECK_CONFIGS.get((kind, name)),
            expected_failures=EXPECTED_FAILURES.get((kind, name)),
        )
        for kind in KINDS
        for name in registry.components(kind)
        if (kind, name) not in SLOW
    ]


@parametrize_with_checks(registered())
def test_every_registered_component_conforms(check: Check) -> None:
    check()


@pytest.mark.slow
def test_the_ray_runner_conforms() -> None:
    pytest.importorskip("ray")
    check_runner("ray")


def test_every_built_in_kind_has_a_component_under_the_kit() -> None:
    registry = sopta.get_registry()
    assert all(registry.components(kind) for kind in KINDS), "a kind without any plugin"


def test_the_fakes_conform() -> None:
    check_world(lambda ctx: FakeWorld(length=10))
    check_feature_learner(
        lambda ctx: FakeFeatureLearner(
            np.random.default_rng(ctx.seed).uniform(1.0, 8.0, (5, ctx.observation_size))
        )
    )
    check_learner(lambda ctx: FakeLearner(1, n_states=ctx.n_states, n_features=ctx.n_features))
    check_control_law(lambda ctx: FakeControlLaw(3))
    check_explorer(lambda ctx: FakeExplorer(40))
    check_runner(lambda ctx: FakeRunner())


def test_the_world_renders_when_asked() -> None:
    results = check_world("laser_maze", render=True, on_fail="return")
    assert {r.check: r.status for r in results}["check_world_render"] == "passed"
