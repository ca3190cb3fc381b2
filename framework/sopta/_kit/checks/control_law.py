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
from .compiled import compiled_control_law_check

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

    def inverse_action(self, action: int) -> int | None:
        # what the motor knows of its own commands, not the simulator's state: a law may ask
        # (a sampled climb undoes each sample with it)
        return self.inner.inverse_action(action)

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


class _Reprototyped(FeatureLearner):
    """A feature learner whose queries are those of ``inner`` (winner, activations, encoding)
    but whose ``prototypes`` are another array: what a learner with its own encoding looks like
    to a law, whose activation is not the distance to its prototypes."""

    def __init__(self, inner: FeatureLearner, prototypes: FloatArray) -> None:
        self.inner = inner
        self.dim = inner.dim
        self._prototypes = np.array(prototypes, dtype=np.float64)
        self._prototypes.flags.writeable = False

    @property
    def n_units(self) -> int:
        return self.inner.n_units

    @property
    def max_units(self) -> int:
        return self.inner.max_units

    @property
    def prototypes(self) -> FloatArray:
        return self._prototypes

    def partial_fit(self, samples: FloatArray) -> None:
        raise AssertionError("a control law trained the feature learner (partial_fit)")

    def encode(self, samples: FloatArray) -> FloatArray:
        return self.inner.encode(samples)

    @property
    def unit_codes(self) -> FloatArray:
        return self.inner.unit_codes

    def winner(self, x: FloatArray) -> int:
        return self.inner.winner(x)

    def winners(self, samples: FloatArray) -> Any:
        return self.inner.winners(samples)

    def activations(self, x: FloatArray) -> FloatArray:
        return self.inner.activations(x)

    def activation(self, x: FloatArray, unit: int) -> float:
        return self.inner.activation(x, unit)

    def quantization_error(self, samples: FloatArray) -> float:
        return self.inner.quantization_error(samples)

    def save(self, path: Any) -> None:
        raise AssertionError("a control law saved the feature learner")

    @classmethod
    def load(cls, path: Any) -> FeatureLearner:
        raise AssertionError("a control law loaded a feature learner")


def _other_prototypes(features: FeatureLearner) -> FloatArray:
    """The prototypes in reverse order (shifted too, should they read the same backwards)."""
    prototypes = np.array(features.prototypes, dtype=np.float64)
    other = prototypes[::-1].copy()
    if np.array_equal(other, prototypes):
        other = other + 1.0
    return other


class _ControlLawChecks:
    def __init__(self, make: Maker, world: WorldMaker, *, seed: int, max_steps: int) -> None:
        self.make = make
        self.world = world
        self.seed = seed
        self.max_steps = max_steps

    def fresh(
        self, features_of: Callable[[FeatureLearner], FeatureLearner] | None = None
    ) -> ControlLaw:
        law = self.make(BuildContext(seed=self.seed))
        expect_built(law, ControlLaw)
        if isinstance(law, LearnedControlLaw):
            # as the core does: fit it on a random walk through the ground world first
            world, features = self.world(self.max_steps)
            if features_of is not None:
                features = features_of(features)
            recorder = TransitionRecorder(law.max_transitions)
            walk = recorder.wrap(world)
            rng = np.random.default_rng(self.seed)
            for _ in range(5):
                walk.place(world.sample_free_pose(rng))
                for _ in range(100):
                    walk.move(int(rng.integers(world.n_actions)))
            law.fit(recorder.transitions(), features, np.random.default_rng(self.seed))
        return law

    def episode(
        self,
        cap: int,
        *,
        record: bool = False,
        features_of: Callable[[FeatureLearner], FeatureLearner] | None = None,
    ) -> tuple[_Watched, OptionContext]:
        world, features = self.world(cap)
        if features_of is not None:
            features = features_of(features)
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
            # the motor moves of ctx.peek_path (a counted look along a path) are the core's
            calls = dict(watched.calls)
            calls["move"] = calls.get("move", 0) - ctx.lookahead_moves
            allowed = ("step", "peek", "pose", "odometry")
            other = {k: v for k, v in calls.items() if k not in allowed and v != 0}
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

    def follows_the_learners_activation(self) -> None:
        # Twice from every primitive, over the same learner's queries (winner, activation,
        # encoding): once with its own prototypes, once with other prototypes. The activation
        # a law climbs is the learner's (FeatureLearner.activation; -||encode(x) - c_j||), and
        # a learner with its own encoding (the laplacian features) does not measure the
        # distance to its prototypes, so the paths must not differ.
        def honest(features: FeatureLearner) -> FeatureLearner:
            return _Reprototyped(features, features.prototypes)

        def misleading(features: FeatureLearner) -> FeatureLearner:
            return _Reprototyped(features, _other_prototypes(features))

        for action in range(len(self.world(self.max_steps)[0].action_names)):
            paths = []
            for features_of in (honest, misleading):
                law = self.fresh(features_of)
                _, ctx = self.episode(self.max_steps, record=True, features_of=features_of)
                self.run(law, ctx, action)
                paths.append(np.array(ctx.trajectory))
            expect(
                paths[0].shape == paths[1].shape and np.array_equal(paths[0], paths[1]),
                f"ControlLaw.run(ctx, {action}) drove another path when only the feature "
                "learner's prototypes changed (its winner and activation stayed the same): the "
                "law climbs something other than the learner's activation (use "
                "features.activation / activations, or encode and unit_codes; a learner with "
                "its own encoding does not measure the distance to its prototypes)",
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
        (
            "check_control_law_compiled_form_agrees",
            compiled_control_law_check(c.fresh, world, seed=seed, max_steps=max_steps),
        ),
        ("check_control_law_follows_the_learners_activation", c.follows_the_learners_activation),
    ]
