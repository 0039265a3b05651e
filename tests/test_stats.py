"""The statistical building blocks, pinned to values worked out by hand or by scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as scipy_stats

from bonus_her.analysis import stats
from bonus_her.common.errors import UserError


def test_wilson_interval_matches_the_textbook_values() -> None:
    low, high = stats.wilson_interval(np.array([0, 5]), np.array([10, 10]))
    np.testing.assert_allclose(low, [0.0, 0.236593], atol=1e-6)
    np.testing.assert_allclose(high, [0.277533, 0.763407], atol=1e-6)


def test_evaluation_variance_stays_positive_at_zero_and_one_success() -> None:
    variance = stats.evaluation_variance(np.array([0, 9, 3]), np.array([9, 9, 9]))
    np.testing.assert_allclose(variance, [0.05 * 0.95 / 9, 0.05 * 0.95 / 9, 0.35 * 0.65 / 9])


def test_stabilised_scale_has_the_same_binomial_variance_at_any_rate() -> None:
    rng = np.random.default_rng(0)
    n = 400
    for rate in (0.5, 0.97):
        values = stats.stabilised(rng.binomial(n, rate, 200_000), n)
        assert values.var() == pytest.approx(float(stats.stabilised_variance(n)), rel=0.05)
    assert float(stats.stabilised(0, 10)) == pytest.approx(math.asin(math.sqrt(0.375 / 10.75)))


def test_t_interval_over_seeds_with_its_floor_and_minimum() -> None:
    low, high = stats.t_interval(np.array([0.2, 0.4, 0.6]))
    half = scipy_stats.t.ppf(0.975, 2) * 0.2 / math.sqrt(3)
    assert (float(low), float(high)) == pytest.approx((0.4 - half, 0.4 + half))
    floored_low, _ = stats.t_interval(np.array([0.5, 0.5, 0.5]), floor=0.03)
    assert float(floored_low) == pytest.approx(0.5 - scipy_stats.t.ppf(0.975, 2) * math.sqrt(0.01))
    two_low, two_high = stats.t_interval(np.array([0.2, 0.4]))
    assert np.isnan(two_low) and np.isnan(two_high)
    assert stats.MIN_SEEDS_INTERVAL == 3


def test_prediction_interval_is_wider_than_the_mean_interval_and_needs_five_seeds() -> None:
    values = np.array([0.1, 0.3, 0.2, 0.5, 0.4])
    low, high = stats.prediction_interval(values)
    half = scipy_stats.t.ppf(0.975, 4) * values.std(ddof=1) * math.sqrt(1 + 1 / 5)
    assert (float(low), float(high)) == pytest.approx((0.3 - half, 0.3 + half))
    assert np.isnan(stats.prediction_interval(values[:4])[0])


def test_median_interval_uses_the_order_statistics_that_reach_95_percent() -> None:
    # n = 6: [min, max], 1 - 2/64 = 0.969; n = 10: [y(2), y(9)], 1 - 2 * 11/1024 = 0.979; n = 5: none.
    assert [stats.median_rank(n) for n in (5, 6, 8, 10, 13)] == [0, 1, 1, 2, 3]
    for n in (6, 8, 10, 13, 20):
        k = stats.median_rank(n)
        assert 1 - 2 * scipy_stats.binom.cdf(k - 1, n, 0.5) >= 0.95 > 1 - 2 * scipy_stats.binom.cdf(k, n, 0.5)
    values = np.array([[0.9, 0.1, 0.5, 0.7, 0.3, 0.2, 0.8, 0.6, 0.4, 0.0], [0.5, 0.6, 0.1, 0.9, 0.3, 0.2] + [np.nan] * 4])
    low, high = stats.median_interval(values)
    np.testing.assert_allclose(low, [0.1, 0.1])
    np.testing.assert_allclose(high, [0.8, 0.9])
    assert np.isnan(stats.median_interval(np.array([0.1, 0.2, 0.3, 0.4, 0.5]))[0])
    assert stats.MIN_SEEDS_MEDIAN == min(n for n in range(1, 20) if stats.median_rank(n))


def test_paired_test_matches_scipy_drops_missing_seeds_and_respects_floor_and_margin() -> None:
    d = np.array([0.12, 0.05, 0.2, 0.08, np.nan])
    present = d[:4]
    assert float(stats.paired_greater(d)) == pytest.approx(
        scipy_stats.ttest_1samp(present, 0.0, alternative="greater").pvalue)
    assert float(stats.paired_greater(d, margin=-0.05)) == pytest.approx(
        scipy_stats.ttest_1samp(present + 0.05, 0.0, alternative="greater").pvalue)
    assert float(stats.paired_greater(d, floor=1.0)) > float(stats.paired_greater(d))
    assert np.isnan(stats.paired_greater(np.array([0.1, np.nan])))
    together = stats.paired_greater(np.random.default_rng(2).normal(size=(6, 4, 5)))
    assert together.shape == (6, 4)


def test_holm_by_hand_with_tests_not_performed() -> None:
    adjusted = stats.holm(np.array([0.01, 0.04, 0.03, np.nan]))
    np.testing.assert_allclose(adjusted[:3], [0.03, 0.06, 0.06])
    assert np.isnan(adjusted[3])
    np.testing.assert_allclose(stats.holm(np.array([[0.5, 0.001], [0.02, 0.9]])), [[0.5, 0.002], [0.04, 0.9]])


def test_running_mean_counts_the_points_it_has_at_the_start() -> None:
    np.testing.assert_allclose(stats.running_mean(np.array([1.0, 2, 3, 4]), 2), [1, 1.5, 2.5, 3.5])
    with pytest.raises(UserError, match="window 0"):
        stats.running_mean(np.array([1.0]), 0)


def test_a_crossing_that_falls_back_does_not_count() -> None:
    episodes = np.array([100, 200, 300, 400, 500, 600])
    curves = np.array([
        [0.0, 0.9, 0.0, 0.0, 0.6, 0.7],  # one lucky point, then up for good at 500
        [0.8, 0.8, 0.8, 0.8, 0.8, 0.8],  # up from the first point
        [0.9, 0.9, 0.9, 0.9, 0.9, 0.1],  # falls back at the end: never reached
    ])
    time, reached = stats.episodes_to_reach(curves, episodes, np.array([0.5, 0.5, 0.5]), window=1)
    np.testing.assert_array_equal(time, [500, 100, 600])
    np.testing.assert_array_equal(reached, [True, True, False])
    smoothed, reached = stats.episodes_to_reach(curves[2], episodes, 0.5, window=3)
    assert float(smoothed) == 100 and bool(reached)


def test_kaplan_meier_median_counts_censored_runs() -> None:
    times, reached = np.array([10.0, 20, 30, 40]), np.array([True, True, False, True])
    event_times, survival = stats.kaplan_meier(times, reached)
    np.testing.assert_allclose(event_times, [10, 20, 40])
    np.testing.assert_allclose(survival, [0.75, 0.5, 0.0])
    assert stats.km_median(times, reached) == 20
    assert math.isnan(stats.km_median(np.array([10.0, 50, 50, 50]), np.array([True, False, False, False])))


def test_spearman_matches_scipy_with_ties() -> None:
    x = np.array([0.0, 1, 1, 2, 5])
    y = np.array([[0.3, 0.2, 0.5, 0.4, 0.9], [1.0, 1.0, 1.0, 1.0, 1.0]])
    assert float(stats.spearman(x, y)[0]) == pytest.approx(scipy_stats.spearmanr(x, y[0]).statistic)
    assert np.isnan(stats.spearman(x, y)[1])
