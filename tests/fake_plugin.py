"""An in-process plugin built from sopta.testing fakes, for registry and config tests."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

import sopta
from sopta.testing import (
    FakeControlLaw,
    FakeExplorer,
    FakeFeatureLearner,
    FakeLearner,
    FakeRunner,
    FakeWorld,
)


class WorldConfig(sopta.ComponentConfig):
    type: Literal["corridor"] = "corridor"
    length: int = Field(10, gt=0, description="corridor length")


class PrototypesConfig(sopta.ComponentConfig):
    type: Literal["fixed_prototypes"] = "fixed_prototypes"
    units: int = Field(5, gt=0, description="number of prototypes")


class OtherFeaturesConfig(sopta.ComponentConfig):
    type: Literal["other_features"] = "other_features"
    rows: int = Field(3, gt=0, description="rows")


class ExplorerConfig(sopta.ComponentConfig):
    type: Literal["fake_explorer"] = "fake_explorer"
    steps: int = Field(50, gt=0, description="steps")


class LearnerConfig(sopta.ComponentConfig):
    type: Literal["fake_learner"] = "fake_learner"
    action: int = Field(0, ge=0, description="the action always taken")


class RepeatConfig(sopta.ComponentConfig):
    type: Literal["trajectory_following"] = "trajectory_following"
    max_steps: int = Field(3, gt=0, description="steps")


class ClimbConfig(sopta.ComponentConfig):
    type: Literal["hill_climbing"] = "hill_climbing"


class SerialConfig(sopta.ComponentConfig):
    type: Literal["local"] = "local"
    workers: int | None = Field(None, description="ignored")


def _world(config: WorldConfig, ctx: sopta.BuildContext) -> FakeWorld:
    return FakeWorld(config.length)


def _features(config: PrototypesConfig, ctx: sopta.BuildContext) -> FakeFeatureLearner:
    world = FakeWorld()
    return FakeFeatureLearner.for_world(world, config.units)


@sopta.hookimpl
def sopta_worlds() -> list[sopta.ComponentSpec]:
    return [sopta.ComponentSpec("corridor", _world, WorldConfig, "a corridor")]


@sopta.hookimpl
def sopta_feature_learners() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            "fixed_prototypes", _features, PrototypesConfig, "fixed", load=FakeFeatureLearner.load
        ),
        sopta.ComponentSpec(
            "other_features",
            lambda c, x: None,
            OtherFeaturesConfig,
            "another",
            load=FakeFeatureLearner.load,
        ),
    ]


@sopta.hookimpl
def sopta_explorers() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            "fake_explorer", lambda c, x: FakeExplorer(c.steps), ExplorerConfig, "random"
        )
    ]


@sopta.hookimpl
def sopta_learners() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            "fake_learner", lambda c, x: FakeLearner(c.action), LearnerConfig, "fixed policy"
        )
    ]


@sopta.hookimpl
def sopta_control_laws() -> list[sopta.ComponentSpec]:
    return [
        sopta.ComponentSpec(
            "trajectory_following",
            lambda c, x: FakeControlLaw(c.max_steps),
            RepeatConfig,
            "repeat",
            default_order=0,
            short_name="tf",
        ),
        sopta.ComponentSpec(
            "hill_climbing",
            lambda c, x: FakeControlLaw(1),
            ClimbConfig,
            "one",
            default_order=1,
            short_name="hillclimb",
        ),
    ]


@sopta.hookimpl
def sopta_runners() -> list[sopta.ComponentSpec]:
    return [sopta.ComponentSpec("local", lambda c, x: FakeRunner(), SerialConfig, "serial")]


def registry() -> sopta.Registry:
    """A registry holding only this plugin."""
    reg = sopta.Registry()
    import fake_plugin

    reg.register(fake_plugin, name="fake")
    return reg
