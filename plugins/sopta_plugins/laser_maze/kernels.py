"""The per-step work of the laser world: motion, collision and ray casting, in numba and numpy.

Every kernel has two implementations that give bit-identical results: a numba one (compiled
once per machine, ``cache=True``) and a pure-numpy reference. Both evaluate the same
floating-point expressions in the same order and neither lets the compiler fuse or reorder them
(no ``fastmath``), so choosing between them (``accelerate``) never changes a number.

Ray casting (exact, against wall segments). A beam leaves the sensor at ``o`` along the unit
vector ``d``. Walls are segments ``p -> q`` with the free space on their left. Let

    s_p = d x (p - o),   s_q = d x (q - o)        (2D cross product a x b = a_x b_y - a_y b_x)

be the signed distances of the segment's ends from the beam's line. The beam enters the wall
from its free side iff ``s_p <= 0 <= s_q`` and ``s_p != s_q`` (so ``s_q - s_p > 0``), at range

    t = ((p - o) x e) / (s_q - s_p),   e = q - p,

and reads ``min(max_range, min{t : t >= 0})`` over all segments. From a point of the free
space the first wall a beam meets is always entered from its free side, so walls seen from
behind (``s_q - s_p < 0``) are never tested. A wall on the beam's own line (both ``s`` zero)
is seen through the vertices it shares with its neighbours. The value of ``s`` at a vertex
is the same number for both segments that share it, so a beam through a corner always hits
one of them: beams never leak through corners. Readings are defined for sensors in the free
space (where the robot always is).

Pruning. With a :class:`~.grid.SegmentGrid` the beam walks the cells it crosses (Amanatides &
Woo's DDA) and tests only the segments listed in them, stopping once its best hit lies in a
cell already walked. It evaluates the same per-segment expressions, so the grid and the
brute-force kernel return the same bits.

Collision. The robot (a disc of radius r at c) collides when some segment comes closer than
r: ``min_k |c - closest_k(c)|^2 < r^2``, ``closest_k(c) = p_k + clip(u, 0, 1) e_k`` with
``u = (c - p_k).e_k / |e_k|^2``.

Argument packs (kept few, because each array argument costs a numba call ~40 ns):

* ``pose``: float64 (3,) x, y, theta.
* ``beams``: float64 (2, n_beams): the beams' unit vectors in the robot frame.
* ``walls``: float64 (m, 7) rows (px, py, qx, qy, ex, ey, |e|^2). Without a grid these are the
  map's segments; with a grid, the segments of each cell one after the other (copies, so that
  a cell's walls are contiguous in memory).
* ``cell_start``: int64 (nx*ny + 1,): cell c owns ``walls[cell_start[c]:cell_start[c+1]]``.
* ``gridf``: float64 (x0, y0, h, max_range, radius_sq); ``gridi``: int64 (nx, ny, use_grid,
  forward_only), forward_only = 1 when no beam points backwards (fov <= 180 deg).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "GF_H",
    "GF_MAX_RANGE",
    "GF_RADIUS_SQ",
    "GF_X0",
    "GF_Y0",
    "GI_NX",
    "GI_FORWARD",
    "GI_NY",
    "GI_USE_GRID",
    "batch_step_nb",
    "batch_step_np",
    "batch_task_step_nb",
    "batch_task_step_np",
    "collides_nb",
    "collides_np",
    "move_scan_nb",
    "move_scan_np",
    "scan_nb",
    "scan_np",
]

GF_X0, GF_Y0, GF_H, GF_MAX_RANGE, GF_RADIUS_SQ = 0, 1, 2, 3, 4
GI_NX, GI_NY, GI_USE_GRID, GI_FORWARD = 0, 1, 2, 3

_TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------------------
# numpy reference: brute force over all segments (``walls`` must be the plain segment table)
# --------------------------------------------------------------------------------------------
def scan_np(
    ox: float,
    oy: float,
    cos_t: float,
    sin_t: float,
    beams: np.ndarray,
    walls: np.ndarray,
    max_range: float,
    out: np.ndarray,
) -> None:
    """Write the range of every beam from (ox, oy) at heading (cos_t, sin_t) into ``out``."""
    dx = cos_t * beams[0] - sin_t * beams[1]
    dy = sin_t * beams[0] + cos_t * beams[1]
    px = (walls[:, 0] - ox)[:, None]
    py = (walls[:, 1] - oy)[:, None]
    qx = (walls[:, 2] - ox)[:, None]
    qy = (walls[:, 3] - oy)[:, None]
    num = px * walls[:, 5:6] - py * walls[:, 4:5]
    sp = dx * py - dy * px
    sq = dx * qy - dy * qx
    den = sq - sp
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    t = np.where((sp <= 0.0) & (sq >= 0.0) & (sp != sq) & (t >= 0.0), t, np.inf)
    out[:] = np.minimum(t.min(axis=0, initial=np.inf), max_range)


def collides_np(x: float, y: float, radius_sq: float, walls: np.ndarray) -> bool:
    """Whether a disc of squared radius ``radius_sq`` at (x, y) comes closer to a wall than r."""
    ax = x - walls[:, 0]
    ay = y - walls[:, 1]
    u = (ax * walls[:, 4] + ay * walls[:, 5]) / walls[:, 6]
    u = np.minimum(np.maximum(u, 0.0), 1.0)
    cx = ax - u * walls[:, 4]
    cy = ay - u * walls[:, 5]
    return bool(np.any(cx * cx + cy * cy < radius_sq))


def move_scan_np(
    pose_in: np.ndarray,
    pose_out: np.ndarray,
    forward: float,
    turn: float,
    beams: np.ndarray,
    walls: np.ndarray,
    gridf: np.ndarray,
    out: np.ndarray,
) -> bool:
    """numpy twin of :func:`move_scan_nb`."""
    x, y, theta = float(pose_in[0]), float(pose_in[1]), float(pose_in[2])
    hit = False
    if forward != 0.0:
        nx = x + forward * math.cos(theta)
        ny = y + forward * math.sin(theta)
        if collides_np(nx, ny, float(gridf[GF_RADIUS_SQ]), walls):
            hit = True
        else:
            x, y = nx, ny
    if turn != 0.0:
        theta = theta + turn
        if theta > math.pi:
            theta -= _TWO_PI
        elif theta <= -math.pi:
            theta += _TWO_PI
    pose_out[0], pose_out[1], pose_out[2] = x, y, theta
    scan_np(x, y, math.cos(theta), math.sin(theta), beams, walls, float(gridf[GF_MAX_RANGE]), out)
    return hit


def batch_step_np(
    poses: np.ndarray,
    actions: np.ndarray,
    motion: np.ndarray,
    beams: np.ndarray,
    walls: np.ndarray,
    gridf: np.ndarray,
    obs: np.ndarray,
    collided: np.ndarray,
) -> None:
    """numpy twin of :func:`batch_step_nb`."""
    scratch = np.empty(beams.shape[1])
    for r in range(poses.shape[0]):
        a = int(actions[r])
        collided[r] = move_scan_np(
            poses[r],
            poses[r],
            float(motion[a, 0]),
            float(motion[a, 1]),
            beams,
            walls,
            gridf,
            scratch,
        )
        obs[r] = scratch


# --------------------------------------------------------------------------------------------
# numba kernels
# --------------------------------------------------------------------------------------------
@njit(cache=True, nogil=True, error_model="numpy")
def _scan_brute(
    ox, oy, cos_t, sin_t, beams, walls, max_range, forward_only, out
):  # pragma: no cover
    """All segments against all beams; the inner loop over beams is branch-free (SIMD).

    With ``forward_only`` (no beam points backwards: fov <= 180 deg) a segment whose ends both
    lie more than 1 nm behind the robot is skipped: every point o + t d with t >= 0 of a
    forward beam has (point - o) . heading >= 0, so such a segment can give no hit, and
    skipping it changes no minimum (the numpy reference, which skips nothing, agrees).
    """
    nb = beams.shape[1]
    dx = np.empty(nb)
    dy = np.empty(nb)
    best = np.empty(nb)
    for b in range(nb):
        dx[b] = cos_t * beams[0, b] - sin_t * beams[1, b]
        dy[b] = sin_t * beams[0, b] + cos_t * beams[1, b]
        best[b] = max_range
    for k in range(walls.shape[0]):
        px = walls[k, 0] - ox
        py = walls[k, 1] - oy
        qx = walls[k, 2] - ox
        qy = walls[k, 3] - oy
        if forward_only and px * cos_t + py * sin_t < -1e-9 and qx * cos_t + qy * sin_t < -1e-9:
            continue
        num = px * walls[k, 5] - py * walls[k, 4]
        for b in range(nb):
            sp = dx[b] * py - dy[b] * px
            sq = dx[b] * qy - dy[b] * qx
            den = sq - sp
            t = num / den
            ok = (sp <= 0.0) & (sq >= 0.0) & (sp != sq) & (t >= 0.0) & (t < best[b])
            best[b] = t if ok else best[b]
    for b in range(nb):
        out[b] = best[b]


@njit(cache=True, nogil=True, error_model="numpy")
def _beam_grid(
    ox, oy, dx, dy, i, j, walls, cell_start, gridf, gridi
):  # pragma: no cover - compiled
    """Range of one beam from (ox, oy) in cell (i, j), walking the cells it crosses (DDA)."""
    x0 = gridf[GF_X0]
    y0 = gridf[GF_Y0]
    h = gridf[GF_H]
    max_range = gridf[GF_MAX_RANGE]
    nx = gridi[GI_NX]
    ny = gridi[GI_NY]
    # t_max_*: range at which the beam leaves the current column/row; t_delta_*: per cell
    if dx > 0.0:
        inv = 1.0 / dx
        step_i = 1
        t_max_x = ((i + 1) * h + x0 - ox) * inv
        t_delta_x = h * inv
    elif dx < 0.0:
        inv = 1.0 / dx
        step_i = -1
        t_max_x = (i * h + x0 - ox) * inv
        t_delta_x = -h * inv
    else:
        step_i = 0
        t_max_x = np.inf
        t_delta_x = np.inf
    if dy > 0.0:
        inv = 1.0 / dy
        step_j = 1
        t_max_y = ((j + 1) * h + y0 - oy) * inv
        t_delta_y = h * inv
    elif dy < 0.0:
        inv = 1.0 / dy
        step_j = -1
        t_max_y = (j * h + y0 - oy) * inv
        t_delta_y = -h * inv
    else:
        step_j = 0
        t_max_y = np.inf
        t_delta_y = np.inf
    best = max_range
    cell = j * nx + i
    while True:
        for m in range(cell_start[cell], cell_start[cell + 1]):
            px = walls[m, 0] - ox
            py = walls[m, 1] - oy
            sp = dx * py - dy * px
            if sp > 0.0:
                continue
            qx = walls[m, 2] - ox
            qy = walls[m, 3] - oy
            sq = dx * qy - dy * qx
            if sq < 0.0 or sp == sq:
                continue
            t = (px * walls[m, 5] - py * walls[m, 4]) / (sq - sp)
            if t >= 0.0 and t < best:
                best = t
        if t_max_x < t_max_y:
            if best <= t_max_x or t_max_x >= max_range:
                return best
            i += step_i
            if i < 0 or i >= nx:
                return best
            cell += step_i
            t_max_x += t_delta_x
        else:
            if best <= t_max_y or t_max_y >= max_range:
                return best
            j += step_j
            if j < 0 or j >= ny:
                return best
            cell += step_j * nx
            t_max_y += t_delta_y


@njit(cache=True, nogil=True, error_model="numpy")
def _inside_grid(x, y, gridf, gridi):  # pragma: no cover - compiled
    fx = (x - gridf[GF_X0]) / gridf[GF_H]
    fy = (y - gridf[GF_Y0]) / gridf[GF_H]
    return 0.0 <= fx < gridi[GI_NX] and 0.0 <= fy < gridi[GI_NY]


@njit(cache=True, nogil=True, error_model="numpy")
def _scan(ox, oy, cos_t, sin_t, beams, walls, cell_start, gridf, gridi, out):  # pragma: no cover
    if gridi[GI_USE_GRID] != 0 and _inside_grid(ox, oy, gridf, gridi):
        i = int((ox - gridf[GF_X0]) / gridf[GF_H])
        j = int((oy - gridf[GF_Y0]) / gridf[GF_H])
        for b in range(beams.shape[1]):
            dx = cos_t * beams[0, b] - sin_t * beams[1, b]
            dy = sin_t * beams[0, b] + cos_t * beams[1, b]
            out[b] = _beam_grid(ox, oy, dx, dy, i, j, walls, cell_start, gridf, gridi)
    else:
        # outside the grid every wall is a candidate (with a grid, ``walls`` holds each
        # segment at least once, and a duplicate changes no minimum)
        _scan_brute(
            ox, oy, cos_t, sin_t, beams, walls, gridf[GF_MAX_RANGE], gridi[GI_FORWARD] != 0, out
        )


@njit(cache=True, nogil=True, error_model="numpy")
def scan_nb(ox, oy, cos_t, sin_t, beams, walls, cell_start, gridf, gridi, out):  # pragma: no cover
    """numba twin of :func:`scan_np` (by brute force, or through the grid when enabled)."""
    _scan(ox, oy, cos_t, sin_t, beams, walls, cell_start, gridf, gridi, out)


@njit(cache=True, nogil=True, error_model="numpy")
def _close(x, y, radius_sq, walls, m):  # pragma: no cover - compiled
    ax = x - walls[m, 0]
    ay = y - walls[m, 1]
    u = (ax * walls[m, 4] + ay * walls[m, 5]) / walls[m, 6]
    u = min(max(u, 0.0), 1.0)
    cx = ax - u * walls[m, 4]
    cy = ay - u * walls[m, 5]
    return cx * cx + cy * cy < radius_sq


@njit(cache=True, nogil=True, error_model="numpy")
def _collides(x, y, walls, cell_start, gridf, gridi):  # pragma: no cover - compiled
    radius_sq = gridf[GF_RADIUS_SQ]
    if gridi[GI_USE_GRID] != 0:
        x0 = gridf[GF_X0]
        y0 = gridf[GF_Y0]
        h = gridf[GF_H]
        nx = gridi[GI_NX]
        ny = gridi[GI_NY]
        radius = np.sqrt(radius_sq)
        fx0 = (x - radius - x0) / h
        fx1 = (x + radius - x0) / h
        fy0 = (y - radius - y0) / h
        fy1 = (y + radius - y0) / h
        if fx0 >= 0.0 and fy0 >= 0.0 and fx1 < nx and fy1 < ny:
            for j in range(int(fy0), int(fy1) + 1):
                for i in range(int(fx0), int(fx1) + 1):
                    cell = j * nx + i
                    for m in range(cell_start[cell], cell_start[cell + 1]):
                        if _close(x, y, radius_sq, walls, m):
                            return True
            return False
    for m in range(walls.shape[0]):
        if _close(x, y, radius_sq, walls, m):
            return True
    return False


@njit(cache=True, nogil=True, error_model="numpy")
def collides_nb(x, y, walls, cell_start, gridf, gridi):  # pragma: no cover - compiled
    """numba twin of :func:`collides_np` (radius from ``gridf``)."""
    return _collides(x, y, walls, cell_start, gridf, gridi)


@njit(cache=True, nogil=True, error_model="numpy")
def _move_scan(
    pose_in, pose_out, forward, turn, beams, walls, cell_start, gridf, gridi, out
):  # pragma: no cover
    x = pose_in[0]
    y = pose_in[1]
    theta = pose_in[2]
    hit = False
    if forward != 0.0:
        nx = x + forward * np.cos(theta)
        ny = y + forward * np.sin(theta)
        if _collides(nx, ny, walls, cell_start, gridf, gridi):
            hit = True
        else:
            x = nx
            y = ny
    if turn != 0.0:
        theta = theta + turn
        if theta > np.pi:
            theta -= _TWO_PI
        elif theta <= -np.pi:
            theta += _TWO_PI
    pose_out[0] = x
    pose_out[1] = y
    pose_out[2] = theta
    _scan(x, y, np.cos(theta), np.sin(theta), beams, walls, cell_start, gridf, gridi, out)
    return hit


@njit(cache=True, nogil=True, error_model="numpy")
def move_scan_nb(
    pose_in, pose_out, forward, turn, beams, walls, cell_start, gridf, gridi, out
):  # pragma: no cover
    """Move from ``pose_in`` by ``forward`` metres then ``turn`` radians, undoing a colliding
    translation, write the new pose to ``pose_out`` (may be ``pose_in``) and its scan to
    ``out``; return whether the move collided. Headings stay in (-pi, pi]."""
    return _move_scan(pose_in, pose_out, forward, turn, beams, walls, cell_start, gridf, gridi, out)


@njit(cache=True, nogil=True, error_model="numpy")
def batch_step_nb(
    poses, actions, motion, beams, walls, cell_start, gridf, gridi, obs, collided
):  # pragma: no cover
    """Step robot r by primitive ``actions[r]`` (``motion`` rows: forward, turn) and scan it
    into ``obs[r]``; ``poses`` (n, 3) are updated in place."""
    scratch = np.empty(beams.shape[1])
    for r in range(poses.shape[0]):
        a = actions[r]
        collided[r] = _move_scan(
            poses[r],
            poses[r],
            motion[a, 0],
            motion[a, 1],
            beams,
            walls,
            cell_start,
            gridf,
            gridi,
            scratch,
        )
        for b in range(scratch.shape[0]):
            obs[r, b] = scratch[b]


# --------------------------------------------------------------------------------------------
# the task of many robots at once (the vector env): Eq. 1, collisions, goal, step cap
# --------------------------------------------------------------------------------------------
#: index of each number in the float array ``task`` of the batched task kernels
TASK_GX, TASK_GY, TASK_GOAL_R2, TASK_MAX_STEPS, TASK_PENALTY, TASK_SCALE = 0, 1, 2, 3, 4, 5


@njit(cache=True, nogil=True, error_model="numpy")
def batch_task_step_nb(
    poses,
    actions,
    live,
    steps,
    d0,
    task,
    motion,
    beams,
    walls,
    cell_start,
    gridf,
    gridi,
    obs,
    collided,
    rewards,
    terminated,
    truncated,
):  # pragma: no cover - compiled
    """:func:`batch_step_nb` and the task. ``motion``'s last row is a no-op. Robots with
    ``live[r]`` take ``actions[r]``, count a step and get the world's reward (the collision
    penalty plus, on an episode's last step, ``scale (d0 - df)``); the others (just reset)
    take the no-op and only scan. Returns the index of the first live robot whose action is
    not a primitive (then nothing has changed), or -1."""
    noop = motion.shape[0] - 1
    n = poses.shape[0]
    for r in range(n):
        if live[r] and (actions[r] < 0 or actions[r] >= noop):
            return r
    effective = np.empty(n, dtype=np.int64)
    for r in range(n):
        effective[r] = actions[r] if live[r] else noop
    batch_step_nb(poses, effective, motion, beams, walls, cell_start, gridf, gridi, obs, collided)
    gx = task[TASK_GX]
    gy = task[TASK_GY]
    for r in range(poses.shape[0]):
        if not live[r]:
            rewards[r] = 0.0
            terminated[r] = False
            truncated[r] = False
            continue
        steps[r] += 1
        dx = poses[r, 0] - gx
        dy = poses[r, 1] - gy
        term = dx * dx + dy * dy <= task[TASK_GOAL_R2]
        trunc = (not term) and steps[r] >= task[TASK_MAX_STEPS]
        reward = 0.0
        if term or trunc:
            reward = task[TASK_SCALE] * (d0[r] - 1000.0 * (abs(dx) + abs(dy)))
        if collided[r]:
            reward += task[TASK_PENALTY]
        rewards[r] = reward
        terminated[r] = term
        truncated[r] = trunc
    return -1


def batch_task_step_np(
    poses: np.ndarray,
    actions: np.ndarray,
    live: np.ndarray,
    steps: np.ndarray,
    d0: np.ndarray,
    task: np.ndarray,
    motion: np.ndarray,
    beams: np.ndarray,
    walls: np.ndarray,
    gridf: np.ndarray,
    obs: np.ndarray,
    collided: np.ndarray,
    rewards: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
) -> int:
    """numpy twin of :func:`batch_task_step_nb`."""
    noop = motion.shape[0] - 1
    bad = np.flatnonzero(live & ((actions < 0) | (actions >= noop)))
    if len(bad):
        return int(bad[0])
    effective = np.where(live, actions, noop)
    batch_step_np(poses, effective, motion, beams, walls, gridf, obs, collided)
    steps += live
    dx = poses[:, 0] - task[TASK_GX]
    dy = poses[:, 1] - task[TASK_GY]
    terminated[:] = live & (dx * dx + dy * dy <= task[TASK_GOAL_R2])
    truncated[:] = live & ~terminated & (steps >= task[TASK_MAX_STEPS])
    ended = terminated | truncated
    reward = np.where(ended, task[TASK_SCALE] * (d0 - 1000.0 * (np.abs(dx) + np.abs(dy))), 0.0)
    reward = np.where(collided, reward + task[TASK_PENALTY], reward)
    rewards[:] = np.where(live, reward, 0.0)
    return -1
