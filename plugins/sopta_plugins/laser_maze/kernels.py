"""The per-step work of the laser world: ray casting and collision, in numba and in numpy.

Every kernel has two implementations that give bit-identical results: a numba one (compiled
once per machine, ``cache=True``) and a pure-numpy reference. Both evaluate the same
floating-point expressions in the same order, and neither lets the compiler fuse or reorder
them (no ``fastmath``), so the choice between them never changes a number.

Ray casting (exact, against wall segments). A beam leaves the sensor at ``o`` along the unit
vector ``d``. For a wall segment ``p -> q`` let

    s_p = d x (p - o),   s_q = d x (q - o)        (2D cross product a x b = a_x b_y - a_y b_x)

be the signed distances of its ends from the beam's line. The line meets the segment iff
``s_p`` and ``s_q`` do not have the same strict sign (and are not both zero: a wall on the
beam's own line is seen through its neighbours' shared vertices). The range is then

    t = ((p - o) x e) / (s_q - s_p),   e = q - p,

and the beam reads ``min(t >= 0)`` over all segments, or the maximum range. Because ``s`` of a
vertex is the same number for both segments that share it, a beam through a corner always hits
one of them: beams cannot leak through corners. The grid kernel walks the cells the beam
crosses (Amanatides & Woo's DDA) and only tests the segments registered in them; it evaluates
the same per-segment expressions, so it returns the same bits as the brute-force kernel.

Collision: the robot (a disc of radius r at c) collides when some segment comes closer than r,
``min_k |c - closest_k(c)|^2 < r^2`` with ``closest_k`` the point of segment k nearest to c.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "batch_step_nb",
    "collides_np",
    "collides_nb",
    "scan_np",
    "scan_nb",
]

# Index of each number in the packed float grid array ``gridf`` and int array ``gridi``.
_X0, _Y0, _INV_H, _H = 0, 1, 2, 3
_NX, _NY, _USE_GRID = 0, 1, 2


# --------------------------------------------------------------------------------------------
# numpy reference (brute force over all segments)
# --------------------------------------------------------------------------------------------
def scan_np(
    ox: float,
    oy: float,
    cos_t: float,
    sin_t: float,
    beam_x: np.ndarray,
    beam_y: np.ndarray,
    seg: np.ndarray,
    max_range: float,
    out: np.ndarray,
) -> None:
    """Write the ranges of every beam from (ox, oy) at heading (cos_t, sin_t) into ``out``.

    ``beam_x, beam_y`` are the beams' unit vectors in the robot frame; ``seg`` rows are
    (px, py, qx, qy, ex, ey) with e = q - p.
    """
    dx = cos_t * beam_x - sin_t * beam_y
    dy = sin_t * beam_x + cos_t * beam_y
    px = (seg[:, 0] - ox)[:, None]
    py = (seg[:, 1] - oy)[:, None]
    qx = (seg[:, 2] - ox)[:, None]
    qy = (seg[:, 3] - oy)[:, None]
    num = px * seg[:, 5:6] - py * seg[:, 4:5]
    sp = dx * py - dy * px
    sq = dx * qy - dy * qx
    den = sq - sp
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    crosses = ((sp <= 0.0) & (sq >= 0.0)) | ((sp >= 0.0) & (sq <= 0.0))
    hit = crosses & (den != 0.0) & (t >= 0.0)
    t = np.where(hit, t, np.inf)
    out[:] = np.minimum(t.min(axis=0, initial=np.inf), max_range)


def collides_np(x: float, y: float, radius_sq: float, seg: np.ndarray, seg_len_sq: np.ndarray) -> bool:
    """Whether a disc of squared radius ``radius_sq`` at (x, y) comes closer to a wall than r."""
    ax = x - seg[:, 0]
    ay = y - seg[:, 1]
    u = (ax * seg[:, 4] + ay * seg[:, 5]) / seg_len_sq
    u = np.minimum(np.maximum(u, 0.0), 1.0)
    cx = ax - u * seg[:, 4]
    cy = ay - u * seg[:, 5]
    return bool(np.any(cx * cx + cy * cy < radius_sq))


# --------------------------------------------------------------------------------------------
# numba kernels
# --------------------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def _segment_hit(ox, oy, dx, dy, seg, k):  # pragma: no cover - compiled
    """Range along (dx, dy) to segment k, or inf; the expressions of ``scan_np``."""
    px = seg[k, 0] - ox
    py = seg[k, 1] - oy
    qx = seg[k, 2] - ox
    qy = seg[k, 3] - oy
    sp = dx * py - dy * px
    sq = dx * qy - dy * qx
    if (sp > 0.0 and sq > 0.0) or (sp < 0.0 and sq < 0.0):
        return np.inf
    den = sq - sp
    if den == 0.0:
        return np.inf
    num = px * seg[k, 5] - py * seg[k, 4]
    t = num / den
    if t >= 0.0:
        return t
    return np.inf


@njit(cache=True, nogil=True)
def _beam_brute(ox, oy, dx, dy, seg, max_range):  # pragma: no cover - compiled
    best = max_range
    for k in range(seg.shape[0]):
        t = _segment_hit(ox, oy, dx, dy, seg, k)
        if t < best:
            best = t
    return best


@njit(cache=True, nogil=True)
def _beam_grid(ox, oy, dx, dy, seg, cell_start, cell_items, gridf, gridi, max_range):  # pragma: no cover
    """Range of one beam, testing only the segments of the cells it crosses (DDA)."""
    x0 = gridf[_X0]
    y0 = gridf[_Y0]
    inv_h = gridf[_INV_H]
    h = gridf[_H]
    nx = gridi[_NX]
    ny = gridi[_NY]
    fx = (ox - x0) * inv_h
    fy = (oy - y0) * inv_h
    if not (0.0 <= fx < nx and 0.0 <= fy < ny):
        return _beam_brute(ox, oy, dx, dy, seg, max_range)
    i = int(fx)
    j = int(fy)
    if dx > 0.0:
        step_i = 1
        t_max_x = ((i + 1) * h + x0 - ox) / dx
        t_delta_x = h / dx
    elif dx < 0.0:
        step_i = -1
        t_max_x = (i * h + x0 - ox) / dx
        t_delta_x = -h / dx
    else:
        step_i = 0
        t_max_x = np.inf
        t_delta_x = np.inf
    if dy > 0.0:
        step_j = 1
        t_max_y = ((j + 1) * h + y0 - oy) / dy
        t_delta_y = h / dy
    elif dy < 0.0:
        step_j = -1
        t_max_y = (j * h + y0 - oy) / dy
        t_delta_y = -h / dy
    else:
        step_j = 0
        t_max_y = np.inf
        t_delta_y = np.inf
    best = max_range
    while True:
        cell = j * nx + i
        for m in range(cell_start[cell], cell_start[cell + 1]):
            t = _segment_hit(ox, oy, dx, dy, seg, cell_items[m])
            if t < best:
                best = t
        t_exit = min(t_max_x, t_max_y)
        if best <= t_exit or t_exit >= max_range:
            return best
        if t_max_x < t_max_y:
            i += step_i
            if i < 0 or i >= nx:
                return best
            t_max_x += t_delta_x
        else:
            j += step_j
            if j < 0 or j >= ny:
                return best
            t_max_y += t_delta_y


@njit(cache=True, nogil=True)
def _scan_into(ox, oy, cos_t, sin_t, beam_x, beam_y, seg, cell_start, cell_items, gridf, gridi, max_range, out):  # pragma: no cover
    use_grid = gridi[_USE_GRID] != 0
    for b in range(beam_x.shape[0]):
        dx = cos_t * beam_x[b] - sin_t * beam_y[b]
        dy = sin_t * beam_x[b] + cos_t * beam_y[b]
        if use_grid:
            out[b] = _beam_grid(ox, oy, dx, dy, seg, cell_start, cell_items, gridf, gridi, max_range)
        else:
            out[b] = _beam_brute(ox, oy, dx, dy, seg, max_range)


@njit(cache=True, nogil=True)
def scan_nb(ox, oy, cos_t, sin_t, beam_x, beam_y, seg, cell_start, cell_items, gridf, gridi, max_range, out):  # pragma: no cover
    """numba twin of :func:`scan_np` (brute force, or the DDA grid when ``gridi[2]``)."""
    _scan_into(ox, oy, cos_t, sin_t, beam_x, beam_y, seg, cell_start, cell_items, gridf, gridi, max_range, out)


@njit(cache=True, nogil=True)
def _segment_close(x, y, radius_sq, seg, seg_len_sq, k):  # pragma: no cover - compiled
    ax = x - seg[k, 0]
    ay = y - seg[k, 1]
    u = (ax * seg[k, 4] + ay * seg[k, 5]) / seg_len_sq[k]
    u = min(max(u, 0.0), 1.0)
    cx = ax - u * seg[k, 4]
    cy = ay - u * seg[k, 5]
    return cx * cx + cy * cy < radius_sq


@njit(cache=True, nogil=True)
def collides_nb(x, y, radius_sq, seg, seg_len_sq, cell_start, cell_items, gridf, gridi):  # pragma: no cover
    """numba twin of :func:`collides_np`; with the grid, tests the cells the disc overlaps."""
    if gridi[_USE_GRID] != 0:
        x0 = gridf[_X0]
        y0 = gridf[_Y0]
        inv_h = gridf[_INV_H]
        nx = gridi[_NX]
        ny = gridi[_NY]
        radius = np.sqrt(radius_sq)
        fx0 = (x - radius - x0) * inv_h
        fx1 = (x + radius - x0) * inv_h
        fy0 = (y - radius - y0) * inv_h
        fy1 = (y + radius - y0) * inv_h
        if fx0 >= 0.0 and fy0 >= 0.0 and fx1 < nx and fy1 < ny:
            for j in range(int(fy0), int(fy1) + 1):
                for i in range(int(fx0), int(fx1) + 1):
                    cell = j * nx + i
                    for m in range(cell_start[cell], cell_start[cell + 1]):
                        if _segment_close(x, y, radius_sq, seg, seg_len_sq, cell_items[m]):
                            return True
            return False
    for k in range(seg.shape[0]):
        if _segment_close(x, y, radius_sq, seg, seg_len_sq, k):
            return True
    return False


@njit(cache=True, nogil=True)
def batch_step_nb(
    poses,
    actions,
    motion,
    radius_sq,
    beam_x,
    beam_y,
    seg,
    seg_len_sq,
    cell_start,
    cell_items,
    gridf,
    gridi,
    max_range,
    obs,
    collided,
):  # pragma: no cover - compiled
    """Step every robot r by ``actions[r]`` and scan: poses (n, 3) are updated in place.

    ``motion`` rows are (forward distance, turn angle) per action. A translation that would
    collide is undone (``collided[r] = True``); turns never collide. Headings stay in (-pi, pi].
    """
    two_pi = 2.0 * np.pi
    for r in range(poses.shape[0]):
        a = actions[r]
        forward = motion[a, 0]
        turn = motion[a, 1]
        x = poses[r, 0]
        y = poses[r, 1]
        theta = poses[r, 2]
        hit = False
        if forward != 0.0:
            nx_ = x + forward * np.cos(theta)
            ny_ = y + forward * np.sin(theta)
            if collides_nb(nx_, ny_, radius_sq, seg, seg_len_sq, cell_start, cell_items, gridf, gridi):
                hit = True
            else:
                x = nx_
                y = ny_
        if turn != 0.0:
            theta = theta + turn
            if theta > np.pi:
                theta -= two_pi
            elif theta <= -np.pi:
                theta += two_pi
        poses[r, 0] = x
        poses[r, 1] = y
        poses[r, 2] = theta
        collided[r] = hit
        _scan_into(
            x, y, np.cos(theta), np.sin(theta), beam_x, beam_y, seg, cell_start, cell_items,
            gridf, gridi, max_range, obs[r],
        )
