"""Dead reckoning: what a wheeled robot knows of where it is from its own motion commands.

A robot that cannot see its pose can still integrate what it told its wheels to do. The
estimate starts at (0, 0, 0), the pose where the episode began, and every primitive that moved
the robot (the bumper reports those that did not) adds its *commanded* motion; where the motor
is noisy the truth drifts away from it. Worlds use :class:`DeadReckoning` for
:attr:`sopta.World.odometry`; :func:`integrate_motions` is its numpy reference, one motion at a
time.
"""

from __future__ import annotations

import math

import numpy as np

from .._base.errors import SoptaError
from .interfaces import FloatArray, IntArray

__all__ = ["DeadReckoning", "integrate_motions", "wrap_angle"]


def wrap_angle(theta: float) -> float:
    """``theta`` in [-pi, pi)."""
    return (theta + math.pi) % (2.0 * math.pi) - math.pi


def integrate_motions(start: FloatArray, motions: FloatArray) -> FloatArray:
    """The pose after ``motions`` (``(n, 2)``: forward metres, then turn radians, each), one
    after the other from ``start`` = (x, y, theta): the unicycle model that a laser maze's
    primitive follows (translate along the heading, then turn). The reference of
    :class:`DeadReckoning`."""
    x, y, theta = (float(v) for v in np.asarray(start, dtype=np.float64))
    for forward, turn in np.asarray(motions, dtype=np.float64).reshape(-1, 2).tolist():
        x += forward * math.cos(theta)
        y += forward * math.sin(theta)
        theta = wrap_angle(theta + turn)
    return np.array([x, y, theta])


class DeadReckoning:
    """The odometry of a robot whose primitive ``a`` commands ``motion[a]`` = (forward
    metres, then turn radians).

    :meth:`add` is called once per primitive that moved the robot and only notes the action
    (a list append: the motor's hot path pays nothing more); :attr:`pose` integrates what was
    noted since the last read, vectorised, and keeps the result. The same motions give the
    same estimate whenever it is read (up to float rounding of the vectorised sums, below
    1e-12 m over an episode)."""

    __slots__ = ("_motion", "_pending", "_pose", "add")

    def __init__(self, motion: FloatArray) -> None:
        table = np.array(motion, dtype=np.float64)
        if table.ndim != 2 or table.shape[1] != 2 or not np.all(np.isfinite(table)):
            raise SoptaError(
                f"DeadReckoning: motion must be a finite (n_actions, 2) table of (forward, "
                f"turn), got shape {table.shape}"
            )
        self._motion = table
        self._pending: list[int] = []
        self._pose = np.zeros(3)
        #: ``add(action)``: primitive ``action`` moved the robot (not collided). The list's own
        #: append, bound once: the motor's hot path pays no Python call frame for it
        self.add = self._pending.append

    def reset(self) -> None:
        """A new episode: the estimate is (0, 0, 0) again."""
        self._pending.clear()
        self._pose = np.zeros(3)

    @property
    def pose(self) -> FloatArray:
        """(x, y, theta) since :meth:`reset`, a fresh array."""
        if self._pending:
            actions: IntArray = np.asarray(self._pending, dtype=np.int64)
            self._pending.clear()
            forward = self._motion[actions, 0]
            turn = self._motion[actions, 1]
            # the heading each translation was made along: the turns before it
            before = self._pose[2] + np.cumsum(turn) - turn
            x = self._pose[0] + float(np.dot(forward, np.cos(before)))
            y = self._pose[1] + float(np.dot(forward, np.sin(before)))
            theta = wrap_angle(float(self._pose[2] + turn.sum()))
            self._pose = np.array([x, y, theta])
        return self._pose.copy()
