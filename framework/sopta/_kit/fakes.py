"""Fakes of every sopta interface, for tests of plugins and of the core (``sopta.testing``).

They are small, deterministic and honest implementations (not mocks), and each passes the
conformance kit: a one-dimensional corridor world, a feature learner with fixed prototypes, a
learner that follows a fixed policy, a control law that repeats its action, a random explorer
and a serial runner.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TypeVar

import numpy as np

from .._base.errors import SoptaError
from .._base.inputs import checked_input, checked_samples
from .._base.state_io import load_state, save_state
from .._runtime.interfaces import (
    ExplorationReport,
    Explorer,
    FeatureLearner,
    FloatArray,
    Learner,
    Runner,
    Sensor,
    State,
    Step,
    World,
)
from .._runtime.options import ControlLaw, OptionContext
from ..jobs import JobFailure, run_job

__all__ = [
    "CorridorSensor",
    "FakeControlLaw",
    "FakeExplorer",
    "FakeFeatureLearner",
    "FakeLearner",
    "FakeRunner",
    "FakeWorld",
]


class CorridorSensor(Sensor):
    """Senses a position on a line as a smooth bump code: reading j = exp(-(x - c_j)^2)."""

    def __init__(self, length: float, size: int = 8) -> None:
        self.size = size
        self.centres = np.linspace(0.0, length, size)
        self.angles = None
        self.max_value = 1.0

    def sense(self, pose: FloatArray) -> FloatArray:
        return np.exp(-((pose[0] - self.centres) ** 2))


#: what each FakeWorld primitive commands: (dx, dy, dtheta)
_FAKE_COMMANDS = {
    0: (1.0, 0.0, 0.0),
    1: (-1.0, 0.0, 0.0),
    2: (0.0, 0.0, np.pi / 20),
    3: (0.0, 0.0, -np.pi / 20),
}


class FakeWorld(World):
    """A corridor [0, length]: 'ahead' adds 1 to x, 'back' subtracts 1, 'left'/'right' turn.

    Leaving the corridor is a collision (undone, reward -5). Reaching x >= goal terminates with
    reward ``10 * (goal - start)`` scaled like Eq. 1; ``max_steps`` truncates.
    """

    action_names = ("ahead", "back", "left", "right")

    def __init__(self, length: int = 10, goal: int | None = None, max_steps: int = 100) -> None:
        self.length = length
        self.goal = length if goal is None else goal
        self.max_steps = max_steps
        self.sensor = CorridorSensor(length)
        self._pose = np.zeros(3)
        self._odometry = np.zeros(3)
        self._steps = 0

    @property
    def pose(self) -> FloatArray:
        return self._pose.copy()

    @property
    def odometry(self) -> FloatArray:
        """The commanded moves since the episode's start: +-1 along x, +-pi/20 of heading."""
        return self._odometry.copy()

    def _dead_reckon(self, action: int, collided: bool) -> None:
        # the command of each primitive; an action the world refuses never gets here, but a
        # subclass that accepts any (the kit's broken examples) moves the estimate by nothing
        if not collided:
            self._odometry += _FAKE_COMMANDS.get(action, (0.0, 0.0, 0.0))

    def _moved(self, action: int) -> tuple[FloatArray, bool]:
        pose = self._pose.copy()
        if action == 0:
            pose[0] += 1.0
        elif action == 1:
            pose[0] -= 1.0
        elif action == 2:
            pose[2] += np.pi / 20
        elif action == 3:
            pose[2] -= np.pi / 20
        else:
            raise SoptaError(f"unknown action {action}")
        if not 0.0 <= pose[0] <= self.length:
            return self._pose.copy(), True
        return pose, False

    def reset(self, rng: np.random.Generator, *, random_start: bool = False) -> FloatArray:
        self._pose = np.zeros(3)
        if random_start:
            self._pose[0] = float(rng.integers(0, self.goal))
        self._steps = 0
        self._odometry = np.zeros(3)
        return self.observe()

    def step(self, action: int) -> Step:
        self._pose, collided = self._moved(action)
        self._dead_reckon(action, collided)
        self._steps += 1
        terminated = self._pose[0] >= self.goal
        truncated = not terminated and self._steps >= self.max_steps
        reward = -5.0 if collided else 0.0
        if terminated or truncated:
            reward += 10.0 * float(self._pose[0])
        return Step(self.observe(), reward, bool(terminated), bool(truncated), collided)

    def move(self, action: int) -> tuple[FloatArray, bool]:
        self._pose, collided = self._moved(action)
        self._dead_reckon(action, collided)
        return self.observe(), collided

    def peek(self, action: int) -> FloatArray:
        pose, _ = self._moved(action)
        return self.sensor.sense(pose)

    def inverse_action(self, action: int) -> int:
        """ahead <-> back, left <-> right."""
        if not 0 <= action < 4:
            raise SoptaError(f"unknown action {action}")
        return (1, 0, 3, 2)[action]

    def observe(self) -> FloatArray:
        return self.sensor.sense(self._pose)

    def place(self, pose: FloatArray) -> FloatArray:
        self._pose = np.asarray(pose, dtype=np.float64).copy()
        self._odometry = np.zeros(3)
        return self.observe()

    def sample_free_pose(self, rng: np.random.Generator) -> FloatArray:
        return np.array([float(rng.integers(0, self.length + 1)), 0.0, 0.0])

    def coverage(self, positions: FloatArray) -> float:
        cells = np.unique(np.clip(np.round(positions[:, 0]), 0, self.length))
        return len(cells) / (self.length + 1)


class FakeFeatureLearner(FeatureLearner):
    """Fixed prototypes; ``partial_fit`` only counts samples."""

    def __init__(self, prototypes: FloatArray) -> None:
        self._prototypes = np.array(prototypes, dtype=np.float64)
        self._prototypes.flags.writeable = False  # fixed: nobody may change them
        self.dim = self._prototypes.shape[1]
        self.samples_seen = 0

    @classmethod
    def for_world(cls, world: World, n_units: int = 5) -> FakeFeatureLearner:
        if not isinstance(world, FakeWorld):
            raise SoptaError("for_world needs a FakeWorld")
        xs = np.linspace(0, world.length, n_units)
        return cls(np.stack([world.sensor.sense(np.array([x, 0.0, 0.0])) for x in xs]))

    @property
    def n_units(self) -> int:
        return len(self._prototypes)

    @property
    def max_units(self) -> int:
        return len(self._prototypes)

    @property
    def prototypes(self) -> FloatArray:
        return self._prototypes

    def partial_fit(self, samples: FloatArray) -> None:
        self.samples_seen += len(checked_samples(samples, self.dim, "fake feature learner"))

    def winner(self, x: FloatArray) -> int:
        diff = self._prototypes - checked_input(x, self.dim, "fake feature learner")
        distances = np.einsum("ij,ij->i", diff, diff)
        if not np.all(np.isfinite(distances)):
            raise SoptaError("fake feature learner: the input contains NaN or infinite values")
        return int(distances.argmin())

    def save(self, path: str | Path) -> None:
        save_state(
            path,
            kind="feature_learner",
            name="fake",
            arrays={"prototypes": self._prototypes},
            meta={"samples_seen": self.samples_seen},
        )

    @classmethod
    def load(cls, path: str | Path) -> FakeFeatureLearner:
        arrays, meta = load_state(path, kind="feature_learner", name="fake")
        if "prototypes" not in arrays or arrays["prototypes"].ndim != 2:
            raise SoptaError(f"{path}: fake feature learner state has no (n, dim) prototypes")
        learner = cls(arrays["prototypes"])
        learner.samples_seen = int(meta.get("samples_seen", 0))
        return learner


class FakeLearner(Learner):
    """Always chooses ``action`` (the first offered option after it when the state does not
    offer it); records every call so tests can check what it was told.

    Given ``n_states`` / ``n_features`` it refuses states outside them, as a real learner must.
    """

    def __init__(
        self,
        action: int = 0,
        gamma: float = 1.0,
        *,
        n_states: int | None = None,
        n_features: int | None = None,
    ) -> None:
        self.action = action
        self.gamma = gamma
        self.n_states = n_states
        self.n_features = n_features
        self.calls: list[tuple[str, float, int, int]] = []
        self._in_episode = False

    def _check(self, state: State, duration: int | None = None) -> None:
        if self.n_states is not None and not 0 <= state.winner < self.n_states:
            raise SoptaError(f"fake learner: state {state.winner} outside 0..{self.n_states - 1}")
        if self.n_features is not None and state.features.shape != (self.n_features,):
            raise SoptaError(f"fake learner: features of shape {state.features.shape}")
        if duration is not None:
            if not self._in_episode:
                raise SoptaError("fake learner: step() or end_episode() before begin_episode()")
            if duration < 1:
                raise SoptaError(f"fake learner: an option lasted {duration} steps")

    def _choice(self, state: State) -> int:
        offered = state.available
        if offered is None or offered[self.action]:
            return self.action
        n = len(offered)
        return next(a % n for a in range(self.action, self.action + n) if offered[a % n])

    def begin_episode(self, state: State) -> int:
        self._check(state)
        self._in_episode = True
        self.calls.append(("begin", 0.0, 0, state.winner))
        return self._choice(state)

    def step(self, reward: float, duration: int, state: State) -> int:
        self._check(state, duration)
        self.calls.append(("step", reward, duration, state.winner))
        return self._choice(state)

    def end_episode(self, reward: float, duration: int, state: State, *, terminated: bool) -> None:
        self._check(state, duration)
        self._in_episode = False
        self.calls.append(("end" if terminated else "truncated", reward, duration, state.winner))

    def greedy(self, state: State) -> int:
        return self._choice(state)

    def save(self, path: str | Path) -> None:
        save_state(path, kind="learner", name="fake", arrays={"action": np.array(self.action)})

    def load(self, path: str | Path) -> None:
        arrays, _ = load_state(path, kind="learner", name="fake")
        if "action" not in arrays:
            raise SoptaError(f"{path}: fake learner state has no action")
        self.action = int(arrays["action"])


class FakeControlLaw(ControlLaw):
    """Repeats the option's primitive ``steps`` times (fewer if the episode ends)."""

    def __init__(self, steps: int = 3) -> None:
        self.steps = steps

    def run(self, ctx: OptionContext, action: int) -> None:
        for _ in range(self.steps):
            if not ctx.step(action):
                return


class FakeExplorer(Explorer):
    """Moves ahead/back at random for ``steps`` steps, training the learner on every sensation."""

    def __init__(self, steps: int = 50) -> None:
        self.steps = steps

    def explore(
        self, world: World, learner: FeatureLearner, rng: np.random.Generator
    ) -> ExplorationReport:
        world.reset(rng)
        collisions = 0
        positions = []
        for action in rng.integers(0, 2, size=self.steps):
            observation, collided = world.move(int(action))
            collisions += collided
            learner.partial_fit(observation[None, :])
            positions.append(world.pose[:2])
        return ExplorationReport(
            steps=self.steps,
            restarts=0,
            collisions=collisions,
            coverage=world.coverage(np.array(positions)),
        )


T = TypeVar("T")
R = TypeVar("R")


class FakeRunner(Runner):
    """Runs every job in order in this process; the first failure is a SoptaError naming the
    job, with its traceback."""

    def map(
        self, fn: Callable[[T], R], items: Sequence[T], on_result: Callable[[int, R], None]
    ) -> None:
        for index, item in enumerate(items):
            result = run_job(fn, item)
            if isinstance(result, JobFailure):
                raise result.as_error(index, len(items))
            on_result(index, result)
