"""Statistics over independent runs: what the figures draw and what comparisons report.

Pure numpy (no scipy). Every function takes per-run numbers (one value per independent run, or
a ``(runs, episodes)`` array of returns) and refuses empty or non-finite input with a
:class:`sopta.SoptaError`.

- :func:`summarize`: mean, standard error and the Student t 95% confidence interval
  ``mean +- t_{0.975, n-1} * s / sqrt(n)``.
- :func:`summarize_clusters`: the same over clusters of runs that are not independent (the
  runs that share a feature set): the Student t interval over the K cluster means, K - 1
  degrees of freedom.
- :func:`iqm`: the interquartile mean (Agarwal et al., 2021, "Deep Reinforcement Learning at the
  Edge of the Statistical Precipice", the rliable library): the mean of the middle 50% of the
  values, with ``scipy.stats.trim_mean(values, 0.25)`` semantics.
- :func:`iqm_curve`: per-episode IQM across runs with a 95% percentile interval from a
  stratified bootstrap over runs (the same resampled runs for every episode, as rliable does).
- :func:`probability_of_improvement`: ``P(X > Y) + 0.5 P(X = Y)`` over runs (rliable's
  definition, the Mann-Whitney U statistic over ``n * m``) with a bootstrap interval that
  resamples the runs of X and of Y independently (or, given clusters, their clusters).
- :func:`moving_average` and :func:`bin_episodes`: smoothing helpers for learning curves.

Bootstrap draws come from ``np.random.default_rng(seed)``: the same inputs and seed give the same
interval, whatever the chunk size used internally to bound memory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypedDict, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._base.errors import SoptaError

__all__ = [
    "CurveEstimate",
    "ImprovementEstimate",
    "Summary",
    "bin_episodes",
    "iqm",
    "iqm_curve",
    "mean_se_curve",
    "moving_average",
    "probability_of_improvement",
    "regularized_incomplete_beta",
    "student_t_cdf",
    "student_t_quantile",
    "summarize",
    "summarize_clusters",
]

FloatArray = NDArray[np.float64]

#: number of bootstrap resamples rliable uses by default for its interval estimates
DEFAULT_REPS = 2000
#: fewer independent units than this (runs, or feature sets) make an interval unreliable:
#: summaries and comparisons say so
MIN_UNITS = 5
#: upper bound on the number of floats a vectorised bootstrap chunk materialises at once
_CHUNK_FLOATS = 4_000_000


class Summary(TypedDict):
    """Mean, standard error and Student t 95% confidence interval of per-run values."""

    mean: float
    se: float
    ci95: list[float]


class ImprovementEstimate(TypedDict):
    """Probability of improvement with its 95% bootstrap interval."""

    p: float
    ci95: list[float]


@dataclass(frozen=True, slots=True)
class CurveEstimate:
    """A per-episode point estimate with a pointwise 95% interval, each of shape (episodes,)."""

    point: FloatArray
    low: FloatArray
    high: FloatArray


# -- input checks ---------------------------------------------------------------------------
def _as_finite(values: ArrayLike, what: str, *, ndim: int | None = None) -> FloatArray:
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SoptaError(f"{what} must be numbers: {exc}") from None
    if ndim is not None and array.ndim != ndim:
        shape = "(runs,)" if ndim == 1 else "(runs, episodes)"
        raise SoptaError(f"{what} must have shape {shape}, got an array of shape {array.shape}")
    if array.size == 0:
        raise SoptaError(f"{what} is empty (shape {array.shape}): need at least one run")
    if not np.all(np.isfinite(array)):
        bad = int(np.size(array) - np.count_nonzero(np.isfinite(array)))
        raise SoptaError(f"{what} contains {bad} NaN or infinite value(s)")
    return array


def _check_reps(reps: int) -> None:
    if isinstance(reps, bool) or not isinstance(reps, (int, np.integer)) or reps < 1:
        raise SoptaError(f"reps (bootstrap resamples) must be a positive integer, got {reps!r}")


# -- Student t distribution -----------------------------------------------------------------
def regularized_incomplete_beta(x: float, a: float, b: float) -> float:
    """The regularised incomplete beta function ``I_x(a, b)`` for ``a, b > 0``, ``0 <= x <= 1``.

    ``I_x(a, b) = B(x; a, b) / B(a, b)``, evaluated with the continued fraction of Numerical
    Recipes (section 6.4, modified Lentz's method), using the symmetry
    ``I_x(a, b) = 1 - I_{1-x}(b, a)`` where the fraction converges slowly.
    """
    if not (a > 0 and b > 0):
        raise SoptaError(f"incomplete beta needs a > 0 and b > 0, got a={a}, b={b}")
    if not 0.0 <= x <= 1.0:
        raise SoptaError(f"incomplete beta needs 0 <= x <= 1, got x={x}")
    if x == 0.0 or x == 1.0:
        return x
    log_front = (
        math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    )
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(log_front) * _beta_continued_fraction(x, a, b) / a
    return 1.0 - math.exp(log_front) * _beta_continued_fraction(1.0 - x, b, a) / b


def _beta_continued_fraction(x: float, a: float, b: float) -> float:
    tiny = 1e-300
    eps = 1e-15
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c = 1.0
    d = 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 10_000):
        m2 = 2 * m
        # even step of the fraction
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        # odd step
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < eps:
            return h
    raise SoptaError(f"incomplete beta continued fraction did not converge (x={x}, a={a}, b={b})")


def student_t_cdf(t: float, df: float) -> float:
    """CDF of Student's t distribution with ``df > 0`` degrees of freedom.

    For ``t >= 0``: ``F(t) = 1 - I_{df / (df + t^2)}(df / 2, 1 / 2) / 2``; symmetric for ``t < 0``.
    """
    if not df > 0:
        raise SoptaError(f"Student t needs df > 0, got {df}")
    if math.isinf(t):
        return 1.0 if t > 0 else 0.0
    tail = 0.5 * regularized_incomplete_beta(df / (df + t * t), 0.5 * df, 0.5)
    return 1.0 - tail if t >= 0 else tail


def student_t_quantile(p: float, df: float) -> float:
    """The ``p`` quantile of Student's t with ``df`` degrees of freedom (``0 < p < 1``).

    Solved by bisection on :func:`student_t_cdf` to ~1e-12 relative accuracy (e.g.
    ``t_{0.975, 19} = 2.0930``, ``t_{0.975, 1} = 12.706``).
    """
    if not 0.0 < p < 1.0:
        raise SoptaError(f"quantile level must be in (0, 1), got {p}")
    if not df > 0:
        raise SoptaError(f"Student t needs df > 0, got {df}")
    if p == 0.5:
        return 0.0
    if p < 0.5:
        return -student_t_quantile(1.0 - p, df)
    low, high = 0.0, 1.0
    while student_t_cdf(high, df) < p:  # bracket: the tail of t is polynomial, doubling is quick
        low, high = high, 2.0 * high
    for _ in range(200):
        mid = 0.5 * (low + high)
        if student_t_cdf(mid, df) < p:
            low = mid
        else:
            high = mid
        if high - low <= 1e-12 * max(1.0, high):
            break
    return 0.5 * (low + high)


# -- summaries over runs --------------------------------------------------------------------
def summarize(values: ArrayLike) -> Summary:
    """Mean, standard error and Student t 95% interval of per-run values (shape (runs,)).

    ``se = s / sqrt(n)`` with the sample standard deviation ``s`` (ddof 1), and
    ``ci95 = mean -+ t_{0.975, n-1} * se``. With a single run the spread is unknown: ``se``
    and the interval bounds are NaN.
    """
    array = _as_finite(values, "values", ndim=1)
    n = array.size
    mean = float(array.mean())
    if n < 2:
        nan = float("nan")
        return {"mean": mean, "se": nan, "ci95": [nan, nan]}
    se = float(array.std(ddof=1) / math.sqrt(n))
    half = student_t_quantile(0.975, n - 1) * se
    return {"mean": mean, "se": se, "ci95": [mean - half, mean + half]}


def _cluster_matrix(values: FloatArray, clusters: int, what: str) -> FloatArray:
    """``values`` (n,) as (clusters, n / clusters): consecutive runs share a cluster."""
    if isinstance(clusters, bool) or not isinstance(clusters, (int, np.integer)) or clusters < 1:
        raise SoptaError(f"clusters must be a positive integer, got {clusters!r}")
    if values.size % clusters:
        raise SoptaError(
            f"{what}: {values.size} runs do not split into {clusters} clusters of equal size"
        )
    return values.reshape(int(clusters), -1)


def summarize_clusters(values: ArrayLike, clusters: int) -> Summary:
    """Mean, standard error and Student t 95% interval of per-run values whose runs come in
    ``clusters`` equal consecutive groups that are not independent of each other (with
    ``feature_sets: K``, the runs that share one feature set share its features).

    The independent units are the clusters: the interval is :func:`summarize` of the K
    cluster means (K - 1 degrees of freedom), whose mean is the mean of all runs. Treating
    the runs as independent would shrink the interval by up to sqrt(runs per cluster).
    """
    array = _as_finite(values, "values", ndim=1)
    return summarize(_cluster_matrix(array, clusters, "values").mean(axis=1))


def mean_se_curve(scores: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Per-episode mean and standard error over runs of a (runs, episodes) array.

    The standard error is NaN for every episode when there is only one run.
    """
    array = _as_finite(scores, "scores", ndim=2)
    runs = array.shape[0]
    mean = array.mean(axis=0)
    if runs < 2:
        return mean, np.full_like(mean, np.nan)
    return mean, array.std(axis=0, ddof=1) / math.sqrt(runs)


def _trimmed_mean_sorted(sorted_values: FloatArray, axis: int) -> FloatArray:
    """Mean of the middle 50% along ``axis`` of an array already sorted along it."""
    n = sorted_values.shape[axis]
    cut = int(0.25 * n)  # scipy.stats.trim_mean: int(proportiontocut * nobs) cut from each end
    middle = np.take(sorted_values, np.arange(cut, n - cut), axis=axis)
    return np.asarray(middle.mean(axis=axis), dtype=np.float64)


@overload
def iqm(values: ArrayLike, axis: None = None) -> float: ...
@overload
def iqm(values: ArrayLike, axis: int) -> FloatArray: ...
def iqm(values: ArrayLike, axis: int | None = None) -> float | FloatArray:
    """Interquartile mean: the mean of the middle 50% of ``values``.

    With ``n`` values, ``int(0.25 n)`` are cut from each end of the sorted values and the rest
    averaged, exactly ``scipy.stats.trim_mean(values, 0.25, axis)``; ``axis=None`` pools every
    value (rliable's ``aggregate_iqm``). Returns a float for ``axis=None``, else an array.
    """
    array = _as_finite(values, "values")
    if axis is None:
        return float(_trimmed_mean_sorted(np.sort(array, axis=None), axis=0))
    return _trimmed_mean_sorted(np.sort(array, axis=axis), axis=axis)


def iqm_curve(scores: ArrayLike, reps: int = DEFAULT_REPS, seed: int = 0) -> CurveEstimate:
    """Per-episode IQM across runs with a 95% stratified-bootstrap percentile interval.

    ``scores`` has shape (runs, episodes). Each of ``reps`` bootstrap samples draws ``runs``
    run indices with replacement and uses those same runs for every episode (the runs are
    the independent units; episodes of one run are not). The interval is the 2.5 and 97.5
    percentiles of the bootstrap IQMs at each episode.
    """
    array = _as_finite(scores, "scores", ndim=2)
    _check_reps(reps)
    runs, episodes = array.shape
    point = _trimmed_mean_sorted(np.sort(array, axis=0), axis=0)
    rng = np.random.default_rng(seed)
    indices = rng.integers(0, runs, size=(reps, runs))  # drawn at once: chunking does not matter
    boot = np.empty((reps, episodes))
    chunk = max(1, _CHUNK_FLOATS // (runs * episodes))
    for start in range(0, reps, chunk):
        sample = array[indices[start : start + chunk]]  # (chunk, runs, episodes)
        sample.sort(axis=1)
        boot[start : start + chunk] = _trimmed_mean_sorted(sample, axis=1)
    low, high = np.percentile(boot, [2.5, 97.5], axis=0)
    return CurveEstimate(point=point, low=low, high=high)


def _improvement(x: FloatArray, y: FloatArray) -> FloatArray:
    """``P(X > Y) + 0.5 P(X = Y)`` for each row pair of x (k, n) and y (k, m)."""
    greater = (x[:, :, None] > y[:, None, :]).sum(axis=(1, 2))
    equal = (x[:, :, None] == y[:, None, :]).sum(axis=(1, 2))
    return np.asarray((greater + 0.5 * equal) / (x.shape[1] * y.shape[1]), dtype=np.float64)


def probability_of_improvement(
    x: ArrayLike,
    y: ArrayLike,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
    *,
    x_clusters: int | None = None,
    y_clusters: int | None = None,
) -> ImprovementEstimate:
    """Probability that a run of X scores higher than a run of Y, with a 95% bootstrap interval.

    ``p = (1 / (n m)) sum_i sum_j [S(x_i, y_j)]`` with ``S = 1`` if ``x_i > y_j``, ``1/2`` if
    equal, ``0`` otherwise (rliable's definition for one task: the Mann-Whitney U statistic
    over ``n m``). ``x`` (n,) and ``y`` (m,) are per-run scores (e.g. the mean return of each
    run's last episodes). The interval is the 2.5 and 97.5 percentiles of ``p`` over ``reps``
    bootstrap samples that resample the runs of X and of Y independently. With ``x_clusters``
    (``y_clusters``) K, the runs of X come in K equal consecutive clusters that are not
    independent (the runs that share a feature set): the bootstrap resamples whole clusters
    (a cluster bootstrap), so the interval rests on K units, not on the runs.
    """
    xs = _as_finite(x, "x", ndim=1)
    ys = _as_finite(y, "y", ndim=1)
    _check_reps(reps)
    n, m = xs.size, ys.size
    p = float(_improvement(xs[None, :], ys[None, :])[0])
    rng = np.random.default_rng(seed)
    x_idx = _resampled_runs(rng, n, x_clusters, reps, "x")
    y_idx = _resampled_runs(rng, m, y_clusters, reps, "y")
    boot = np.empty(reps)
    chunk = max(1, _CHUNK_FLOATS // (n * m))
    for start in range(0, reps, chunk):
        stop = start + chunk
        boot[start:stop] = _improvement(xs[x_idx[start:stop]], ys[y_idx[start:stop]])
    low, high = np.percentile(boot, [2.5, 97.5])
    return {"p": p, "ci95": [float(low), float(high)]}


def _resampled_runs(
    rng: np.random.Generator, n: int, clusters: int | None, reps: int, what: str
) -> np.ndarray:
    """(reps, n) run indices: runs drawn with replacement, or whole clusters of them."""
    if clusters is None:
        return rng.integers(0, n, size=(reps, n))
    runs = _cluster_matrix(np.arange(n, dtype=np.float64), clusters, what).astype(np.int64)
    chosen = rng.integers(0, runs.shape[0], size=(reps, runs.shape[0]))
    return runs[chosen].reshape(reps, n)


# -- smoothing helpers ----------------------------------------------------------------------
def moving_average(values: ArrayLike, window: int, axis: int = -1) -> FloatArray:
    """Trailing moving average along ``axis``, same length as the input.

    Element ``e`` is the mean of elements ``max(0, e - window + 1) .. e``: the first
    ``window - 1`` elements average what exists so far, so the curve is not shifted.
    ``window = 1`` returns the values unchanged.
    """
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
        raise SoptaError(f"smoothing window must be a positive integer, got {window!r}")
    array = np.moveaxis(_as_finite(values, "values"), axis, -1)
    if window == 1:
        return np.moveaxis(array.copy(), -1, axis)
    cumulative = np.cumsum(array, axis=-1)
    shifted = np.zeros_like(cumulative)
    shifted[..., window:] = cumulative[..., :-window]
    counts = np.minimum(np.arange(1, array.shape[-1] + 1), window)
    return np.moveaxis((cumulative - shifted) / counts, -1, axis)


def bin_episodes(scores: ArrayLike, width: int) -> tuple[FloatArray, FloatArray]:
    """Average consecutive bins of ``width`` episodes of a (runs, episodes) array.

    Returns ``(centers, means)``: the 1-based episode number at the middle of each bin, and
    the (runs, bins) bin means. A last, shorter bin averages the episodes it has.
    """
    array = _as_finite(scores, "scores", ndim=2)
    if isinstance(width, bool) or not isinstance(width, (int, np.integer)) or width < 1:
        raise SoptaError(f"bin width must be a positive integer, got {width!r}")
    episodes = array.shape[1]
    starts = np.arange(0, episodes, width)
    sums = np.add.reduceat(array, starts, axis=1)
    sizes = np.diff(np.append(starts, episodes))
    centers = starts + (sizes + 1) / 2.0
    return centers.astype(np.float64), sums / sizes
