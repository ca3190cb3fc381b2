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
    """The packed arrays the kernels read.

    Attributes:
        cell_start: (nx*ny + 1,) int64; the segments of cell c = j*nx + i are
            ``cell_items[cell_start[c]:cell_start[c+1]]``.
        cell_items: segment indices, int64.
        gridf: float64 (x0, y0, 1/h, h).
        gridi: int64 (nx, ny, use_grid).
    """

    cell_start: np.ndarray
    cell_items: np.ndarray
    gridf: np.ndarray
    gridi: np.ndarray

    @property
    def enabled(self) -> bool:
        return bool(self.gridi[2])

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.gridi[0]), int(self.gridi[1])

    @property
    def cell_size(self) -> float:
        return float(self.gridf[3])


def segment_table(segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows (px, py, qx, qy, ex, ey) with e = q - p, and |e|^2, as the kernels want them."""
    seg = np.ascontiguousarray(
        np.hstack([segments, segments[:, 2:4] - segments[:, 0:2]]), dtype=np.float64
    )
    length_sq = np.ascontiguousarray(seg[:, 4] ** 2 + seg[:, 5] ** 2)
    return seg, length_sq


def disabled_grid() -> SegmentGrid:
    """Placeholder arrays for brute force (the kernels take the same arguments either way)."""
    return SegmentGrid(
        cell_start=np.zeros(2, dtype=np.int64),
        cell_items=np.zeros(1, dtype=np.int64),
        gridf=np.array([0.0, 0.0, 1.0, 1.0]),
        gridi=np.array([1, 1, 0], dtype=np.int64),
    )


def build_grid(
    segments: np.ndarray, cell_size: float | None = None, *, max_cells: int = 1_000_000
) -> SegmentGrid:
    """Register every segment (rows px, py, qx, qy) in the cells it touches.

    The default cell size makes the cell count about twice the segment count, which keeps a
    few segments per non-empty cell; it is never below 5 cm.
    """
    lo = np.minimum(segments[:, 0:2], segments[:, 2:4]).min(axis=0)
    hi = np.maximum(segments[:, 0:2], segments[:, 2:4]).max(axis=0)
    margin = 1e-3 * max(1.0, float((hi - lo).max()))
    x0, y0 = lo - margin
    width, height = (hi - lo) + 2 * margin
    if cell_size is None:
        cell_size = max(0.05, math.sqrt(width * height / (2.0 * len(segments))))
    cell_size = max(cell_size, math.sqrt(width * height / max_cells))
    nx = max(1, math.ceil(width / cell_size))
    ny = max(1, math.ceil(height / cell_size))
    buckets: list[list[int]] = [[] for _ in range(nx * ny)]
    for k, (px, py, qx, qy) in enumerate(segments):
        i0, i1 = _cell_range(min(px, qx), max(px, qx), x0, cell_size, nx)
        j0, j1 = _cell_range(min(py, qy), max(py, qy), y0, cell_size, ny)
        ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1), indexing="ij")
        ii, jj = ii.ravel(), jj.ravel()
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
    items = [k for bucket in buckets for k in bucket]
    cell_items = np.array(items if items else [0], dtype=np.int64)
    return SegmentGrid(
        cell_start=cell_start,
        cell_items=cell_items,
        gridf=np.array([x0, y0, 1.0 / cell_size, cell_size]),
        gridi=np.array([nx, ny, 1], dtype=np.int64),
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
