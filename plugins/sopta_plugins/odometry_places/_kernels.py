"""The odometry place model's arithmetic: poses in SE(2), basins of one view, the filter.

A pose is ``(x, y, theta)`` in the frame of the episode's start (``World.odometry``). Two
poses are compared by ``sqrt(dx^2 + dy^2 + (heading_scale * dtheta)^2)`` (metres; the heading
difference wrapped to ``(-pi, pi]``).

The filter runs along recorded episodes (to fit) and online (one distinctive state at a time):
the robot's odometry is corrected by an offset, the view and the corrected pose pick the
nearest basin of the view (the place), and a basin that lies within ``anchor_radius`` re-anchors
the offset, so that the corrected pose moves ``anchor_gain`` of the way to the basin's centre
and drift does not grow over an episode. ``filter_reference`` is the plain loop (the online
step runs the same ``_locate`` per state); ``filter_kernel`` is the same loop compiled with
numba for refits over thousands of states; tests/test_odometry_places.py checks they agree.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sopta import FloatArray, IntArray

__all__ = [
    "IDENTITY",
    "cluster_poses",
    "compose",
    "filter_kernel",
    "filter_reference",
    "invert",
    "pose_distances",
]

IDENTITY = np.zeros(3)


def _wrap(angle: FloatArray | float) -> FloatArray | float:
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def compose(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a (+) b``: pose ``b`` given in the frame of pose ``a``, in ``a``'s parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]])


def invert(b: FloatArray) -> FloatArray:
    """``b^-1``: ``compose(b, invert(b))`` is the identity."""
    c, s = math.cos(b[2]), math.sin(b[2])
    return np.array([-c * b[0] - s * b[1], s * b[0] - c * b[1], -b[2]])


def pose_distances(poses: FloatArray, centres: FloatArray, heading_scale: float) -> FloatArray:
    """``(m, k)`` distances between ``(m, 3)`` poses and ``(k, 3)`` centres."""
    d = poses[:, None, :] - centres[None, :, :]
    turn = _wrap(d[..., 2])
    return np.asarray(np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2 + (heading_scale * turn) ** 2))


def _embed(poses: FloatArray, heading_scale: float) -> FloatArray:
    """Poses as points whose mean is the circular mean (heading on a circle of radius
    ``heading_scale``): means of basins without a wrap at +-pi."""
    scale = max(heading_scale, 1e-9)
    return np.stack(
        [poses[:, 0], poses[:, 1], scale * np.cos(poses[:, 2]), scale * np.sin(poses[:, 2])],
        axis=1,
    )


def _means(poses: FloatArray, labels: IntArray, k: int, heading_scale: float) -> FloatArray:
    points = _embed(poses, heading_scale)
    sums = np.zeros((k, 4))
    np.add.at(sums, labels, points)
    sizes = np.bincount(labels, minlength=k)[:, None]
    mean = sums / np.maximum(sizes, 1)
    return np.stack([mean[:, 0], mean[:, 1], np.arctan2(mean[:, 3], mean[:, 2])], axis=1)


def cluster_poses(
    poses: FloatArray,
    *,
    radius: float,
    heading_scale: float,
    max_basins: int,
    min_count: int,
    start: FloatArray | None = None,
    iterations: int = 50,
) -> tuple[FloatArray, IntArray]:
    """The basins of one view: ``(centres (k, 3), labels (m,))``.

    DP-means (Kulis and Jordan, ICML 2012) with a cap: Lloyd steps from ``start`` (or the
    mean of all poses); while some pose lies farther than ``radius`` from every centre and
    fewer than ``max_basins`` centres exist, the farthest such pose becomes a new centre.
    Basins with fewer than ``min_count`` poses are then dissolved into their nearest
    neighbour (the largest basin is always kept). Deterministic: ties go to the lowest index.
    """
    if len(poses) == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    if start is None or len(start) == 0:
        centres = _means(poses, np.zeros(len(poses), dtype=np.int64), 1, heading_scale)
    else:
        centres = np.array(start[:max_basins], dtype=np.float64)
    labels = np.full(len(poses), -1, dtype=np.int64)
    for _ in range(iterations):
        d = pose_distances(poses, centres, heading_scale)
        new = np.argmin(d, axis=1)
        nearest = d[np.arange(len(poses)), new]
        far = int(np.argmax(nearest))
        if nearest[far] > radius and len(centres) < max_basins:
            centres = np.vstack([centres, poses[far]])
            continue
        used = np.unique(new)  # a centre that nobody chose is dropped
        new = np.searchsorted(used, new)
        centres = _means(poses, new, len(used), heading_scale)
        if np.array_equal(new, labels):
            break
        labels = new
    # dissolve the basins too small to be places into their nearest large neighbour
    sizes = np.bincount(labels, minlength=len(centres))
    keep = sizes >= min_count
    if not keep.any():
        keep[int(np.argmax(sizes))] = True
    if not keep.all():
        centres = centres[keep]
        labels = np.argmin(pose_distances(poses, centres, heading_scale), axis=1)
        centres = _means(poses, labels, len(centres), heading_scale)
    return centres, labels.astype(np.int64)


def _locate(
    view: int,
    odometry: FloatArray,
    offset: FloatArray,
    centres: FloatArray,
    active: np.ndarray,
    heading_scale: float,
    anchor_radius: float,
    anchor_gain: float,
) -> tuple[int, FloatArray, bool]:
    """One distinctive state: ``(slot, new offset, anchored)``. The slot of the nearest active
    basin of ``view`` to the corrected pose ``offset (+) odometry`` (slot 0 when the view has
    none); the offset re-anchored when that basin lies within ``anchor_radius``."""
    slots = np.flatnonzero(active[view])
    if len(slots) == 0:
        return 0, offset, False
    corrected = compose(offset, odometry)
    d = pose_distances(corrected[None, :], centres[view, slots], heading_scale)[0]
    j = int(np.argmin(d))
    slot = int(slots[j])
    if d[j] > anchor_radius or anchor_gain <= 0.0:
        return slot, offset, False
    centre = centres[view, slot]
    target = corrected.copy()
    target[:2] += anchor_gain * (centre[:2] - corrected[:2])
    target[2] += anchor_gain * float(_wrap(centre[2] - corrected[2]))
    return slot, compose(target, invert(odometry)), True


def filter_reference(
    views: IntArray,
    odometry: FloatArray,
    starts: IntArray,
    centres: FloatArray,
    active: np.ndarray,
    heading_scale: float,
    anchor_radius: float,
    anchor_gain: float,
) -> tuple[IntArray, FloatArray]:
    """The filter along recorded episodes, the plain loop: ``(slots (m,), corrected (m, 3))``
    for the ``m`` distinctive states ``views`` / ``odometry`` of all episodes end to end
    (``starts``: the index of each episode's first state; the offset starts at the identity
    there)."""
    m = len(views)
    slots = np.zeros(m, dtype=np.int64)
    corrected = np.zeros((m, 3))
    first = np.zeros(m, dtype=bool)
    first[starts] = True
    offset = IDENTITY.copy()
    for i in range(m):
        if first[i]:
            offset = IDENTITY.copy()
        corrected[i] = compose(offset, odometry[i])
        slot, offset, _ = _locate(
            int(views[i]),
            odometry[i],
            offset,
            centres,
            active,
            heading_scale,
            anchor_radius,
            anchor_gain,
        )
        slots[i] = slot
    return slots, corrected


@njit(cache=True)
def filter_kernel(
    views: np.ndarray,
    odometry: np.ndarray,
    starts: np.ndarray,
    centres: np.ndarray,
    active: np.ndarray,
    heading_scale: float,
    anchor_radius: float,
    anchor_gain: float,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled; filter_reference is tested
    """:func:`filter_reference`, compiled (the same arithmetic, one loop over all states)."""
    m = views.shape[0]
    slots = np.zeros(m, dtype=np.int64)
    corrected = np.zeros((m, 3))
    first = np.zeros(m, dtype=np.bool_)
    for s in starts:
        first[s] = True
    ox, oy, ot = 0.0, 0.0, 0.0
    two_pi = 2.0 * np.pi
    for i in range(m):
        if first[i]:
            ox, oy, ot = 0.0, 0.0, 0.0
        bx, by, bt = odometry[i, 0], odometry[i, 1], odometry[i, 2]
        c, s = math.cos(ot), math.sin(ot)
        cx, cy, ct = ox + c * bx - s * by, oy + s * bx + c * by, ot + bt
        corrected[i, 0], corrected[i, 1], corrected[i, 2] = cx, cy, ct
        view = views[i]
        best, best_d = -1, np.inf
        for slot in range(active.shape[1]):
            if not active[view, slot]:
                continue
            turn = (ct - centres[view, slot, 2] + np.pi) % two_pi - np.pi
            dx, dy = cx - centres[view, slot, 0], cy - centres[view, slot, 1]
            d = math.sqrt(dx * dx + dy * dy + (heading_scale * turn) ** 2)
            if d < best_d:
                best, best_d = slot, d
        if best < 0:
            slots[i] = 0
            continue
        slots[i] = best
        if best_d > anchor_radius or anchor_gain <= 0.0:
            continue
        tx = cx + anchor_gain * (centres[view, best, 0] - cx)
        ty = cy + anchor_gain * (centres[view, best, 1] - cy)
        tt = ct + anchor_gain * ((centres[view, best, 2] - ct + np.pi) % two_pi - np.pi)
        # offset = target (+) odometry^-1
        c, s = math.cos(bt), math.sin(bt)
        ix, iy, it = -c * bx - s * by, s * bx - c * by, -bt
        c, s = math.cos(tt), math.sin(tt)
        ox, oy, ot = tx + c * ix - s * iy, ty + s * ix + c * iy, tt + it
    return slots, corrected
