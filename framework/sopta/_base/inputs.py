"""Input checks for feature learners: one sensation, or a batch of them."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import SoptaError

FloatArray = NDArray[np.float64]

__all__ = ["checked_input", "checked_samples"]


def checked_input(x: Any, dim: int, who: str) -> FloatArray:
    """``x`` as a contiguous, finite float64 vector of length ``dim``, or a SoptaError naming
    ``who`` (and, for non-finite values, the first bad index)."""
    arr = np.ascontiguousarray(x, dtype=np.float64)
    if arr.shape != (dim,):
        raise SoptaError(f"{who}: expected an input of shape ({dim},), got {arr.shape}")
    finite = np.isfinite(arr)
    if not finite.all():
        bad = int(np.flatnonzero(~finite)[0])
        raise SoptaError(
            f"{who}: input value {bad} is {arr[bad]} (NaN or infinite values are refused)"
        )
    return arr


def checked_samples(samples: Any, dim: int, who: str) -> FloatArray:
    """``samples`` as a contiguous, finite float64 array of shape (n, dim), or a SoptaError
    naming ``who`` and, for non-finite values, the first bad row."""
    data = np.ascontiguousarray(samples, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != dim:
        raise SoptaError(
            f"{who}: expected samples of shape (n, {dim}), got {data.shape}"
            + (" (use x[None, :] for one sample)" if data.shape == (dim,) else "")
        )
    if not np.all(np.isfinite(data)):
        row = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])
        raise SoptaError(f"{who}: sample {row} contains NaN or infinite values")
    return data
