"""Recording the exploration walk's primitive transitions for laws that learn from them.

Any explorer drives the robot through the World interface, so the recorder wraps the world
rather than the explorer: :class:`RecordingWorld` forwards every call to the real world and
notes each ``move`` (and ``step``) as a transition ``(x_t, a_t, x_t+1)`` from the last
sensation the explorer was given (by ``reset``, ``place``, ``observe``, ``move`` or ``step``).
A ``reset`` or ``place`` starts a new segment: no transition spans a teleport.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .interfaces import FloatArray, PrimitiveTransitions, Step, World

__all__ = ["RecordingWorld", "TransitionRecorder"]


class TransitionRecorder:
    """Collects transitions; keeps the first ``capacity`` of them (None: all).

    The sensations are kept by reference (worlds return a fresh array per call), so recording
    costs a list append per move and the arrays are stacked once, by :meth:`transitions`.
    """

    def __init__(self, capacity: int | None = None) -> None:
        if capacity is not None and capacity < 1:
            raise ValueError(f"capacity must be >= 1 or None, got {capacity}")
        self.capacity = capacity
        self._before: list[FloatArray] = []
        self._after: list[FloatArray] = []
        self._actions: list[int] = []
        self._collided: list[bool] = []
        self.n_actions = 0

    def __len__(self) -> int:
        return len(self._actions)

    @property
    def full(self) -> bool:
        return self.capacity is not None and len(self._actions) >= self.capacity

    def add(self, before: FloatArray, action: int, after: FloatArray, collided: bool) -> None:
        if self.full:
            return
        self._before.append(before)
        self._actions.append(int(action))
        self._after.append(after)
        self._collided.append(bool(collided))

    def wrap(self, world: World) -> RecordingWorld:
        """``world`` as seen by an explorer whose moves this recorder notes."""
        self.n_actions = world.n_actions
        return RecordingWorld(world, self)

    def transitions(self) -> PrimitiveTransitions:
        """Everything recorded, as arrays."""
        if not self._actions:
            return PrimitiveTransitions(
                np.zeros((0, 0)),
                np.zeros(0, np.int64),
                np.zeros((0, 0)),
                np.zeros(0, bool),
                self.n_actions,
            )
        return PrimitiveTransitions(
            observations=np.stack(self._before),
            actions=np.asarray(self._actions, dtype=np.int64),
            next_observations=np.stack(self._after),
            collided=np.asarray(self._collided, dtype=bool),
            n_actions=self.n_actions,
        )


class RecordingWorld(World):
    """A world that forwards everything to ``inner`` and records its moves in ``recorder``.

    Attributes the World interface does not name (a map, a simulator) are forwarded too, so an
    explorer that uses them still works.
    """

    def __init__(self, inner: World, recorder: TransitionRecorder) -> None:
        self.inner = inner
        self.recorder = recorder
        self.action_names = inner.action_names
        self.sensor = inner.sensor
        self._last: FloatArray | None = None

    def __getattr__(self, name: str) -> Any:
        # only called for names not found on the proxy itself
        return getattr(self.inner, name)

    def _seen(self, observation: FloatArray) -> FloatArray:
        self._last = observation
        return observation

    @property
    def pose(self) -> FloatArray:
        return self.inner.pose

    @property
    def odometry(self) -> FloatArray:
        return self.inner.odometry

    def reset(self, rng: np.random.Generator, *, random_start: bool = False) -> FloatArray:
        return self._seen(self.inner.reset(rng, random_start=random_start))

    def step(self, action: int) -> Step:
        result = self.inner.step(action)
        if self._last is not None:
            self.recorder.add(self._last, action, result.observation, result.collided)
        self._seen(result.observation)
        return result

    def move(self, action: int) -> tuple[FloatArray, bool]:
        observation, collided = self.inner.move(action)
        if self._last is not None:
            self.recorder.add(self._last, action, observation, collided)
        self._seen(observation)
        return observation, collided

    def peek(self, action: int) -> FloatArray:
        return self.inner.peek(action)

    def inverse_action(self, action: int) -> int | None:
        return self.inner.inverse_action(action)

    def observe(self) -> FloatArray:
        return self._seen(self.inner.observe())

    def place(self, pose: FloatArray) -> FloatArray:
        return self._seen(self.inner.place(pose))

    def sample_free_pose(self, rng: np.random.Generator) -> FloatArray:
        return self.inner.sample_free_pose(rng)

    def coverage(self, positions: FloatArray) -> float:
        return self.inner.coverage(positions)

    def render(self, path: Any, **kwargs: Any) -> None:
        self.inner.render(path, **kwargs)
