"""sopta._analysis.stats against table values and hand-computed examples."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sopta
from sopta._analysis.stats import (
    bin_episodes,
    iqm,
    iqm_curve,
    mean_se_curve,
    moving_average,
    probability_of_improvement,
    regularized_incomplete_beta,
    student_t_cdf,
    student_t_quantile,
    summarize,
    summarize_clusters,
)


# -- Student t --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("p", "df", "table"),
    [
        # two-sided 95% and 99% critical values and one-sided 95% (standard t tables, 3 decimals)
        (0.975, 1, 12.706),
        (0.975, 2, 4.303),
        (0.975, 5, 2.571),
        (0.975, 9, 2.262),
        (0.975, 19, 2.093),
        (0.975, 30, 2.042),
        (0.975, 120, 1.980),
        (0.995, 5, 4.032),
        (0.995, 19, 2.861),
        (0.95, 10, 1.812),
        (0.95, 19, 1.729),
    ],
)
def test_t_quantile_matches_tables(p: float, df: int, table: float) -> None:
    assert round(student_t_quantile(p, df), 3) == table


def test_t_quantile_matches_closed_forms() -> None:
    # df = 1 is the Cauchy distribution: t_p = tan(pi (p - 1/2))
    for p in (0.6, 0.9, 0.975, 0.999):
        assert student_t_quantile(p, 1) == pytest.approx(math.tan(math.pi * (p - 0.5)), rel=1e-9)
    # df = 2: t_p = (2p - 1) / sqrt(2 p (1 - p))
    for p in (0.55, 0.8, 0.975, 0.9999):
        exact = (2 * p - 1) / math.sqrt(2 * p * (1 - p))
        assert student_t_quantile(p, 2) == pytest.approx(exact, rel=1e-9)
    # symmetry, the median, and the normal limit z_0.975 = 1.959964
    assert student_t_quantile(0.025, 7) == pytest.approx(-student_t_quantile(0.975, 7))
    assert student_t_quantile(0.5, 3) == 0.0
    assert student_t_quantile(0.975, 1e7) == pytest.approx(1.959964, abs=1e-6)


def test_t_cdf_and_incomplete_beta_known_values() -> None:
    assert student_t_cdf(0.0, 4) == 0.5
    assert student_t_cdf(1.0, 1) == pytest.approx(0.75)  # Cauchy: 1/2 + atan(1)/pi
    assert student_t_cdf(-1.0, 1) == pytest.approx(0.25)
    # I_x(1, 1) = x, I_x(a, 1) = x^a, I_x(1, b) = 1 - (1 - x)^b, I_{1/2}(a, a) = 1/2
    assert regularized_incomplete_beta(0.3, 1.0, 1.0) == pytest.approx(0.3)
    assert regularized_incomplete_beta(0.3, 2.5, 1.0) == pytest.approx(0.3**2.5)
    assert regularized_incomplete_beta(0.3, 1.0, 3.0) == pytest.approx(1 - 0.7**3)
    assert regularized_incomplete_beta(0.5, 7.3, 7.3) == pytest.approx(0.5)
    assert regularized_incomplete_beta(0.0, 2.0, 3.0) == 0.0
    assert regularized_incomplete_beta(1.0, 2.0, 3.0) == 1.0


def test_t_functions_refuse_bad_arguments() -> None:
    with pytest.raises(sopta.SoptaError, match=r"in \(0, 1\)"):
        student_t_quantile(1.0, 5)
    with pytest.raises(sopta.SoptaError, match="df > 0"):
        student_t_quantile(0.9, 0)
    with pytest.raises(sopta.SoptaError, match="0 <= x <= 1"):
        regularized_incomplete_beta(1.5, 1.0, 1.0)


# -- summarize --------------------------------------------------------------------------------
def test_summarize_hand_computed() -> None:
    # values 1..4: mean 2.5, s = sqrt(5/3), se = s / 2 = 0.645497; t_{0.975,3} = 3.182446
    summary = summarize([4.0, 1.0, 3.0, 2.0])
    assert summary["mean"] == 2.5
    assert summary["se"] == pytest.approx(math.sqrt(5 / 3) / 2)
    half = 3.182446 * 0.645497
    assert summary["ci95"] == pytest.approx([2.5 - half, 2.5 + half], abs=1e-5)


def test_summarize_twenty_runs_uses_t_19() -> None:
    values = np.arange(20.0)  # mean 9.5, s = sqrt(35), se = sqrt(35 / 20)
    summary = summarize(values)
    se = math.sqrt(35.0 / 20.0)
    assert summary["se"] == pytest.approx(se)
    lo, hi = summary["ci95"]
    assert (hi - lo) / 2 == pytest.approx(2.093024 * se, rel=1e-6)


def test_summarize_one_run_has_no_spread() -> None:
    summary = summarize([7.0])
    assert summary["mean"] == 7.0
    assert math.isnan(summary["se"]) and all(math.isnan(v) for v in summary["ci95"])


@pytest.mark.parametrize(
    ("values", "message"),
    [([], "empty"), ([1.0, float("nan")], "NaN"), ([[1.0, 2.0]], "shape"), (["a"], "numbers")],
)
def test_summarize_refuses_bad_input(values: object, message: str) -> None:
    with pytest.raises(sopta.SoptaError, match=message):
        summarize(values)  # type: ignore[arg-type]


def test_mean_se_curve() -> None:
    scores = np.array([[0.0, 10.0], [2.0, 10.0], [4.0, 10.0]])
    mean, se = mean_se_curve(scores)
    np.testing.assert_allclose(mean, [2.0, 10.0])
    np.testing.assert_allclose(se, [2.0 / math.sqrt(3), 0.0])
    _, se_one = mean_se_curve(scores[:1])
    assert np.isnan(se_one).all()


# -- IQM --------------------------------------------------------------------------------------
def test_iqm_hand_computed() -> None:
    # 8 values: cut int(0.25 * 8) = 2 from each end -> mean(3, 4, 5, 6) = 4.5
    assert iqm([8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0]) == 4.5
    # outliers do not move it
    assert iqm([-1000.0, 3.0, 4.0, 5.0, 6.0, 1000.0, 2.0, 7.0]) == 4.5
    # 5 values: cut 1 -> mean(2, 3, 10) = 5
    assert iqm([1.0, 2.0, 3.0, 10.0, 100.0]) == 5.0
    # fewer than 4 values: int(0.25 n) = 0, nothing is cut (scipy.stats.trim_mean)
    assert iqm([1.0, 2.0, 9.0]) == 4.0
    # 20 runs: the middle 10 (indices 5..14 once sorted)
    assert iqm(np.arange(20.0)) == pytest.approx(np.arange(5.0, 15.0).mean())
    np.testing.assert_allclose(iqm(np.array([[1.0, 5.0], [2.0, 6.0], [3.0, 7.0]]), axis=0), [2, 6])


def test_iqm_matches_scipy_when_available() -> None:
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(3)
    for n in range(1, 30):
        values = rng.normal(size=n)
        assert iqm(values) == pytest.approx(stats.trim_mean(values, 0.25))


def reference_iqm_curve_bounds(scores: np.ndarray, reps: int, seed: int) -> np.ndarray:
    """Loop version of the stratified bootstrap, drawing the same indices as iqm_curve."""
    runs, episodes = scores.shape
    indices = np.random.default_rng(seed).integers(0, runs, size=(reps, runs))
    boot = np.array(
        [[iqm(scores[rows, episode]) for episode in range(episodes)] for rows in indices]
    )
    return np.percentile(boot, [2.5, 97.5], axis=0)


def test_iqm_curve_matches_a_loop_reference() -> None:
    rng = np.random.default_rng(0)
    scores = rng.normal(size=(9, 6))
    estimate = iqm_curve(scores, reps=300, seed=5)
    np.testing.assert_allclose(estimate.point, [iqm(scores[:, e]) for e in range(6)])
    low, high = reference_iqm_curve_bounds(scores, 300, 5)
    np.testing.assert_allclose(estimate.low, low)
    np.testing.assert_allclose(estimate.high, high)
    assert np.all(estimate.low <= estimate.point) and np.all(estimate.point <= estimate.high)


def test_iqm_curve_is_deterministic_and_collapses_without_spread() -> None:
    rng = np.random.default_rng(1)
    scores = rng.normal(size=(20, 40))
    a, b = iqm_curve(scores, reps=200, seed=9), iqm_curve(scores, reps=200, seed=9)
    np.testing.assert_array_equal(a.low, b.low)
    assert not np.array_equal(a.low, iqm_curve(scores, reps=200, seed=10).low)
    same = np.tile(np.linspace(0.0, 1.0, 5), (6, 1))  # every run identical
    flat = iqm_curve(same, reps=50, seed=0)
    np.testing.assert_allclose(flat.low, flat.point)
    np.testing.assert_allclose(flat.high, flat.point)


def test_iqm_curve_refuses_bad_input() -> None:
    with pytest.raises(sopta.SoptaError, match=r"\(runs, episodes\)"):
        iqm_curve(np.zeros(5))
    with pytest.raises(sopta.SoptaError, match="empty"):
        iqm_curve(np.zeros((0, 5)))
    with pytest.raises(sopta.SoptaError, match="reps"):
        iqm_curve(np.zeros((3, 5)), reps=0)


# -- probability of improvement ---------------------------------------------------------------
def test_probability_of_improvement_hand_computed() -> None:
    # pairs (x, y): 3>1, 3=3 (half), 4>1, 4>3 -> (3 + 0.5) / 4
    result = probability_of_improvement([3.0, 4.0], [1.0, 3.0], reps=100)
    assert result["p"] == 0.875
    assert 0.0 <= result["ci95"][0] <= result["ci95"][1] <= 1.0
    assert probability_of_improvement([5.0, 6.0], [1.0, 2.0, 3.0])["p"] == 1.0
    assert probability_of_improvement([1.0], [2.0])["p"] == 0.0
    same = probability_of_improvement([1.0, 2.0, 3.0], [1.0, 2.0, 3.0])
    assert same["p"] == 0.5


def test_probability_of_improvement_matches_mann_whitney_when_available() -> None:
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(4)
    x, y = rng.integers(0, 6, size=20).astype(float), rng.integers(0, 5, size=15).astype(float)
    u = stats.mannwhitneyu(x, y, alternative="greater").statistic
    assert probability_of_improvement(x, y)["p"] == pytest.approx(u / (20 * 15))


def test_probability_of_improvement_interval_matches_a_loop_reference() -> None:
    rng = np.random.default_rng(2)
    x, y = rng.normal(0.5, 1.0, size=7), rng.normal(0.0, 1.0, size=5)
    reps, seed = 250, 3
    result = probability_of_improvement(x, y, reps=reps, seed=seed)
    draws = np.random.default_rng(seed)
    x_idx = draws.integers(0, 7, size=(reps, 7))
    y_idx = draws.integers(0, 5, size=(reps, 5))
    boot = [
        probability_of_improvement(x[xi], y[yi], reps=1)["p"]
        for xi, yi in zip(x_idx, y_idx, strict=True)
    ]
    assert result["ci95"] == pytest.approx(list(np.percentile(boot, [2.5, 97.5])))


def test_probability_of_improvement_refuses_bad_input() -> None:
    with pytest.raises(sopta.SoptaError, match="x is empty"):
        probability_of_improvement([], [1.0])
    with pytest.raises(sopta.SoptaError, match="y must have shape"):
        probability_of_improvement([1.0], [[1.0]])


# -- smoothing ---------------------------------------------------------------------------------
def test_moving_average_is_trailing_and_keeps_length() -> None:
    np.testing.assert_allclose(
        moving_average([0.0, 1.0, 2.0, 3.0, 4.0, 5.0], 3), [0.0, 0.5, 1.0, 2.0, 3.0, 4.0]
    )
    rows = np.array([[0.0, 2.0, 4.0], [1.0, 1.0, 1.0]])
    np.testing.assert_allclose(moving_average(rows, 2, axis=1), [[0.0, 1.0, 3.0], [1.0, 1.0, 1.0]])
    np.testing.assert_allclose(moving_average(rows, 2, axis=0), [[0.0, 2.0, 4.0], [0.5, 1.5, 2.5]])
    np.testing.assert_array_equal(moving_average(rows, 1), rows)
    with pytest.raises(sopta.SoptaError, match="window"):
        moving_average(rows, 0)


def test_bin_episodes() -> None:
    scores = np.arange(7.0)[None, :]  # episodes 1..7 -> bins [1-3], [4-6], [7]
    centers, means = bin_episodes(scores, 3)
    np.testing.assert_allclose(centers, [2.0, 5.0, 7.0])
    np.testing.assert_allclose(means, [[1.0, 4.0, 6.0]])
    with pytest.raises(sopta.SoptaError, match="bin width"):
        bin_episodes(scores, 0)


# -- cross-checks against scipy and rliable (dev dependencies), on the same data -------------
@pytest.fixture
def scipy_stats() -> object:
    return pytest.importorskip("scipy.stats")


@pytest.mark.parametrize("df", [1, 2, 3, 4, 5, 7, 9, 14, 19, 29, 49, 99, 250])
def test_student_t_matches_scipy(df: int, scipy_stats: object) -> None:
    for p in (0.6, 0.9, 0.95, 0.975, 0.995, 0.9995, 0.025):
        assert student_t_quantile(p, df) == pytest.approx(scipy_stats.t.ppf(p, df), rel=1e-9)
    for t in (-30.0, -2.5, -0.3, 0.0, 0.7, 2.09, 12.7, 400.0):
        assert student_t_cdf(t, df) == pytest.approx(scipy_stats.t.cdf(t, df), rel=1e-9, abs=1e-14)


def test_incomplete_beta_matches_scipy() -> None:
    scipy_special = pytest.importorskip("scipy.special")
    rng = np.random.default_rng(3)
    cases = zip(rng.uniform(0.1, 60, 200), rng.uniform(0.1, 60, 200), rng.random(200), strict=True)
    for a, b, x in cases:
        assert regularized_incomplete_beta(x, a, b) == pytest.approx(
            scipy_special.betainc(a, b, x), rel=1e-9, abs=1e-13
        )


def test_summarize_matches_scipy_t_interval(scipy_stats: object) -> None:
    values = np.random.default_rng(4).normal(3.0, 2.0, size=13)
    low, high = scipy_stats.t.interval(
        0.95, len(values) - 1, loc=values.mean(), scale=scipy_stats.sem(values)
    )
    summary = summarize(values)
    assert summary["se"] == pytest.approx(scipy_stats.sem(values), rel=1e-12)
    assert summary["ci95"] == pytest.approx([low, high], rel=1e-9)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 7, 8, 10, 20, 33])
def test_iqm_matches_scipy_trim_mean_and_rliable(n: int, scipy_stats: object) -> None:
    rliable_metrics = pytest.importorskip("rliable.metrics")
    values = np.random.default_rng(n).normal(size=(n, 3))
    assert iqm(values) == pytest.approx(scipy_stats.trim_mean(values, 0.25, axis=None))
    assert iqm(values) == pytest.approx(rliable_metrics.aggregate_iqm(values))
    np.testing.assert_allclose(iqm(values, axis=0), scipy_stats.trim_mean(values, 0.25, axis=0))


@pytest.mark.parametrize(("n", "m"), [(1, 1), (3, 5), (10, 10), (20, 7)])
def test_probability_of_improvement_matches_rliable_and_mann_whitney(
    n: int, m: int, scipy_stats: object
) -> None:
    rliable_metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(n * 100 + m)
    x = np.round(rng.normal(0.3, 1.0, size=n), 1)  # rounded: ties count one half
    y = np.round(rng.normal(0.0, 1.0, size=m), 1)
    p = probability_of_improvement(x, y, reps=10)["p"]
    assert p == pytest.approx(rliable_metrics.probability_of_improvement(x[:, None], y[:, None]))
    u = scipy_stats.mannwhitneyu(x, y, alternative="two-sided").statistic
    assert p == pytest.approx(u / (n * m))


def _rliable_interval(data: dict, func: object, reps: int) -> tuple[object, object]:
    library = pytest.importorskip("rliable.library")
    with pytest.warns(FutureWarning):  # arch's notice about RandomState, not ours
        return library.get_interval_estimates(
            data, func, reps=reps, random_state=np.random.RandomState(0)
        )


def test_bootstrap_intervals_agree_with_rliable() -> None:
    """Both are percentile bootstraps over runs (rliable: StratifiedBootstrap and
    StratifiedIndependentBootstrap from arch; sopta: numpy). Their random draws differ, so the
    bounds agree within Monte Carlo error: here 3000 resamples each, tolerances of a quarter
    of the spread of the runs."""
    rliable_metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(5)
    scores = rng.normal(size=(12, 6)) + np.linspace(0.0, 2.0, 6)
    curve = iqm_curve(scores, reps=3000, seed=1)

    def per_episode_iqm(runs: np.ndarray) -> np.ndarray:
        return np.array([rliable_metrics.aggregate_iqm(runs[..., e]) for e in range(6)])

    points, intervals = _rliable_interval({"c": scores[:, None, :]}, per_episode_iqm, 3000)
    np.testing.assert_allclose(curve.point, points["c"], rtol=1e-12)
    np.testing.assert_allclose(curve.low, intervals["c"][0], atol=0.25)
    np.testing.assert_allclose(curve.high, intervals["c"][1], atol=0.25)
    assert np.all(curve.low <= curve.point) and np.all(curve.point <= curve.high)

    x, y = rng.normal(0.4, 1.0, size=12), rng.normal(0.0, 1.0, size=10)
    ours = probability_of_improvement(x, y, reps=3000, seed=1)
    points, intervals = _rliable_interval(
        {"xy": (x[:, None], y[:, None])}, rliable_metrics.probability_of_improvement, 3000
    )
    assert ours["p"] == pytest.approx(float(points["xy"]))
    assert ours["ci95"] == pytest.approx(np.ravel(intervals["xy"]).tolist(), abs=0.04)


# -- runs that are not independent: clusters (feature_sets: K) ------------------------------
def test_summarize_clusters_is_the_t_interval_over_the_cluster_means() -> None:
    """20 runs over 5 feature sets rest on 5 units: the interval is t_{0.975, 4} over the 5
    set means, wider than the t_{0.975, 19} interval that treats the 20 runs as independent."""
    rng = np.random.default_rng(0)
    set_effect = np.repeat(rng.normal(0.0, 10.0, 5), 4)
    runs = set_effect + rng.normal(0.0, 1.0, 20)
    pooled = summarize_clusters(runs, 5)
    means = runs.reshape(5, 4).mean(axis=1)
    assert pooled["mean"] == pytest.approx(runs.mean())
    assert pooled["se"] == pytest.approx(means.std(ddof=1) / math.sqrt(5))
    half = 2.7764451051977987 * pooled["se"]  # t_{0.975, 4}
    assert pooled["ci95"] == pytest.approx([means.mean() - half, means.mean() + half])
    naive = summarize(runs)
    assert pooled["ci95"][1] - pooled["ci95"][0] > 1.5 * (naive["ci95"][1] - naive["ci95"][0])


def test_summarize_clusters_refuses_unequal_clusters() -> None:
    with pytest.raises(sopta.SoptaError, match="do not split into 3 clusters"):
        summarize_clusters(np.arange(4.0), 3)
    with pytest.raises(sopta.SoptaError, match="positive integer"):
        summarize_clusters(np.arange(4.0), 0)


def test_the_cluster_bootstrap_resamples_whole_clusters() -> None:
    """x: three feature sets of two identical runs each, [0, 0], [4, 4] and [10, 10]. The
    cluster bootstrap takes each drawn set with both its runs, so it is the run bootstrap of
    the three set values [0, 4, 10] (the same draws), not the run bootstrap of the six runs,
    whose interval is narrower."""
    x, y = np.array([0.0, 0.0, 4.0, 4.0, 10.0, 10.0]), np.array([3.0, 5.0, 6.0, 7.0])
    clustered = probability_of_improvement(x, y, reps=400, seed=1, x_clusters=3)
    collapsed = probability_of_improvement(np.array([0.0, 4.0, 10.0]), y, reps=400, seed=1)
    plain = probability_of_improvement(x, y, reps=400, seed=1)
    assert clustered == collapsed
    assert clustered["p"] == plain["p"]
    assert clustered["ci95"][1] - clustered["ci95"][0] > plain["ci95"][1] - plain["ci95"][0]
    # the same seed, the same interval
    assert probability_of_improvement(x, y, reps=400, seed=1, x_clusters=3) == clustered
    with pytest.raises(sopta.SoptaError, match="do not split"):
        probability_of_improvement(x, y, x_clusters=4)
