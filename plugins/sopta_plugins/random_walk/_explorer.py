"""A random walk with primitive actions for the feature-learning phase, with restarts."""

from __future__ import annotations

import warnings
from typing import Literal

import numpy as np
from pydantic import Field

import sopta
from sopta import FloatArray

__all__ = ["LowCoverageWarning", "RandomWalkConfig", "RandomWalkExplorer"]


class LowCoverageWarning(UserWarning):
    """The exploration visited too little of the world for the features to cover it."""


class RandomWalkConfig(sopta.ComponentConfig):
    """A long random walk: each primitive action is held for a random 1..max_hold steps, and
    the robot is moved to a random free pose every ``restart_every`` steps (a plain walk from
    the start pose of the T-maze never leaves the top corridor)."""

    type: Literal["random_walk"] = "random_walk"
    steps: int = Field(50_000, ge=1, le=100_000_000, description="primitive actions to take in all")
    max_hold: int = Field(
        40, ge=1, description="each action is repeated for a uniform random 1..max_hold steps"
    )
    restart_every: int | None = Field(
        500,
        ge=1,
        description="move the robot to a random free pose every this many steps (null: never)",
    )
    start: Literal["task", "random"] = Field(
        "task", description="first pose: the task's start pose, or a random free pose"
    )
    new_action_on_collision: bool = Field(
        True, description="draw a new action after a collision instead of pushing on"
    )
    batch_size: int = Field(
        1000,
        ge=1,
        le=1_000_000,  # a batch of sensations is held in memory at once
        description="sensations are passed to the learner this many at a time, in order "
        "(speed only: the learners train sample by sample)",
    )
    min_coverage: float = Field(
        0.9,
        ge=0.0,
        le=1.0,
        description="warn when the share of the free area visited is below this",
    )


class RandomWalkExplorer(sopta.Explorer):
    """Drives the robot with random primitive actions and trains the learner on every
    sensation it sees (the first one at each start pose included), in the order seen."""

    def __init__(self, config: RandomWalkConfig) -> None:
        self.config = config
        #: positions (x, y) visited by the last exploration, in order (start poses included)
        self.positions: FloatArray = np.zeros((0, 2))

    def explore(
        self, world: sopta.World, learner: sopta.FeatureLearner, rng: np.random.Generator
    ) -> sopta.ExplorationReport:
        c = self.config
        if learner.dim != world.observation_size:
            raise sopta.SoptaError(
                f"random_walk: the learner takes {learner.dim}-d inputs but the world's sensor "
                f"gives {world.observation_size}"
            )
        n_actions = world.n_actions
        if n_actions < 1:
            raise sopta.SoptaError("random_walk: the world has no primitive actions")
        restarts = 0
        collisions = 0
        # at most one extra sensation per (re)start besides one per step
        n_starts = 1 + (0 if c.restart_every is None else (c.steps - 1) // c.restart_every)
        positions = np.empty((c.steps + n_starts, 2))
        batch = np.empty((c.batch_size, world.observation_size))
        filled = 0
        seen = 0

        def record(observation: FloatArray) -> None:
            nonlocal batch, filled, seen
            batch[filled] = observation
            positions[seen] = world.pose[:2]
            filled += 1
            seen += 1
            if filled == c.batch_size:
                learner.partial_fit(batch)
                # a fresh buffer: the learner may keep the array it was given
                batch = np.empty_like(batch)
                filled = 0

        if c.start == "task":
            record(world.reset(rng))
        else:
            world.reset(rng)
            record(world.place(world.sample_free_pose(rng)))
        action = 0
        hold = 0
        for step in range(c.steps):
            if c.restart_every is not None and step > 0 and step % c.restart_every == 0:
                # the restart teleports the robot: the learner is told between the last sample
                # before it and the first after it (batch boundaries change nothing for it)
                if filled:
                    learner.partial_fit(batch[:filled])
                    batch = np.empty_like(batch)
                    filled = 0
                learner.new_segment()
                record(world.place(world.sample_free_pose(rng)))
                restarts += 1
                hold = 0
            if hold == 0:
                action = int(rng.integers(n_actions))
                hold = int(rng.integers(1, c.max_hold + 1))
            observation, collided = world.move(action)
            hold -= 1
            if collided:
                collisions += 1
                if c.new_action_on_collision:
                    hold = 0
            record(observation)
        if filled:
            learner.partial_fit(batch[:filled])
        self.positions = positions[:seen].copy()
        coverage = float(world.coverage(self.positions))
        messages: tuple[str, ...] = ()
        if coverage < c.min_coverage:
            message = (
                f"random_walk: exploration covered {coverage:.0%} of the free area (below "
                f"min_coverage {c.min_coverage:.0%}); features may not cover the whole world: "
                "explore longer or restart more often (restart_every)"
            )
            warnings.warn(message, LowCoverageWarning, stacklevel=2)
            messages = (message,)
        return sopta.ExplorationReport(
            steps=c.steps,
            restarts=restarts,
            collisions=collisions,
            coverage=coverage,
            warnings=messages,
        )
