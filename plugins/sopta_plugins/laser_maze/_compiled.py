"""The laser world's compiled form (``sopta.compiled.CompiledWorld``): the task's step, the
lookahead and the pose as numba functions over the world's own arrays.

``step`` is :meth:`LaserMazeWorld.advance` (motion, collision, scan, then the task of
``_task``) and ``peek`` is :meth:`LaserMazeWorld.peek`, through the same kernel
(``kernels._move_scan``) and the same floating-point expressions in the same order, so a
compiled episode moves and senses exactly as the Python one. The state is

    ws = (pose, motion, beams, walls, cell_start, gridf, gridi, peek_pose, task_f, task_i)

with ``task_f = (goal x, goal y, goal_radius^2, collision penalty, reward scale, d0)`` and
``task_i = (episode steps, max_steps, done)``; ``pose`` and ``peek_pose`` are the world's own
arrays (moved in place), the counters are written back by ``sync``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from sopta.compiled import CompiledWorld, NotCompiled

from .kernels import _move_scan

if TYPE_CHECKING:
    from .world import LaserMazeWorld

__all__ = ["compiled_world", "peek", "pose", "step"]

_STEPS, _MAX_STEPS, _DONE = 0, 1, 2


@njit(cache=True, nogil=True, error_model="numpy")
def step(ws, action, obs):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """One primitive of the task: move, sense into ``obs``, reward (Eq. 1 on the last step)."""
    pose, motion, beams, walls, cell_start, gridf, gridi, _, task_f, task_i = ws
    collided = _move_scan(
        pose, pose, motion[action, 0], motion[action, 1], beams, walls, cell_start, gridf,
        gridi, obs,
    )
    task_i[_STEPS] += 1
    dx = pose[0] - task_f[0]
    dy = pose[1] - task_f[1]
    terminated = dx * dx + dy * dy <= task_f[2]
    truncated = (not terminated) and task_i[_STEPS] >= task_i[_MAX_STEPS]
    reward = 0.0
    if terminated or truncated:
        task_i[_DONE] = 1
        reward = task_f[4] * (task_f[5] - 1000.0 * (abs(dx) + abs(dy)))
    if collided:
        reward += task_f[3]
    return reward, terminated, truncated, collided


@njit(cache=True, nogil=True, error_model="numpy")
def peek(ws, action, obs):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The sensation ``action`` would produce, into ``obs``; nothing moves."""
    pose, motion, beams, walls, cell_start, gridf, gridi, peek_pose, _, _ = ws
    _move_scan(
        pose, peek_pose, motion[action, 0], motion[action, 1], beams, walls, cell_start,
        gridf, gridi, obs,
    )


@njit(cache=True, nogil=True, error_model="numpy")
def pose(ws, out):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The simulator's pose (a diagnostic: the causal map's positions)."""
    robot = ws[0]
    out[0] = robot[0]
    out[1] = robot[1]
    out[2] = robot[2]


def compiled_world(world: LaserMazeWorld) -> CompiledWorld | NotCompiled:
    """The world's compiled form, or why it has none in its current configuration."""
    if world._noisy:
        return NotCompiled("laser noise (laser.noise_std, laser.quantization) is drawn by numpy")
    if not world.sim.accelerate:
        return NotCompiled("accelerate: false asks for the numpy reference")
    sim = world.sim

    def state() -> tuple[Any, ...]:
        task_f = np.array(
            [world._gx, world._gy, world._goal_r2, world._penalty, world._scale, world._d0]
        )
        task_i = np.array([world._steps, world._max_steps, int(world._done)], dtype=np.int64)
        return (
            world._pose,
            world.motion,
            sim.beams,
            sim.walls,
            sim.cell_start,
            sim.gridf,
            sim.gridi,
            world._peek_pose,
            task_f,
            task_i,
        )

    def sync(ws: tuple[Any, ...]) -> None:
        task_i = ws[-1]
        world._steps = int(task_i[_STEPS])
        world._done = bool(task_i[_DONE])

    return CompiledWorld(
        step=step, peek=peek, pose=pose, state=state, sync=sync, max_steps=world._max_steps
    )
