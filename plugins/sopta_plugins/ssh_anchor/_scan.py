"""What the SSH's hand-made control laws read in one laser scan.

The Spatial Semantic Hierarchy's control level (Kuipers, AIJ 119, 2000) moves the robot with
two kinds of law: *path following*, which keeps to a path (here the midline of a corridor,
"balancing the clearances" to the walls on either side), and *hill climbing* on a
distinctiveness measure, which carries it to an isolated distinctive state. Both read the
scan through a handful of numbers, computed here in one pass over the beams:

* ``left``, ``right``: the clearance perpendicular to the heading on either side (the median
  of the three beams nearest +90 / -90 degrees), metres;
* ``front``: the free distance ahead along the corridor (the smallest offset ``r cos(b +
  tilt)`` along the corridor's axis of the beams within ``front_deg`` of that axis, with
  ``tilt`` the mean of the two sides' tilts where the walls give one, else 0: a wall across
  the corridor then reads its perpendicular distance however the robot is turned);
* ``tilt_left``, ``tilt_right``: the robot's heading relative to the wall on that side (radians,
  counter-clockwise positive), from a least-squares line through the side's beams between
  ``fit_deg`` and 90 degrees, or NaN where those hits are not one straight wall along the
  corridor (an opening, or a wall across the heading: tilted 40 degrees or more);
* ``far_left``, ``far_right``: the forward offset of the nearest wall point on that side whose
  lateral offset is at most ``threshold`` and that lies more than ``min_ahead`` ahead (where
  the side wall resumes past an opening, or the wall ahead; ``min_ahead`` leaves out the
  opening's near edge, just passed), infinity where there is none;
* ``nearest``: the smallest range (the clearance in the field of view).

The robot's frame: x ahead, y to the left; a beam at bearing ``b`` with range ``r`` hits the
point ``(r cos b, r sin b)``. A reading at the sensor's maximum is no hit.

``summarise`` is a numba kernel (the laws call it on every primitive step);
``summarise_reference`` is its pure-numpy reference, and a test checks that they agree.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sopta import FloatArray, SoptaError

__all__ = [
    "FIELDS",
    "ScanGeometry",
    "summarise",
    "summarise_reference",
    "half_width",
    "tilt_of",
]

#: the summary's entries, in order
FIELDS = (
    "left",
    "right",
    "front",
    "tilt_left",
    "tilt_right",
    "far_left",
    "far_right",
    "nearest",
)
LEFT, RIGHT, FRONT, TILT_LEFT, TILT_RIGHT, FAR_LEFT, FAR_RIGHT, NEAREST = range(len(FIELDS))

#: a side's wall counts as one straight line when every fitted hit lies within this (m)
_STRAIGHT_M = 0.05
#: ... and as a wall along the corridor when the robot is turned less than this to it (a
#: straight wall across the heading, such as the far side of a branch, gives no tilt)
_MAX_TILT = math.radians(40.0)


class ScanGeometry:
    """The bearings of a scan's beams and what the summary needs of them.

    Args:
        angles: the bearing of each beam (radians, ascending from the right), or None for
            ``n`` beams spread evenly over ``fov_deg`` (a sensor that gives no bearings).
        n: the number of beams.
        max_range: a reading at or above it is no hit.
        front_deg: beams within this of the corridor's axis measure the free distance ahead.
        fit_deg: the side walls' lines are fitted to the beams between this and 90 degrees.
    """

    def __init__(
        self,
        angles: FloatArray | None,
        n: int,
        max_range: float,
        *,
        fov_deg: float = 180.0,
        front_deg: float = 15.0,
        fit_deg: float = 55.0,
    ) -> None:
        if angles is None:
            angles = np.radians(np.linspace(-fov_deg / 2, fov_deg / 2, n))
        bearings = np.asarray(angles, dtype=np.float64)
        if bearings.shape != (n,) or n < 3 or not np.all(np.diff(bearings) > 0):
            raise SoptaError(
                f"ssh_anchor: the scan needs at least 3 beams with ascending bearings, got "
                f"{bearings.shape[0] if bearings.ndim else 0} bearings for {n} readings"
            )
        self.n = n
        self.bearings = bearings
        self.cos = np.cos(bearings)
        self.sin = np.sin(bearings)
        self.max_range = float(max_range)
        # the three beams nearest each perpendicular
        self.left_beams = np.sort(np.argsort(np.abs(bearings - np.pi / 2))[:3]).astype(np.int64)
        self.right_beams = np.sort(np.argsort(np.abs(bearings + np.pi / 2))[:3]).astype(np.int64)
        # the beams within this of the corridor's axis measure the free distance ahead: at
        # least half the widest gap between beams, so that a sparse scan has one there too
        self.front_rad = max(math.radians(front_deg), float(np.max(np.diff(bearings))) / 2 + 1e-9)
        fit = np.radians(fit_deg)
        self.fit_left = (bearings >= fit) & (bearings <= np.pi / 2 + 1e-9)
        self.fit_right = (bearings <= -fit) & (bearings >= -np.pi / 2 - 1e-9)

    def summary(
        self,
        ranges: FloatArray,
        threshold: float,
        min_ahead: float = 0.0,
        *,
        accelerate: bool = True,
    ) -> FloatArray:
        """The scan's summary (``FIELDS``) with ``threshold`` and ``min_ahead`` for the far
        edges."""
        if accelerate:
            out = np.empty(len(FIELDS))
            summarise(
                ranges,
                self.cos,
                self.sin,
                self.left_beams,
                self.right_beams,
                self.bearings,
                self.front_rad,
                self.fit_left,
                self.fit_right,
                self.max_range,
                float(threshold),
                float(min_ahead),
                out,
            )
            return out
        return summarise_reference(ranges, self, float(threshold), float(min_ahead))


def tilt_of(summary: FloatArray) -> float:
    """The robot's heading relative to the corridor: the mean of the sides' tilts that are
    known, 0 where neither wall gives one."""
    tilts = [t for t in (summary[TILT_LEFT], summary[TILT_RIGHT]) if not math.isnan(t)]
    return sum(tilts) / len(tilts) if tilts else 0.0


def half_width(summary: FloatArray) -> float:
    """Half the corridor's width between the walls on either side: the perpendicular
    clearances, corrected for the robot's tilt."""
    return float(summary[LEFT] + summary[RIGHT]) * math.cos(tilt_of(summary)) / 2


def summarise_reference(
    ranges: FloatArray, geometry: ScanGeometry, threshold: float, min_ahead: float = 0.0
) -> FloatArray:
    """Numpy reference of :func:`summarise`."""
    r = np.asarray(ranges, dtype=np.float64)
    g = geometry
    x, y = r * g.cos, r * g.sin
    hit = r < g.max_range
    out = np.empty(len(FIELDS))
    out[LEFT] = float(np.median(r[g.left_beams]))
    out[RIGHT] = float(np.median(r[g.right_beams]))
    out[TILT_LEFT] = _tilt_reference(x, y, hit & g.fit_left)
    out[TILT_RIGHT] = _tilt_reference(x, y, hit & g.fit_right)
    axis = g.bearings + tilt_of(out)
    out[FRONT] = float(np.min((r * np.cos(axis))[np.abs(axis) <= g.front_rad]))
    for index, side in ((FAR_LEFT, y > 0), (FAR_RIGHT, y < 0)):
        near = hit & side & (np.abs(y) <= threshold) & (x > min_ahead)
        out[index] = float(np.min(x[near])) if near.any() else math.inf
    out[NEAREST] = float(np.min(r))
    return out


def _tilt_reference(x: FloatArray, y: FloatArray, mask: np.ndarray) -> float:
    """The heading relative to a straight wall through the masked hits, NaN if not one."""
    if mask.sum() < 3:
        return math.nan
    xs, ys = x[mask], y[mask]
    mx, my = xs.mean(), ys.mean()
    sxx = float(np.sum((xs - mx) ** 2))
    if sxx <= 1e-12:
        return math.nan
    slope = float(np.sum((xs - mx) * (ys - my))) / sxx
    residual = ys - (my + slope * (xs - mx))
    if float(np.max(np.abs(residual))) > _STRAIGHT_M:
        return math.nan
    # the wall runs along the corridor: a wall whose lateral offset falls as x grows means the
    # robot is turned towards it, i.e. rotated by atan(-slope) relative to the wall
    tilt = math.atan(-slope)
    return tilt if abs(tilt) < _MAX_TILT else math.nan


@njit(cache=True)
def _median3(r: FloatArray, beams: np.ndarray) -> float:
    a, b, c = r[beams[0]], r[beams[1]], r[beams[2]]
    return max(min(a, b), min(max(a, b), c))


@njit(cache=True)
def _tilt(
    r: FloatArray, cos: FloatArray, sin: FloatArray, mask: np.ndarray, max_range: float
) -> float:
    n = 0
    sx = 0.0
    sy = 0.0
    for i in range(r.shape[0]):
        if mask[i] and r[i] < max_range:
            n += 1
            sx += r[i] * cos[i]
            sy += r[i] * sin[i]
    if n < 3:
        return math.nan
    mx = sx / n
    my = sy / n
    sxx = 0.0
    sxy = 0.0
    for i in range(r.shape[0]):
        if mask[i] and r[i] < max_range:
            dx = r[i] * cos[i] - mx
            sxx += dx * dx
            sxy += dx * (r[i] * sin[i] - my)
    if sxx <= 1e-12:
        return math.nan
    slope = sxy / sxx
    worst = 0.0
    for i in range(r.shape[0]):
        if mask[i] and r[i] < max_range:
            res = abs(r[i] * sin[i] - (my + slope * (r[i] * cos[i] - mx)))
            if res > worst:
                worst = res
    if worst > _STRAIGHT_M:
        return math.nan
    tilt = math.atan(-slope)
    return tilt if abs(tilt) < _MAX_TILT else math.nan


@njit(cache=True)
def summarise(
    r: FloatArray,
    cos: FloatArray,
    sin: FloatArray,
    left_beams: np.ndarray,
    right_beams: np.ndarray,
    bearings: FloatArray,
    front_rad: float,
    fit_left: np.ndarray,
    fit_right: np.ndarray,
    max_range: float,
    threshold: float,
    min_ahead: float,
    out: FloatArray,
) -> None:
    """The scan's summary (``FIELDS``) into ``out``: one pass per quantity, no allocation."""
    out[0] = _median3(r, left_beams)
    out[1] = _median3(r, right_beams)
    tilt_left = _tilt(r, cos, sin, fit_left, max_range)
    tilt_right = _tilt(r, cos, sin, fit_right, max_range)
    if math.isnan(tilt_left):
        tilt = 0.0 if math.isnan(tilt_right) else tilt_right
    elif math.isnan(tilt_right):
        tilt = tilt_left
    else:
        tilt = (tilt_left + tilt_right) / 2
    ct, st = math.cos(tilt), math.sin(tilt)
    front = math.inf
    nearest = math.inf
    far_left = math.inf
    far_right = math.inf
    for i in range(r.shape[0]):
        x = r[i] * cos[i]
        y = r[i] * sin[i]
        if abs(bearings[i] + tilt) <= front_rad:
            along = r[i] * (cos[i] * ct - sin[i] * st)  # r cos(b + tilt)
            if along < front:
                front = along
        if r[i] < nearest:
            nearest = r[i]
        if r[i] < max_range and x > min_ahead and abs(y) <= threshold:
            if y > 0.0 and x < far_left:
                far_left = x
            elif y < 0.0 and x < far_right:
                far_right = x
    out[2] = front
    out[3] = tilt_left
    out[4] = tilt_right
    out[5] = far_left
    out[6] = far_right
    out[7] = nearest
