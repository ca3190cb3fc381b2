"""The component interfaces of sopta: the boxes of the paper's Figure 1.

Data flows World -> Sensor -> FeatureLearner -> (State) -> Learner -> Option -> ControlLaw -> World.
Every interface is small on purpose; plugins implement them, the core composes them.
Arrays are numpy float64 unless said otherwise. ``ControlLaw`` and ``Option`` are in
``_options`` beside the ``OptionContext`` they run in (this module imports no other of sopta's).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import numpy as np
from numpy.typing import NDArray

from .._base.errors import SoptaError
from .._base.inputs import checked_input, checked_samples

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "BuildContext",
    "ExplorationReport",
    "Explorer",
    "FeatureLearner",
    "Learner",
    "PrimitiveTransitions",
    "Runner",
    "Sensor",
    "State",
    "Step",
    "World",
]


@dataclass(frozen=True, slots=True)
class BuildContext:
    """What a factory may need besides its own config section.

    Attributes:
        config_dir: directory of the config file that named the component; relative paths in a
            component's config (a map file, say) are resolved against it.
        seed: integer seed for anything the component randomises at construction.
        observation_size: length of the world's observation vector (feature learners).
        n_actions: number of primitive actions / options (learners).
        n_states: number of discrete states, i.e. the feature learner's maximum units (learners).
        n_features: length of the feature (activation) vector (learners).
    """

    config_dir: Path = field(default_factory=Path.cwd)
    seed: int = 0
    observation_size: int | None = None
    n_actions: int | None = None
    n_states: int | None = None
    n_features: int | None = None


class Step(NamedTuple):
    """The outcome of one primitive action in a World with a task.

    A NamedTuple rather than a dataclass: it is built once per primitive step, and a tuple is
    about four times cheaper to create (it is just as immutable).

    Attributes:
        observation: the sensation after the action (a fresh array the caller may keep).
        reward: the reward of this step (collision penalty, terminal reward of Eq. 1, ...).
        terminated: the task ended (goal reached).
        truncated: the episode was cut (step cap) without reaching the goal.
        collided: the move would have collided and was undone.
    """

    observation: FloatArray
    reward: float
    terminated: bool
    truncated: bool
    collided: bool

    @property
    def done(self) -> bool:
        return self.terminated or self.truncated


class Sensor(ABC):
    """Turns the robot's pose in its world into a sensation vector."""

    #: length of the sensation vector
    size: int
    #: bearing of each reading relative to the heading in radians, when readings are ranges
    #: (used to draw prototypes as radial images); None for non-range sensors
    angles: FloatArray | None = None
    #: the largest value a reading can take (maximum range), used to scale plots and as the
    #: upper bound of a Gymnasium observation space (``sopta.envs``)
    max_value: float = 1.0
    #: the smallest value a reading can take (0 for ranges), the lower bound of that space
    min_value: float = 0.0

    @abstractmethod
    def sense(self, pose: FloatArray) -> FloatArray:
        """Return the sensation at ``pose`` = (x, y, theta) as a fresh array of shape (size,)."""


class World(ABC):
    """A robot in an environment with a task: the environment box of Figure 1.

    The world owns the robot's pose. ``move`` is the motor alone (used while exploring);
    ``step`` is the motor plus the task (reward, termination, truncation). Primitive actions are
    integers ``0 .. n_actions-1`` named by ``action_names``.
    """

    action_names: tuple[str, ...]
    sensor: Sensor

    @property
    def n_actions(self) -> int:
        return len(self.action_names)

    @property
    def observation_size(self) -> int:
        return self.sensor.size

    @property
    @abstractmethod
    def pose(self) -> FloatArray:
        """Current pose (x, y, theta) in metres and radians, as a copy."""

    @property
    @abstractmethod
    def odometry(self) -> FloatArray:
        """The robot's own estimate of its pose: (x, y, theta) as a fresh float64 array, in
        the frame of the pose where the episode started, so (0, 0, 0) right after ``reset``
        (and after ``place``).

        Dead reckoning, as a wheeled robot's odometry: the *commanded* motion of every
        primitive (``step`` or ``move``) integrated in order, except a move the bumper reports
        as collided, which leaves the robot, and so the estimate, where it was. Where the
        world's motor is noisy the true motion differs from the command and the estimate
        drifts from the truth within an episode. This, never :attr:`pose`, is what an agent
        that learns may know of where it is; ``peek`` leaves it unchanged."""

    @abstractmethod
    def reset(self, rng: np.random.Generator, *, random_start: bool = False) -> FloatArray:
        """Start an episode (at the task's start pose, or a random free pose) and return the
        first observation."""

    @abstractmethod
    def step(self, action: int) -> Step:
        """Apply a primitive action as part of the task."""

    @abstractmethod
    def move(self, action: int) -> tuple[FloatArray, bool]:
        """Apply a primitive action outside any task; return (observation, collided)."""

    @abstractmethod
    def peek(self, action: int) -> FloatArray:
        """Return the observation the action would produce, without changing any state."""

    def inverse_action(self, action: int) -> int | None:
        """The primitive that undoes ``action``, or None when no primitive does.

        Undoing means: from any pose where ``action`` moved the robot without colliding,
        taking the inverse right after brings the robot back to the pose it started from (the
        laser maze: ahead <-> back, left <-> right). A robot that samples a gradient by trying a
        primitive and coming back (hill climbing's ``sampled`` mode) needs it. Default: None,
        irreversible actions.
        """
        return None

    @abstractmethod
    def observe(self) -> FloatArray:
        """Return the observation at the current pose."""

    @abstractmethod
    def place(self, pose: FloatArray) -> FloatArray:
        """Put the robot at ``pose`` (outside any episode) and return the observation there."""

    @abstractmethod
    def sample_free_pose(self, rng: np.random.Generator) -> FloatArray:
        """A uniformly random collision-free pose."""

    @abstractmethod
    def coverage(self, positions: FloatArray) -> float:
        """Share (0..1) of the free area visited by ``positions`` (shape (n, 2)), on a grid."""

    def render(
        self,
        path: str | Path,
        *,
        trajectory: FloatArray | None = None,
        markers: FloatArray | None = None,
        scan_pose: FloatArray | None = None,
        title: str | None = None,
    ) -> None:
        """Draw the map to a PNG, optionally with a path (n, 2+), pose markers (m, 3) drawn as
        triangles, and the scan taken at ``scan_pose``."""
        raise NotImplementedError(f"{type(self).__name__} cannot render")

    def draw(self, ax: Any) -> None:
        """Draw the map (walls, free space, start, goal) into a matplotlib ``Axes`` in world
        coordinates, so that figures can draw on top of it (the option graph). Optional."""
        raise NotImplementedError(f"{type(self).__name__} cannot draw its map")

    def goal_region(self) -> tuple[FloatArray, float] | None:
        """The task's goal as a place in the map's frame: ``(centre, radius)``, the point
        ``(x, y)`` and the distance from it within which the world's own termination ends the
        episode at the goal. What a command needs to know of a goal (``sopta plan`` looks for
        the states nearest it); the world's reward and termination stay the judges of when it
        is reached. Default: None, the task's goal is not a place the world can name."""
        return None

    def move_goal(self, goal: FloatArray) -> None:
        """Move the task's goal to the point ``goal`` (x, y in the map's frame) for the
        episodes that follow; the radius stays, and the world's own reward and termination
        then say when the new goal is reached (``sopta plan --goal`` uses it). A point that is
        not finite, not of shape (2,), or where the robot cannot be or cannot get to raises
        SoptaError. Default: the world's goal cannot be moved (SoptaError saying so)."""
        raise SoptaError(
            f"{type(self).__name__} cannot move its goal (the world does not implement "
            "World.move_goal)"
        )


class FeatureLearner(ABC):
    """A self-organizing map of sensations: prototypes, winner, activations.

    The activation of unit i for input x is ``-||x - w_i||`` (minus the Euclidean distance), so
    each unit's activation has its maximum, 0, exactly at its prototype: hill-climbing on it
    drives the robot towards the place whose view best matches the prototype. A learner may
    measure the distance in an encoding of the sensation instead (:meth:`encode`): then the
    activation is ``-||encode(x) - unit_codes[i]||`` and ``prototypes`` are the units' views in
    the sensation's own space (for pictures).
    """

    #: input dimension
    dim: int

    @property
    @abstractmethod
    def n_units(self) -> int:
        """Current number of units."""

    @property
    @abstractmethod
    def max_units(self) -> int:
        """Upper bound on n_units over the learner's life (the size of a state table)."""

    @property
    @abstractmethod
    def prototypes(self) -> FloatArray:
        """The prototype (weight) vectors, shape (n_units, dim); do not modify."""

    @abstractmethod
    def partial_fit(self, samples: FloatArray) -> None:
        """Train online on ``samples`` (n, dim), one sample at a time in order."""

    def new_segment(self) -> None:
        """The next sample does not follow the last one in time: the explorer moved the robot
        to another pose (a restart) between them. A learner that uses the order of the walk
        (which samples are a step apart) must not join the two; the default ignores it, as a
        learner of single sensations may. Explorers call it between two samples they train
        on, never before the first."""
        return None

    def encode(self, samples: FloatArray) -> FloatArray:
        """The sensations (n, dim) in the space where this learner measures distance, shape
        (n, code_size). The default is the sensations themselves. A learner with a learned
        encoding overrides it together with :attr:`unit_codes` and with every query
        (``winner``, ``winners``, ``activations``, ``activation``, ``quantization_error``),
        which then hold for ``-||encode(x) - unit_codes[i]||``; the conformance kit checks the
        queries against these two."""
        return checked_samples(samples, self.dim, type(self).__name__)

    @property
    def unit_codes(self) -> FloatArray:
        """Where each unit lives in the space of :meth:`encode`, shape (n_units, code_size):
        the prototypes by default (the units live in the sensations' own space)."""
        return self.prototypes

    @abstractmethod
    def winner(self, x: FloatArray) -> int:
        """Index of the unit whose prototype is closest to ``x``."""

    def winners(self, samples: FloatArray) -> IntArray:
        """Winner of each row of ``samples`` (n, dim), as int64 of shape (n,)."""
        samples = checked_samples(samples, self.dim, type(self).__name__)
        d2 = _squared_distances(samples, self.prototypes)
        return np.asarray(d2.argmin(axis=1), dtype=np.int64)

    def activations(self, x: FloatArray) -> FloatArray:
        """Activation of every unit for ``x``: ``-||x - w_i||``, shape (n_units,)."""
        diff = self.prototypes - checked_input(x, self.dim, type(self).__name__)
        return -np.sqrt(np.einsum("ij,ij->i", diff, diff))

    def activation(self, x: FloatArray, unit: int) -> float:
        """Activation ``-||x - w_unit||`` of one unit."""
        diff = self.prototypes[unit] - checked_input(x, self.dim, type(self).__name__)
        return -float(np.sqrt(diff @ diff))

    def quantization_error(self, samples: FloatArray) -> float:
        """Mean distance from each sample (n, dim) to its winner's prototype."""
        samples = checked_samples(samples, self.dim, type(self).__name__)
        d2 = _squared_distances(samples, self.prototypes)
        return float(np.sqrt(d2.min(axis=1)).mean())

    @abstractmethod
    def save(self, path: str | Path) -> None:
        """Write the learner (state, config and sopta version) to ``path`` in a safe format."""

    @classmethod
    @abstractmethod
    def load(cls, path: str | Path) -> FeatureLearner:
        """Read a learner written by ``save``; a foreign or corrupted file raises SoptaError."""


#: floats one chunk of sample-prototype differences may hold (bounds the memory of the
#: exact distances below)
_CHUNK_FLOATS = 2_000_000


def _squared_distances(samples: FloatArray, prototypes: FloatArray) -> FloatArray:
    """``||x_i - w_j||^2`` from the differences themselves, not |x|^2 - 2 x.w + |w|^2: the
    expansion cancels catastrophically, so a sample equal to a prototype came out 1e-7 away
    (and a learner whose prototypes are real samples, k-medoids, failed the kit)."""
    samples = np.atleast_2d(samples)
    out = np.empty((len(samples), len(prototypes)))
    rows = max(1, _CHUNK_FLOATS // max(1, prototypes.size))
    for start in range(0, len(samples), rows):
        diff = samples[start : start + rows, None, :] - prototypes[None, :, :]
        out[start : start + rows] = np.einsum("ijk,ijk->ij", diff, diff)
    return out


@dataclass(frozen=True, slots=True)
class ExplorationReport:
    """What an exploration phase did.

    Attributes:
        steps: primitive actions taken.
        restarts: times the robot was moved to a new start pose.
        collisions: moves undone because they collided.
        coverage: share of the free area visited (0..1).
        warnings: human-readable warnings (low coverage, ...).
    """

    steps: int
    restarts: int
    collisions: int
    coverage: float
    warnings: tuple[str, ...] = ()


class Explorer(ABC):
    """Drives the robot with primitive actions and feeds the sensations to a feature learner."""

    @abstractmethod
    def explore(
        self, world: World, learner: FeatureLearner, rng: np.random.Generator
    ) -> ExplorationReport:
        """Explore ``world``, training ``learner`` on what the sensor sees."""


class State(NamedTuple):
    """The agent's state as the learner sees it.

    A NamedTuple rather than a frozen dataclass, like :class:`Step`: the agent builds one per
    decision, every primitive step in the primitive condition, and a tuple is about half as
    costly to create (``sopta bench agent``; docs/learning.md).

    Attributes:
        winner: index of the winning unit: the discrete state of tabular learners.
        features: the activation vector of the feature learner: the input of function approximators.
        available: the options that may be chosen here (their initiation sets), a boolean mask
            over the options, or None when every option may be chosen. A learner chooses only
            among the available options, in exploration and greedily alike.
    """

    winner: int
    features: FloatArray
    available: NDArray[np.bool_] | None = None


@dataclass(frozen=True, slots=True)
class PrimitiveTransitions:
    """Primitive transitions ``(x_t, a_t, x_t+1)`` an agent experienced, in the order seen.

    Attributes:
        observations: the sensations ``x_t`` before each move, shape (n, dim).
        actions: the primitives ``a_t``, shape (n,).
        next_observations: the sensations ``x_t+1`` right after, shape (n, dim).
        collided: the move collided (and was undone), shape (n,).
        n_actions: the world's number of primitives (some may never have been taken).
    """

    observations: FloatArray
    actions: IntArray
    next_observations: FloatArray
    collided: BoolArray
    n_actions: int

    def __len__(self) -> int:
        return len(self.actions)


class Learner(ABC):
    """A reinforcement learner over options (an SMDP), in the RL-Glue style.

    Each decision gets the option's discounted return ``R = sum_i gamma^i r_i`` and its
    duration ``k`` (primitive steps); the learner bootstraps with ``gamma^k``.
    """

    #: discount per primitive step
    gamma: float

    @abstractmethod
    def begin_episode(self, state: State) -> int:
        """First decision of an episode: return the option to execute."""

    @abstractmethod
    def step(self, reward: float, duration: int, state: State) -> int:
        """The last option earned ``reward`` over ``duration`` steps and ended in ``state``
        (non-terminal); learn, and return the next option."""

    @abstractmethod
    def end_episode(self, reward: float, duration: int, state: State, *, terminated: bool) -> None:
        """The episode ended after the last option. ``terminated`` is True at a goal (no
        bootstrap) and False when the episode was truncated by the step cap."""

    @abstractmethod
    def greedy(self, state: State) -> int:
        """The option with the highest value in ``state`` (ties broken deterministically)."""

    @abstractmethod
    def save(self, path: str | Path) -> None:
        """Write the learner's state to ``path`` in a safe format (no pickle)."""

    @abstractmethod
    def load(self, path: str | Path) -> None:
        """Restore the state written by ``save``; a foreign or corrupted file raises SoptaError."""


T = TypeVar("T")
R = TypeVar("R")


class Runner(ABC):
    """Executes many independent jobs (runs of an experiment), serially or in parallel."""

    @abstractmethod
    def map(
        self,
        fn: Callable[[T], R],
        items: Sequence[T],
        on_result: Callable[[int, R], None],
    ) -> None:
        """Call ``fn`` on every item (in any order, possibly in other processes); call
        ``on_result(index, result)`` in the calling process as each finishes. ``fn`` and the
        items are picklable. The first failing job raises its error here."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release workers."""
