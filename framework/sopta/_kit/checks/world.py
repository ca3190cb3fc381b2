"""``check_world``: the contract of :class:`sopta.World`, one check per sentence."""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterator
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..._base.errors import SoptaError
from ..._runtime.interfaces import BuildContext, Sensor, Step, World
from ._core import Maker, Skip, expect, expect_built, expect_soptaerror

__all__ = ["world_checks"]


def _is_observation(value: Any, size: int) -> str | None:
    if not isinstance(value, np.ndarray):
        return f"a {type(value).__name__}, not a numpy array"
    if value.dtype != np.float64 or value.shape != (size,):
        return f"an array of dtype {value.dtype} and shape {value.shape}, not float64 ({size},)"
    if not np.all(np.isfinite(value)):
        return "an array with NaN or infinite values"
    return None


def _refused(call: Callable[[int], object], action: int, what: str) -> str | None:
    return expect_soptaerror(lambda: call(action), what)


def _goal_region_problem(region: Any) -> str | None:
    if not isinstance(region, tuple) or len(region) != 2:
        return f"got {region!r}"
    centre, radius = region
    centre = np.asarray(centre)
    if centre.shape != (2,) or not np.all(np.isfinite(centre)):
        return f"the centre is {centre!r}"
    if not isinstance(radius, (float, int, np.floating)) or not 0.0 < radius < np.inf:
        return f"the radius is {radius!r}"
    return None


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


class _WorldChecks:
    def __init__(self, make: Maker, *, seed: int, steps: int, deterministic: bool) -> None:
        self.make = make
        self.seed = seed
        self.steps = steps
        self.deterministic = deterministic

    def fresh(self) -> World:
        world = self.make(BuildContext(seed=self.seed))
        expect_built(world, World)
        return world

    def rng(self) -> np.random.Generator:
        return np.random.default_rng(self.seed)

    def walk(self, world: World, rng: np.random.Generator) -> Iterator[tuple[int, Step]]:
        """``steps`` random actions of the task, resetting when an episode ends."""
        world.reset(rng)
        actions = rng.integers(0, world.n_actions, size=self.steps)
        for action in actions.tolist():
            step = world.step(action)
            yield action, step
            if isinstance(step, Step) and step.done:
                world.reset(rng)

    # -- checks -------------------------------------------------------------------------------
    def attributes(self) -> None:
        world = self.fresh()
        names = world.action_names
        expect(
            isinstance(names, tuple) and names and all(isinstance(n, str) for n in names),
            f"World.action_names must be a non-empty tuple of str; got {names!r}",
        )
        expect(world.n_actions == len(names), "World.n_actions must be len(action_names)")
        expect(isinstance(world.sensor, Sensor), "World.sensor must be a sopta.Sensor")
        size = world.sensor.size
        expect(isinstance(size, int) and size >= 1, f"Sensor.size must be an int >= 1; got {size}")
        expect(world.observation_size == size, "World.observation_size must be the sensor's size")
        angles = world.sensor.angles
        expect(
            angles is None or np.asarray(angles).shape == (size,),
            f"Sensor.angles must be None or of shape ({size},); got {angles!r}",
        )

    def reset(self) -> None:
        world = self.fresh()
        first = world.reset(self.rng())
        problem = _is_observation(first, world.observation_size)
        expect(problem is None, f"World.reset(rng) returned {problem}")
        expect(
            np.array_equal(first, world.observe()),
            "World.observe() right after reset(rng) differs from the observation reset returned",
        )
        pose = world.pose
        expect(
            isinstance(pose, np.ndarray) and pose.shape == (3,) and np.all(np.isfinite(pose)),
            f"World.pose must be a finite array (x, y, theta) of shape (3,); got {pose!r}",
        )

    def reset_is_seeded(self) -> None:
        if not self.deterministic:
            raise Skip("the world is not deterministic (deterministic=False)")
        # several episodes from one generator: a small world may draw the same random start
        # twice by chance, five times in a row it practically never does
        runs = []
        for _ in range(2):
            world = self.fresh()
            rng = self.rng()
            starts, trace = [], []
            for _episode in range(5):
                starts.append(world.reset(rng, random_start=True))
                trace += [(action, step) for action, step in self.walk(world, rng)]
            runs.append((world.pose, starts, trace))
        (pose_a, start_a, trace_a), (pose_b, start_b, trace_b) = runs
        expect(
            all(np.array_equal(a, b) for a, b in zip(start_a, start_b, strict=True)),
            "World.reset(rng, random_start=True) with generators of the same seed gave "
            "different observations",
        )
        for i, ((_, a), (_, b)) in enumerate(zip(trace_a, trace_b, strict=True)):
            same = (
                np.array_equal(a.observation, b.observation)
                and a.reward == b.reward
                and (a.terminated, a.truncated, a.collided)
                == (b.terminated, b.truncated, b.collided)
            )
            expect(same, f"two worlds with the same seed and actions differ at step {i}")
        expect(np.array_equal(pose_a, pose_b), "two worlds with the same seed end at other poses")

    def step_fields(self) -> None:
        world = self.fresh()
        size = world.observation_size
        for i, (action, step) in enumerate(self.walk(world, self.rng())):
            where = f"World.step({action}) (step {i})"
            expect(isinstance(step, Step), f"{where} returned a {type(step).__name__}, not a Step")
            problem = _is_observation(step.observation, size)
            expect(problem is None, f"{where} gave an observation that is {problem}")
            expect(
                isinstance(step.reward, (float, int, np.floating)) and np.isfinite(step.reward),
                f"{where} gave a reward that is not a finite number: {step.reward!r}",
            )
            flags = (step.terminated, step.truncated, step.collided)
            expect(all(_is_bool(f) for f in flags), f"{where} flags are not bools: {flags!r}")
            expect(
                not (step.terminated and step.truncated),
                f"{where} is both terminated and truncated (the goal wins over the step cap)",
            )
            if not step.done:
                expect(
                    np.array_equal(step.observation, world.observe()),
                    f"World.observe() after {where} differs from the Step's observation",
                )

    def observations_are_fresh(self) -> None:
        world = self.fresh()
        observation = world.reset(self.rng())
        kept = world.observe().copy()
        again = world.observe()
        expect(
            np.array_equal(again, kept),
            "World.observe() called twice at one pose gave two readings (observe() repeats "
            "the reading of the current pose: a noisy sensor draws its noise once per pose "
            "change, so that step, observe and the winner agree)",
        )
        observation += 1.0
        expect(
            np.array_equal(world.observe(), kept),
            "changing the array World.reset returned changed the world's later observations "
            "(return a fresh array)",
        )
        again += 1.0
        expect(
            np.array_equal(world.observe(), kept),
            "changing the array World.observe() returned changed the next reading (return a "
            "fresh array)",
        )
        peeked = world.peek(0)
        peeked += 1.0
        expect(
            np.array_equal(world.observe(), kept),
            "changing the array World.peek() returned changed the reading at the current pose "
            "(return a fresh array)",
        )
        pose = world.pose
        before = pose.copy()
        pose += 1.0
        expect(np.array_equal(world.pose, before), "World.pose must return a copy")
        step = world.step(0)
        held = step.observation.copy()
        world.reset(self.rng())
        expect(
            np.array_equal(step.observation, held),
            "a Step's observation changed after a later call (return a fresh array)",
        )

    def peek_changes_nothing(self) -> None:
        world = self.fresh()
        world.reset(self.rng())
        for action in range(world.n_actions):
            pose, observation = world.pose, world.observe()
            peeked = world.peek(action)
            problem = _is_observation(peeked, world.observation_size)
            expect(problem is None, f"World.peek({action}) returned {problem}")
            expect(
                np.array_equal(world.pose, pose) and np.array_equal(world.observe(), observation),
                f"World.peek({action}) moved the robot or changed what it observes",
            )
            if self.deterministic:
                moved, _ = world.move(action)
                expect(
                    np.allclose(moved, peeked, rtol=0.0, atol=1e-9),
                    f"World.peek({action}) differs from the observation World.move({action}) "
                    f"then gives (largest difference {np.abs(moved - peeked).max():.3g})",
                )
                world.place(pose)

    def move(self) -> None:
        world = self.fresh()
        world.reset(self.rng())
        actions = self.rng().integers(0, world.n_actions, size=self.steps)
        for action in actions.tolist():
            before = world.pose
            result = world.move(action)
            expect(
                isinstance(result, tuple) and len(result) == 2,
                f"World.move({action}) must return (observation, collided); got {result!r}",
            )
            observation, collided = result
            problem = _is_observation(observation, world.observation_size)
            expect(problem is None, f"World.move({action}) gave an observation that is {problem}")
            expect(_is_bool(collided), f"World.move({action}) collided flag is {collided!r}")
            if collided:
                expect(
                    np.allclose(world.pose[:2], before[:2]),
                    f"World.move({action}) collided but the robot's position changed (a "
                    "colliding move is undone)",
                )

    def odometry(self) -> None:
        """The robot's own dead reckoning (``World.odometry``): (0, 0, 0) after ``reset`` and
        ``place``, a copy, unchanged by ``peek`` and by a collided move, moved by a move that
        was not; never the simulator's pose."""
        world = self.fresh()
        rng = self.rng()
        world.reset(rng)

        def reading(after: str) -> np.ndarray:
            value = world.odometry
            expect(
                isinstance(value, np.ndarray)
                and value.shape == (3,)
                and bool(np.all(np.isfinite(value))),
                f"World.odometry must be a finite array (x, y, theta) of shape (3,) (after "
                f"{after}); got {value!r}",
            )
            return value

        start = reading("reset")
        pose = world.pose
        if not np.allclose(pose, 0.0):
            expect(
                not np.allclose(start, pose),
                "World.odometry right after reset equals the simulator's pose: the odometry is "
                "the robot's own estimate since the start, not the pose in the map",
            )
        expect(
            np.allclose(start, 0.0),
            f"World.odometry right after reset(rng) is {start.tolist()}: it starts at (0, 0, 0), "
            "the pose where the episode started, in the robot's own frame",
        )
        start += 1.0
        expect(np.allclose(world.odometry, 0.0), "World.odometry must return a copy")
        moved = False
        for action in rng.integers(0, world.n_actions, size=self.steps).tolist():
            before = reading("a move")
            world.peek(action)
            expect(
                np.array_equal(world.odometry, before),
                f"World.peek({action}) changed World.odometry (a look ahead moves nothing)",
            )
            _, collided = world.move(action)
            after = reading(f"move({action})")
            if collided:
                expect(
                    np.array_equal(after, before),
                    f"World.move({action}) collided but World.odometry changed from "
                    f"{before.tolist()} to {after.tolist()} (the bumper tells the robot that "
                    "it did not move)",
                )
            elif not np.allclose(after, before):
                moved = True
        if not moved:
            raise Skip(f"no move changed World.odometry in {self.steps} random moves")
        world.place(world.sample_free_pose(rng))
        expect(
            np.allclose(reading("place"), 0.0),
            "World.odometry after place(pose) must be (0, 0, 0): the robot's frame starts again",
        )

    def place_then_observe(self) -> None:
        world = self.fresh()
        first = world.sample_free_pose(self.rng())
        again = world.sample_free_pose(self.rng())
        expect(
            isinstance(first, np.ndarray) and first.shape == (3,) and np.all(np.isfinite(first)),
            f"World.sample_free_pose(rng) must give a finite (3,) array; got {first!r}",
        )
        if self.deterministic:
            expect(
                np.array_equal(first, again),
                "World.sample_free_pose with generators of the same seed gave different poses",
            )
        observation = world.place(first)
        problem = _is_observation(observation, world.observation_size)
        expect(problem is None, f"World.place(pose) returned {problem}")
        expect(
            np.allclose(world.pose, first),
            f"after World.place({first.tolist()}) the pose is {world.pose.tolist()}",
        )
        expect(
            np.array_equal(observation, world.observe()),
            "World.place(pose) returned another observation than World.observe() gives there",
        )

    def coverage(self) -> None:
        world = self.fresh()
        rng = self.rng()
        world.reset(rng)
        positions = [world.pose[:2]]
        for _ in range(min(self.steps, 50)):
            world.move(int(rng.integers(world.n_actions)))
            positions.append(world.pose[:2])
        visited = np.array(positions, dtype=np.float64)
        share = world.coverage(visited)
        expect(
            isinstance(share, (float, np.floating)) and 0.0 <= share <= 1.0,
            f"World.coverage(positions) must be a float in [0, 1]; got {share!r}",
        )
        more = world.coverage(np.concatenate([visited, visited]))
        expect(more == share, "World.coverage changed when the same positions were repeated")

    def inverse_action_undoes(self) -> None:
        """``inverse_action(a)`` is an action index or None, and where ``a`` moved the robot
        without colliding, the inverse right after brings it back to the pose it left."""
        world = self.fresh()
        rng = self.rng()
        inverses = [world.inverse_action(a) for a in range(world.n_actions)]
        for action, inverse in enumerate(inverses):
            expect(
                inverse is None
                or (
                    isinstance(inverse, (int, np.integer))
                    and not isinstance(inverse, bool)
                    and 0 <= inverse < world.n_actions
                ),
                f"World.inverse_action({action}) must be an action 0..{world.n_actions - 1} or "
                f"None; got {inverse!r}",
            )
        checked = 0
        for _ in range(max(4, min(self.steps, 40))):
            start = world.sample_free_pose(rng)
            for action, inverse in enumerate(inverses):
                if inverse is None:
                    continue
                world.place(start)
                _, collided = world.move(action)
                if collided or np.allclose(world.pose, start):
                    continue
                _, collided_back = world.move(int(inverse))
                back = world.pose
                gap = np.abs(back - start)
                gap[2] = abs(float(np.angle(np.exp(1j * (back[2] - start[2])))))
                expect(
                    not collided_back and bool(np.all(gap <= 1e-6)),
                    f"World.inverse_action({action}) = {inverse}, but from pose "
                    f"{start.tolist()} move({action}) then move({inverse}) ended at "
                    f"{back.tolist()}"
                    + (" (the way back collided)" if collided_back else "")
                    + " (the inverse must bring the robot back where the action moved it "
                    "from; return None for an action that no primitive undoes)",
                )
                checked += 1
        if not any(inverse is not None for inverse in inverses):
            raise Skip(
                "World.inverse_action gives None for every action (hill climbing's 'sampled' "
                "mode and forbid_inverse cannot be used with this world)"
            )
        if checked == 0:
            raise Skip("no action with an inverse moved the robot from the poses sampled")

    def draw(self) -> None:
        """``draw(ax)`` draws the map into a matplotlib Axes (Figure 5's option graph and
        ``sopta map`` draw on it); a world without it gets no such figure, and is told so."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        world = self.fresh()
        world.reset(self.rng())
        figure, ax = plt.subplots()
        try:
            try:
                world.draw(ax)
            except NotImplementedError:
                raise Skip(
                    "World.draw(ax) is not implemented: the option graph and `sopta map` draw "
                    "no picture for this world"
                ) from None
            drawn = len(ax.lines) + len(ax.patches) + len(ax.collections) + len(ax.images)
            expect(drawn > 0, "World.draw(ax) drew nothing into the Axes")
        finally:
            plt.close(figure)

    def refuses_bad_actions(self) -> None:
        world = self.fresh()
        world.reset(self.rng())
        problems = []
        calls: dict[str, Callable[[int], object]] = {
            "step": world.step,
            "move": world.move,
            "peek": world.peek,
        }
        for bad in (world.n_actions, -1):
            for name, call in calls.items():
                problems.append(_refused(call, bad, f"World.{name}({bad})"))
        found = [p for p in problems if p is not None]
        expect(not found, "; ".join(found) + f" (actions are 0..{world.n_actions - 1})")

    def goal(self) -> None:
        world = self.fresh()
        movable = type(world).move_goal is not World.move_goal
        region = world.goal_region()
        if region is None and not movable:
            raise Skip("the world names no goal region and cannot move its goal")
        expect(
            region is not None,
            "World.move_goal is implemented but World.goal_region() is None: a world that moves "
            "its goal must say where it is",
        )
        assert region is not None
        problem = _goal_region_problem(region)
        expect(
            problem is None, f"World.goal_region() must be (centre (x, y), radius > 0): {problem}"
        )
        if not movable:
            return
        for bad in (np.array([np.nan, 0.0]), np.zeros(3)):
            refused = expect_soptaerror(partial(world.move_goal, bad), "World.move_goal")
            expect(refused is None, f"{refused} for the goal {bad.tolist()}")
        # the goal moved to the start: some primitive step from there must end at the goal
        world.reset(self.rng())
        start = world.pose[:2].copy()
        refused = None
        try:
            world.move_goal(start.copy())
        except SoptaError as exc:
            refused = str(exc)
        expect(
            refused is None,
            f"World.move_goal({start.tolist()}), the start position, raised SoptaError: {refused}",
        )
        moved = world.goal_region()
        expect(
            moved is not None and np.allclose(moved[0], start),
            f"after World.move_goal({start.tolist()}) World.goal_region() is {moved!r}",
        )
        ended = []
        for action in range(world.n_actions):
            world.reset(self.rng())
            ended.append(bool(world.step(action).terminated))
        expect(
            any(ended),
            f"after World.move_goal({start.tolist()}) (the start) no primitive step from the "
            "start ended the episode at the goal: the world's termination must follow the goal",
        )

    def render(self, enabled: bool) -> Callable[[], None]:
        def check() -> None:
            if not enabled:
                raise Skip("render=False")
            world = self.fresh()
            world.reset(self.rng())
            with tempfile.TemporaryDirectory() as tmp:
                target = Path(tmp) / "world.png"
                try:
                    world.render(target, trajectory=np.array([world.pose]), title="check")
                except NotImplementedError:
                    raise Skip("World.render is not implemented") from None
                expect(target.is_file(), "World.render(path) wrote no file")
                expect(
                    target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n",
                    "World.render(path) did not write a PNG",
                )

        return check


def world_checks(
    make: Maker, *, seed: int, steps: int, deterministic: bool, render: bool
) -> list[tuple[str, Callable[[], None]]]:
    c = _WorldChecks(make, seed=seed, steps=steps, deterministic=deterministic)
    return [
        ("check_world_attributes", c.attributes),
        ("check_world_reset", c.reset),
        ("check_world_reset_is_seeded", c.reset_is_seeded),
        ("check_world_step_fields", c.step_fields),
        ("check_world_observations_are_fresh", c.observations_are_fresh),
        ("check_world_peek_changes_nothing", c.peek_changes_nothing),
        ("check_world_move", c.move),
        ("check_world_odometry", c.odometry),
        ("check_world_place_then_observe", c.place_then_observe),
        ("check_world_coverage", c.coverage),
        ("check_world_inverse_action_undoes", c.inverse_action_undoes),
        ("check_world_draw", c.draw),
        ("check_world_refuses_bad_actions", c.refuses_bad_actions),
        ("check_world_goal", c.goal),
        ("check_world_render", c.render(render)),
    ]
