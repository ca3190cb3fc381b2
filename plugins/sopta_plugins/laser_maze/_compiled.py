"""The laser world's compiled form (``sopta.compiled.CompiledWorld``): the task's step, the
lookahead and the pose as numba functions over the world's own arrays.

``step`` is :meth:`LaserMazeWorld.advance` (the motor's error, motion, collision, scan, then
the task of ``_task``) and ``peek`` is :meth:`LaserMazeWorld.peek`, through the same kernel
(``kernels._move_scan``) and the same floating-point expressions in the same order, so a
compiled episode moves and senses exactly as the Python one. The motor's error is drawn in the
same blocks of standard normals from the world's own motion generator (numba draws
``Generator.standard_normal`` from the same bit generator with numpy's algorithm). The state is

    ws = (pose, motion, beams, walls, cell_start, gridf, gridi, peek_pose, task_f, task_i,
          moves, errors, noise_scale, motion_rng)

with ``task_f = (goal x, goal y, goal_radius^2, collision penalty, reward scale, d0)``,
``task_i = (episode steps, max_steps, done, moves logged, motion noise on, next error)``,
``moves`` the primitives that moved the robot (the odometry's input) and ``errors`` the
current block of motor errors. ``pose`` and ``peek_pose`` are the world's own arrays (moved in
place); ``sync`` writes the counters back and hands the logged moves to the world's dead
reckoning, read at the same moments as the Python loop reads it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from sopta.compiled import CompiledWorld, NotCompiled

from .kernels import _move_scan

if TYPE_CHECKING:
    from .world import LaserMazeWorld

__all__ = ["compiled_world", "mark", "peek", "pose", "step"]

_STEPS, _MAX_STEPS, _DONE, _MOVES, _NOISY, _K = 0, 1, 2, 3, 4, 5


@njit(cache=True, nogil=True, error_model="numpy")
def step(ws, action, obs):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """One primitive of the task: move, sense into ``obs``, reward (Eq. 1 on the last step)."""
    pose, motion, beams, walls, cell_start, gridf, gridi, _, task_f, task_i = ws[:10]
    moves, errors, scale, rng = ws[10:]
    forward = motion[action, 0]
    turn = motion[action, 1]
    if task_i[_NOISY] != 0:  # LaserMazeWorld._actual_motion
        k = task_i[_K]
        if k == errors.shape[0]:
            errors[:, :] = rng.standard_normal((errors.shape[0], 2))
            for i in range(errors.shape[0]):
                errors[i, 0] *= scale[0]
                errors[i, 1] *= scale[1]
            k = 0
        forward = forward * (1.0 + errors[k, 0])
        turn = turn * (1.0 + errors[k, 1])
        task_i[_K] = k + 1
    collided = _move_scan(pose, pose, forward, turn, beams, walls, cell_start, gridf, gridi, obs)
    if not collided:
        moves[task_i[_MOVES]] = action
        task_i[_MOVES] += 1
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
    """The sensation ``action`` would produce (the nominal motion), into ``obs``."""
    pose, motion, beams, walls, cell_start, gridf, gridi, peek_pose = ws[:8]
    _move_scan(
        pose,
        peek_pose,
        motion[action, 0],
        motion[action, 1],
        beams,
        walls,
        cell_start,
        gridf,
        gridi,
        obs,
    )


@njit(cache=True, nogil=True, error_model="numpy")
def pose(ws, out):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """The simulator's pose (a diagnostic: the causal map's positions)."""
    robot = ws[0]
    out[0] = robot[0]
    out[1] = robot[1]
    out[2] = robot[2]


@njit(cache=True, nogil=True, error_model="numpy")
def mark(ws):  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
    """Where the odometry's log stands (``sync`` reads the odometry at these marks)."""
    return ws[9][_MOVES]


def compiled_world(world: LaserMazeWorld) -> CompiledWorld | NotCompiled:
    """The world's compiled form, or why it has none in its current configuration."""
    if world._noisy:
        return NotCompiled("laser noise (laser.noise_std, laser.quantization) is drawn by numpy")
    if not world.sim.accelerate:
        return NotCompiled("accelerate: false asks for the numpy reference")
    from .world import _NOISE_BLOCK

    sim = world.sim
    buffers: dict[str, np.ndarray] = {}  # allocated on the first episode

    def state() -> tuple[Any, ...]:
        if not buffers:
            buffers["moves"] = np.zeros(world._max_steps + 1, dtype=np.int64)
            buffers["fresh"] = np.empty((_NOISE_BLOCK, 2))
        moves, fresh = buffers["moves"], buffers["fresh"]
        errors = world._motion_errors
        k = world._motion_k
        if len(errors) != _NOISE_BLOCK:  # none drawn yet: the first step draws a block
            errors, k = fresh, _NOISE_BLOCK
        task_f = np.array(
            [world._gx, world._gy, world._goal_r2, world._penalty, world._scale, world._d0]
        )
        task_i = np.array(
            [
                world._steps,
                world._max_steps,
                int(world._done),
                0,
                int(world._motion_noisy),
                k,
            ],
            dtype=np.int64,
        )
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
            moves,
            errors,
            world._noise_scale,
            world._motion_rng,
        )

    def sync(ws: tuple[Any, ...], marks: np.ndarray | None) -> np.ndarray | None:
        task_i, errors = ws[9], ws[11]
        world._steps = int(task_i[_STEPS])
        world._done = bool(task_i[_DONE])
        if world._motion_noisy:
            world._motion_errors = errors
            world._motion_k = int(task_i[_K])
        moved = buffers["moves"][: int(task_i[_MOVES])].tolist()
        odometry = world._odometry
        if marks is None:
            for action in moved:
                odometry.add(action)
            return None
        # the Python loop reads the odometry at the start and after every option
        rows = np.empty((len(marks), 3))
        rows[0] = odometry.pose
        for i in range(1, len(marks)):
            for action in moved[marks[i - 1] : marks[i]]:
                odometry.add(action)
            rows[i] = odometry.pose
        return rows

    return CompiledWorld(
        step=step,
        peek=peek,
        pose=pose,
        mark=mark,
        state=state,
        sync=sync,
        max_steps=world._max_steps,
    )
