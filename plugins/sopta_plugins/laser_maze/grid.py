"""A uniform grid over the walls: each cell lists the segments that pass through it.

Ray casting walks the cells a beam crosses and tests only their segments, so the cost of a
scan grows with the cells crossed, not with the size of the map. A segment is registered in
every cell that it touches after the cell is grown by a small pad, so that a beam that crosses
a cell corner exactly, or a segment that ends on a cell border, is never missed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SegmentGrid", "build_grid", "segment_table"]

#: cells are grown by this many metres when registering segments (far above rounding error)
_PAD = 1e-6


@dataclass(frozen=True, eq=False)
class SegmentGrid:
    """Which segments pass through which cell.

    Attributes:
        cell_start: (nx*ny + 1,) int64; the segments of cell c = j*nx + i are
            ``cell_items[cell_start[c]:cell_start[c+1]]``.
        cell_items: segment indices, int64.
        x0, y0: lower-left corner of cell (0, 0); h: cell side in metres.
        nx, ny: cells along x and y.
    """

    cell_start: np.ndarray
    cell_items: np.ndarray
    x0: float
    y0: float
    h: float
    nx: int
    ny: int

    @property
    def mean_per_cell(self) -> float:
        return len(self.cell_items) / (self.nx * self.ny)


def segment_table(segments: np.ndarray) -> np.ndarray:
    """Rows (px, py, qx, qy, ex, ey, |e|^2) with e = q - p: the ``walls`` rows of the kernels."""
    segments = np.asarray(segments, dtype=np.float64)
    e = segments[:, 2:4] - segments[:, 0:2]
    length_sq = e[:, 0] * e[:, 0] + e[:, 1] * e[:, 1]
    return np.ascontiguousarray(np.column_stack([segments, e, length_sq]))


def build_grid(
    segments: np.ndarray, cell_size: float | None = None, *, max_cells: int = 1_000_000
) -> SegmentGrid:
    """Register every segment (rows px, py, qx, qy) in the cells it touches.

    The default cell side is sqrt(area / n_segments) (about one cell per segment), never below
    25 cm; in the 1000-segment benchmark hall it was the fastest of the sizes tried.
    """
    lo = np.minimum(segments[:, 0:2], segments[:, 2:4]).min(axis=0)
    hi = np.maximum(segments[:, 0:2], segments[:, 2:4]).max(axis=0)
    margin = 1e-3 * max(1.0, float((hi - lo).max()))
    x0, y0 = lo - margin
    width, height = (hi - lo) + 2 * margin
    if cell_size is None:
        cell_size = max(0.25, math.sqrt(width * height / len(segments)))
    cell_size = max(cell_size, math.sqrt(width * height / max_cells))
    nx = max(1, math.ceil(width / cell_size))
    ny = max(1, math.ceil(height / cell_size))
    buckets: list[list[int]] = [[] for _ in range(nx * ny)]
    for k, (px, py, qx, qy) in enumerate(segments):
        i0, i1 = _cell_range(min(px, qx), max(px, qx), x0, cell_size, nx)
        j0, j1 = _cell_range(min(py, qy), max(py, qy), y0, cell_size, ny)
        cols, rows = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1), indexing="ij")
        ii, jj = cols.ravel(), rows.ravel()
        touch = _segment_touches_boxes(
            px,
            py,
            qx,
            qy,
            x0 + ii * cell_size - _PAD,
            y0 + jj * cell_size - _PAD,
            x0 + (ii + 1) * cell_size + _PAD,
            y0 + (jj + 1) * cell_size + _PAD,
        )
        for i, j in zip(ii[touch], jj[touch], strict=True):
            buckets[j * nx + i].append(k)
    counts = np.array([len(b) for b in buckets], dtype=np.int64)
    cell_start = np.zeros(nx * ny + 1, dtype=np.int64)
    np.cumsum(counts, out=cell_start[1:])
    cell_items = np.array([k for bucket in buckets for k in bucket], dtype=np.int64)
    return SegmentGrid(
        cell_start=cell_start,
        cell_items=cell_items,
        x0=float(x0),
        y0=float(y0),
        h=float(cell_size),
        nx=int(nx),
        ny=int(ny),
    )


def _cell_range(a: float, b: float, origin: float, h: float, n: int) -> tuple[int, int]:
    first = math.floor((a - _PAD - origin) / h)
    last = math.floor((b + _PAD - origin) / h)
    return max(0, first), min(n - 1, last)


def _segment_touches_boxes(
    px: float,
    py: float,
    qx: float,
    qy: float,
    xmin: np.ndarray,
    ymin: np.ndarray,
    xmax: np.ndarray,
    ymax: np.ndarray,
) -> np.ndarray:
    """Liang-Barsky: whether segment p->q meets each closed box [xmin, xmax] x [ymin, ymax]."""
    dx, dy = qx - px, qy - py
    t0 = np.zeros(xmin.shape)
    t1 = np.ones(xmin.shape)
    ok = np.ones(xmin.shape, dtype=bool)
    for delta, lo, hi, start in ((dx, xmin, xmax, px), (dy, ymin, ymax, py)):
        if delta == 0.0:
            ok &= (start >= lo) & (start <= hi)
            continue
        ta = (lo - start) / delta
        tb = (hi - start) / delta
        t0 = np.maximum(t0, np.minimum(ta, tb))
        t1 = np.minimum(t1, np.maximum(ta, tb))
    return ok & (t0 <= t1)
