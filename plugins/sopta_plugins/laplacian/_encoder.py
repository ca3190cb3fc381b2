"""The Laplacian's graph-drawing objective (Wu, Tucker and Nachum, ICLR 2019), solved exactly.

The exploration walk is a graph: two scans are joined when the robot saw them at most
``window`` primitive steps apart (never across a restart). The graph-drawing objective asks
for ``d`` functions of the scan that change as little as possible along the walk's edges,

    minimise  E_(u,v) ||f(u) - f(v)||^2   subject to   E_u[f f^T] = I  (and E_u[f] = 0),

so that scans a few steps apart are near each other in ``f`` and scans many steps apart are
far: the encoding's metric follows the walk's temporal distance, not the scans' resemblance.
Wu et al. train a network by stochastic gradients on a penalised form of it; here ``f`` is a
linear map of random Fourier features of the scan (Rahimi and Recht 2007, a fixed nonlinear
basis of the Gaussian kernel), and for that family the constrained problem has an exact
solution: the ``d`` smallest generalised eigenvectors of (edge scatter, feature covariance),
i.e. Laplacian eigenmaps / slow feature analysis. No learning rate, no epochs, the same
numbers on every machine for a seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import sopta
from sopta import FloatArray, IntArray

__all__ = [
    "LaplacianEncoder",
    "fit_laplacian_encoder",
    "random_features",
    "same_segment_pairs",
]

#: rows of the walk turned into random features at a time (bounds the memory of a fit)
_CHUNK = 8192
#: scan pairs drawn to set the kernel's length scale (their median distance)
_SCALE_PAIRS = 4000


def random_features(
    samples: FloatArray, omega: FloatArray, phase: FloatArray, length_scale: float
) -> FloatArray:
    """``sqrt(2/D) cos(x omega / length_scale + phase)``, shape (n, D): random Fourier features
    whose inner products approximate a Gaussian kernel of width ``length_scale``."""
    projected = samples @ omega
    projected /= length_scale
    projected += phase
    np.cos(projected, out=projected)
    projected *= np.sqrt(2.0 / omega.shape[1])
    return projected


@dataclass(frozen=True)
class LaplacianEncoder:
    """``f(x) = (phi(x) - mean) @ projection``: the solved graph drawing.

    Attributes:
        omega, phase, length_scale: the random Fourier basis ``phi`` (dim x D, D, scalar).
        mean: the mean of ``phi`` over the walk (D,).
        projection: the generalised eigenvectors (D x d), slowest first.
        slowness: ``E_(u,v) (f_i(u) - f_i(v))^2`` of each coordinate on the walk's edges, (d,):
            the eigenvalues, ascending (each coordinate has unit variance on the walk).
    """

    omega: FloatArray
    phase: FloatArray
    length_scale: float
    mean: FloatArray
    projection: FloatArray
    slowness: FloatArray

    @property
    def size(self) -> int:
        return int(self.projection.shape[1])

    def encode(self, samples: FloatArray) -> FloatArray:
        """The codes of ``samples`` (n, dim), shape (n, d)."""
        out = np.empty((len(samples), self.size))
        for start in range(0, len(samples), _CHUNK):
            rows = samples[start : start + _CHUNK]
            phi = random_features(rows, self.omega, self.phase, self.length_scale)
            phi -= self.mean
            out[start : start + len(rows)] = phi @ self.projection
        return out


def same_segment_pairs(n: int, segment_starts: IntArray, lag: int) -> IntArray:
    """Indices t of the pairs (t, t + lag) of an n-sample walk that lie in one segment (no
    segment starts at any of t+1 .. t+lag)."""
    if lag >= n:
        return np.zeros(0, dtype=np.int64)
    segment = np.searchsorted(np.asarray(segment_starts, dtype=np.int64), np.arange(n), "right")
    return np.flatnonzero(segment[:-lag] == segment[lag:]).astype(np.int64)


def fit_laplacian_encoder(
    samples: FloatArray,
    segment_starts: IntArray,
    *,
    omega: FloatArray,
    phase: FloatArray,
    dims: int,
    bandwidth: float,
    window: int,
    ridge: float,
    rng: np.random.Generator,
) -> LaplacianEncoder:
    """Solve the graph drawing of the walk ``samples`` (n, dim), in order, whose segments start
    at ``segment_starts`` (sample indices; a teleport precedes each).

    The kernel's length scale is ``bandwidth`` times the median distance between random pairs
    of the walk's scans, so the basis fits the sensor's units by itself.
    """
    n = len(samples)
    basis = omega.shape[1]
    pairs = [same_segment_pairs(n, segment_starts, lag) for lag in range(1, window + 1)]
    n_pairs = sum(len(p) for p in pairs)
    if n_pairs == 0:
        raise sopta.SoptaError(
            f"laplacian: the walk of {n} samples has no two consecutive samples in one segment: "
            "the encoder learns from which scans follow each other"
        )
    a, b = rng.integers(n, size=(2, _SCALE_PAIRS))
    distances = np.linalg.norm(samples[a] - samples[b], axis=1)
    median = float(np.median(distances[a != b])) if np.any(a != b) else 0.0
    if not median > 0.0:
        raise sopta.SoptaError("laplacian: every scan of the walk is the same; nothing to encode")
    length_scale = bandwidth * median
    phi = np.empty((n, basis))
    for start in range(0, n, _CHUNK):
        phi[start : start + _CHUNK] = random_features(
            samples[start : start + _CHUNK], omega, phase, length_scale
        )
    mean = phi.mean(axis=0)
    phi -= mean
    covariance = phi.T @ phi / n
    scatter = np.zeros((basis, basis))
    for lag, starts in enumerate(pairs, start=1):
        for chunk in range(0, len(starts), _CHUNK):
            t = starts[chunk : chunk + _CHUNK]
            diff = phi[t] - phi[t + lag]
            scatter += diff.T @ diff
    scatter /= n_pairs
    # a ridge on the covariance keeps directions the walk barely varies in from being chosen
    # as "slow" only because they hardly move at all
    covariance += (ridge * np.trace(covariance) / basis) * np.eye(basis)
    # whiten the covariance on the directions the walk's scans actually span (a basis larger
    # than the number of distinct scans leaves some directions empty)
    variances, axes = np.linalg.eigh(covariance)
    kept = variances > 1e-10 * max(float(variances[-1]), 1e-300)
    if int(kept.sum()) < dims:
        raise sopta.SoptaError(
            f"laplacian: the walk's scans span only {int(kept.sum())} directions of the "
            f"{basis} random features, fewer than dims {dims}: lower dims or explore more"
        )
    whitening = axes[:, kept] / np.sqrt(variances[kept])
    whitened = whitening.T @ scatter @ whitening
    eigenvalues, vectors = np.linalg.eigh((whitened + whitened.T) / 2.0)
    projection = whitening @ vectors[:, :dims]
    # eigenvectors have no sign: fix it (the largest loading positive) so refits agree
    signs = np.sign(projection[np.abs(projection).argmax(axis=0), np.arange(dims)])
    projection *= np.where(signs == 0, 1.0, signs)
    return LaplacianEncoder(
        omega=omega,
        phase=phase,
        length_scale=length_scale,
        mean=mean,
        projection=np.ascontiguousarray(projection),
        slowness=eigenvalues[:dims].copy(),
    )
