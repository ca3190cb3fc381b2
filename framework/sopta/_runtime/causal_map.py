"""The causal level of the Spatial Semantic Hierarchy: what the high-level actions do.

The paper's future work: "use the learned high-level actions to build a causal model, in the form
of the transition function T(s, a, s') that predicts the succeeding state given a starting state
and an action". A :class:`CausalMap` records every option an agent executes as a transition

    (distinctive state s, option o) -> (next distinctive state s', primitive steps k,
                                        reward r, pose reached)

and answers queries about them: the outcomes of (s, o) with their frequencies, durations and
rewards, and where in the world each distinctive state was reached. Diagnostics (``sopta
inspect``), the option-graph figure and planning read it; nothing in it knows the world's map.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .._base.errors import SoptaError
from .interfaces import FloatArray, IntArray

__all__ = ["CausalMap", "Outcomes", "StatePoses", "OptionTransitions"]

BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class OptionTransitions:
    """A batch of option executions (typically one episode's), one row per execution.

    Attributes:
        state: distinctive state (the winner) where each option started, shape (n,).
        option: index of the option executed, shape (n,).
        next_state: the winner where it ended, shape (n,).
        steps: primitive steps it took, shape (n,), each >= 1.
        reward: the sum of its rewards, undiscounted, shape (n,).
        pose: the pose (x, y, theta) where it ended, shape (n, 3).
        terminated: it ended the episode at the goal, shape (n,).
        truncated: the episode was cut by the step cap during it, shape (n,).
    """

    state: IntArray
    option: IntArray
    next_state: IntArray
    steps: IntArray
    reward: FloatArray
    pose: FloatArray
    terminated: BoolArray
    truncated: BoolArray

    def __post_init__(self) -> None:
        n = len(self.state)
        for name in ("option", "next_state", "steps", "reward", "terminated", "truncated"):
            if len(getattr(self, name)) != n:
                raise SoptaError(
                    f"OptionTransitions.{name} has {len(getattr(self, name))} rows, not {n}"
                )
        if self.pose.shape != (n, 3):
            raise SoptaError(
                f"OptionTransitions.pose must have shape ({n}, 3), got {self.pose.shape}"
            )

    def __len__(self) -> int:
        return len(self.state)

    @classmethod
    def empty(cls) -> OptionTransitions:
        ints = np.zeros(0, dtype=np.int64)
        return cls(
            ints,
            ints,
            ints,
            ints,
            np.zeros(0),
            np.zeros((0, 3)),
            np.zeros(0, dtype=bool),
            np.zeros(0, dtype=bool),
        )


@dataclass(frozen=True, slots=True)
class Outcomes:
    """What option ``option`` did from ``state``, one row per next state seen.

    Attributes:
        next_state: the distinct next states, most frequent first.
        count: how often each happened; ``count / count.sum()`` estimates T(s, o, s').
        mean_steps: mean primitive steps of the executions that ended there.
        mean_reward: their mean (undiscounted) reward.
        mean_position: mean (x, y) where they ended, shape (m, 2).
        terminated: executions that ended the episode at the goal (not in the rows above).
    """

    state: int
    option: int
    next_state: IntArray
    count: IntArray
    mean_steps: FloatArray
    mean_reward: FloatArray
    mean_position: FloatArray
    terminated: int = 0

    @property
    def total(self) -> int:
        """Executions of (state, option) that did not end the episode at the goal, plus those
        that did."""
        return int(self.count.sum()) + self.terminated


@dataclass(frozen=True, slots=True)
class StatePoses:
    """Where a distinctive state was reached: the poses at which options ended in it.

    Attributes:
        count: options that ended in the state.
        mean_position: mean (x, y).
        position_std: ``sqrt(var x + var y)``, metres: how far the reached places spread.
        mean_heading: circular mean heading, radians.
        heading_std: circular standard deviation ``sqrt(-2 ln R)`` of the heading, radians.
    """

    state: int
    count: int
    mean_position: FloatArray
    position_std: float
    mean_heading: float
    heading_std: float


class CausalMap(ABC):
    """A model of how the agent's options connect its distinctive states.

    ``record`` is called with each episode's executions; the queries summarise everything
    recorded so far. States and options are integers ``0 .. n_states-1`` and
    ``0 .. n_options-1``.
    """

    #: number of distinctive states (the feature learner's max_units)
    n_states: int
    #: number of options
    n_options: int

    @abstractmethod
    def record(self, transitions: OptionTransitions) -> None:
        """Add a batch of executions."""

    @abstractmethod
    def outcomes(self, state: int, option: int) -> Outcomes:
        """The recorded outcomes of ``option`` from ``state`` (empty arrays if never tried)."""

    @abstractmethod
    def state_poses(self, state: int) -> StatePoses | None:
        """Where options ended in ``state``; None if none did."""

    @property
    @abstractmethod
    def executions(self) -> int:
        """Number of option executions recorded."""

    def states(self) -> list[int]:
        """The states some option ended in, ascending."""
        return [s for s in range(self.n_states) if self.state_poses(s) is not None]

    @abstractmethod
    def save(self, path: str | Path) -> None:
        """Write the map to ``path`` in a safe format (no pickle)."""

    @classmethod
    @abstractmethod
    def load(cls, path: str | Path) -> CausalMap:
        """Read a map written by ``save``; a foreign or corrupted file raises SoptaError."""
