"""``check_control_law``: the contract of :class:`sopta.ControlLaw`."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..._base.errors import SoptaError
from ..._runtime.experience import TransitionRecorder
from ..._runtime.interfaces import BuildContext, FeatureLearner, FloatArray, Step, World
from ..._runtime.options import ControlLaw, LearnedControlLaw, OptionContext
from ._core import Maker, expect, expect_built

__all__ = ["control_law_checks"]

WorldMaker = Callable[[int], tuple[World, FeatureLearner]]


class _Watched(World):
    """A world that counts the calls made to it, and otherwise is the world it wraps."""

    def __init__(self, inner: World) -> None:
        self.inner = inner
        self.action_names = inner.action_names
        self.sensor = inner.sensor
        self.calls: dict[str, int] = {}

    def _count(self, name: str) -> None:
        self.calls[name] = self.calls.get(name, 0) + 1

    @property
    def pose(self) -> FloatArray:
        self._count("pose")  # the simulator's pose: no law may read it
        return self.inner.pose

    @property
    def odometry(self) -> FloatArray:
        self._count("odometry")  # the robot's own estimate: a law may read it
        return self.inner.odometry

    def reset(self, rng: np.random.Generator, *, random_start: bool = False) -> FloatArray:
        self._count("reset")
        return self.inner.reset(rng, random_start=random_start)

    def step(self, action: int) -> Step:
        self._count("step")
        return self.inner.step(action)

    def move(self, action: int) -> tuple[FloatArray, bool]:
        self._count("move")
        return self.inner.move(action)

    def peek(self, action: int) -> FloatArray:
        self._count("peek")
        return self.inner.peek(action)

    def observe(self) -> FloatArray:
        return self.inner.observe()

    def place(self, pose: FloatArray) -> FloatArray:
        self._count("place")
        return self.inner.place(pose)

    def sample_free_pose(self, rng: np.random.Generator) -> FloatArray:
        self._count("sample_free_pose")
        return self.inner.sample_free_pose(rng)

    def coverage(self, positions: FloatArray) -> float:
        return self.inner.coverage(positions)


class _ControlLawChecks:
    def __init__(self, make: Maker, world: WorldMaker, *, seed: int, max_steps: int) -> None:
        self.make = make
        self.world = world
        self.seed = seed
        self.max_steps = max_steps

    def fresh(self) -> ControlLaw:
        law = self.make(BuildContext(seed=self.seed))
        expect_built(law, ControlLaw)
        if isinstance(law, LearnedControlLaw):
            # as the core does: fit it on a random walk through the ground world first
            world, features = self.world(self.max_steps)
            recorder = TransitionRecorder(law.max_transitions)
            walk = recorder.wrap(world)
            rng = np.random.default_rng(self.seed)
            for _ in range(5):
                walk.place(world.sample_free_pose(rng))
                for _ in range(100):
                    walk.move(int(rng.integers(world.n_actions)))
            law.fit(recorder.transitions(), features, np.random.default_rng(self.seed))
        return law

    def episode(self, cap: int, *, record: bool = False) -> tuple[_Watched, OptionContext]:
        world, features = self.world(cap)
        watched = _Watched(world)
        observation = watched.reset(np.random.default_rng(self.seed), random_start=True)
        watched.calls.clear()
        ctx = OptionContext(watched, features, 1.0, observation, record=record)
        ctx.begin_option()
        return watched, ctx

    def run(self, law: ControlLaw, ctx: OptionContext, action: int) -> Any:
        try:
            law.run(ctx, action)
        except SoptaError as exc:
            if "stepped after the episode ended" in str(exc):
                raise AssertionError(
                    f"ControlLaw.run(ctx, {action}) stepped after ctx.done (the episode had "
                    "ended: a law must return when ctx.step returns False)"
                ) from None
            raise

    # -- checks -------------------------------------------------------------------------------
    def acts_only_through_ctx_step(self) -> None:
        law = self.fresh()
        for action in range(len(self.world(self.max_steps)[0].action_names)):
            watched, ctx = self.episode(self.max_steps)
            self.run(law, ctx, action)
            steps = watched.calls.get("step", 0)
            expect(
                steps == ctx.steps,
                f"ControlLaw.run(ctx, {action}) stepped the world {steps} times but ctx.step "
                f"only {ctx.steps} (act through ctx.step: it tracks reward, winner and the goal)",
            )
            peeks = watched.calls.get("peek", 0)
            expect(
                peeks == ctx.peeks,
                f"ControlLaw.run(ctx, {action}) looked ahead {peeks} times but ctx.peek counted "
                f"only {ctx.peeks} (look ahead through ctx.peek or ctx.world.peek, which count "
                "every look-ahead; the episode log's peeks column must be honest)",
            )
            reads = watched.calls.get("pose", 0)
            expect(
                reads == 0,
                f"ControlLaw.run(ctx, {action}) read the simulator's pose {reads} times (a "
                "robot does not know its pose in the map: a law acts on its sensations, "
                "ctx.observation and ctx.winner, and its own odometry, ctx.odometry)",
            )
            allowed = ("step", "peek", "pose", "odometry")
            other = {k: v for k, v in watched.calls.items() if k not in allowed}
            expect(
                not other,
                f"ControlLaw.run(ctx, {action}) called {other} on the world (a law acts only "
                "through ctx.step, looks ahead only through ctx.peek and knows where it is only "
                "through ctx.odometry)",
            )

    def stops_when_the_episode_ends(self) -> None:
        for action in range(len(self.world(3)[0].action_names)):
            law = self.fresh()
            _, ctx = self.episode(3)  # the step cap ends the episode after 3 steps
            self.run(law, ctx, action)
            expect(ctx.steps <= 3, f"ControlLaw.run stepped {ctx.steps} times in a 3-step episode")

    def terminates_on_its_own(self) -> None:
        for action in range(len(self.world(self.max_steps)[0].action_names)):
            law = self.fresh()
            _, ctx = self.episode(self.max_steps)
            self.run(law, ctx, action)
            expect(
                not ctx.truncated,
                f"ControlLaw.run(ctx, {action}) was still running after {self.max_steps} steps, "
                "when the step cap ended the episode (a law needs its own termination)",
            )

    def is_deterministic(self) -> None:
        trajectories = []
        for _ in range(2):
            law = self.fresh()
            _, ctx = self.episode(self.max_steps, record=True)
            self.run(law, ctx, 0)
            trajectories.append(np.array(ctx.trajectory))
        expect(
            trajectories[0].shape == trajectories[1].shape
            and np.array_equal(trajectories[0], trajectories[1]),
            "two laws built with the same seed drove the same world along different paths",
        )


def control_law_checks(
    make: Maker, world: WorldMaker, *, seed: int, max_steps: int
) -> list[tuple[str, Callable[[], None]]]:
    c = _ControlLawChecks(make, world, seed=seed, max_steps=max_steps)
    return [
        ("check_control_law_acts_only_through_ctx_step", c.acts_only_through_ctx_step),
        ("check_control_law_stops_when_the_episode_ends", c.stops_when_the_episode_ends),
        ("check_control_law_terminates_on_its_own", c.terminates_on_its_own),
        ("check_control_law_is_deterministic", c.is_deterministic),
    ]
