"""The statistical building blocks, pinned to values worked out by hand or by scipy."""

from __future__ import annotations

import itertools
import math
import warnings
from fractions import Fraction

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
    # The exact variance over the binomial's pmf, not a sample: Anscombe's 1/(4n + 2) is
    # right to 2e-4 here, while 1/(4n + 3) or 1/(4n - 2) would be 0.25% or 1% off.
    n = 100
    k = np.arange(n + 1)
    for rate in (0.3, 0.5, 0.8):
        weights = scipy_stats.binom.pmf(k, n, rate)
        values = stats.stabilised(k, np.full(n + 1, n))
        mean = np.sum(weights * values)
        variance = np.sum(weights * (values - mean) ** 2)
        assert variance == pytest.approx(float(stats.stabilised_variance(n)), rel=5e-4)
    assert float(stats.stabilised(0, 10)) == pytest.approx(math.asin(math.sqrt(0.375 / 10.75)))


def test_seed_mean_and_sd_take_each_row_over_its_own_seeds() -> None:
    # Rows of 3, 2, 1 and 0 seeds (NaN: a missing seed): one seed has a mean but no spread,
    # and neither a lone seed nor an empty row may warn.
    values = np.array([[0.2, 0.4, np.nan, 0.9], [0.1, np.nan, 0.5, np.nan], [0.3, np.nan, np.nan, np.nan],
                       [np.nan] * 4])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mean, sd = stats.seed_mean(values), stats.seed_sd(values)
    np.testing.assert_allclose(mean, [0.5, 0.3, 0.3, np.nan])
    np.testing.assert_allclose(sd, [np.std([0.2, 0.4, 0.9], ddof=1), np.std([0.1, 0.5], ddof=1), np.nan, np.nan])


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


def _brute_force_p(d: list[str], margin: str = "0") -> Fraction:
    """The one-sided sign-flip p-value from its definition, in exact rational arithmetic: the
    share of the 2^n sign patterns of the present seeds' d - margin whose sum reaches the
    observed sum (a tie counts). A seed given as "nan" is missing and not in the patterns."""
    centred = [Fraction(value) - Fraction(margin) for value in d if value != "nan"]
    observed = sum(centred)
    patterns = list(itertools.product((1, -1), repeat=len(centred)))
    reached = sum(1 for signs in patterns if sum(s * c for s, c in zip(signs, centred)) >= observed)
    return Fraction(reached, len(patterns))


@pytest.mark.parametrize(("d", "margin"), [
    (["0.12", "0.05", "-0.2", "0.08", "0.31", "-0.04"], "0"),
    (["0.12", "0.05", "-0.2", "0.08", "0.31", "-0.04"], "0.05"),
    (["0.12", "0.05", "-0.2", "0.08", "0.31", "-0.04"], "-0.05"),
    # Exact ties among the pattern sums that floats only nearly reproduce: 0.1 + 0.2 - 0.3 is
    # 5.6e-17 in binary, and the pattern that flips every sign must count as reaching it.
    (["0.1", "0.2", "-0.3", "0.4", "-0.4"], "0"),
    (["0.3", "0.3", "0.3", "-0.1"], "0.1"),
    # A missing seed drops out: the p-value is that of the other seeds alone.
    (["0.12", "nan", "0.2", "-0.08", "0.15"], "0"),
], ids=["plain", "margin above", "margin below", "float ties", "ties at the margin", "missing seed"])
def test_sign_flip_p_value_is_the_exact_enumeration_over_all_sign_patterns(d: list[str], margin: str) -> None:
    found = stats.sign_flip_greater(np.array([float(v) for v in d]), margin=float(margin))
    assert float(found) == pytest.approx(float(_brute_force_p(d, margin)), abs=1e-15)


def test_sign_flip_enumerates_while_the_patterns_fit_and_samples_beyond() -> None:
    """2^n patterns are enumerated while 2^n <= n_flips + 1: a p-value with denominator 2^n.
    Beyond, n_flips random patterns: (1 + #reaching) / (1 + n_flips), never 0."""
    d = np.array([0.3, -0.1, 0.25, 0.05, -0.2, 0.15, 0.4, -0.05, 0.1, 0.2])  # 10 seeds, 1024 patterns
    exact = float(_brute_force_p([repr(float(v)) for v in d]))
    assert float(stats.sign_flip_greater(d, n_flips=1023)) == pytest.approx(exact, abs=1e-15)
    sampled = float(stats.sign_flip_greater(d, n_flips=1022, seed=5))
    count = sampled * 1023 - 1
    assert count == pytest.approx(round(count), abs=1e-9) and 0 <= round(count) <= 1022
    # Monte Carlo error of 1022 patterns at p near 0.1: sd 0.01.
    assert sampled == pytest.approx(exact, abs=0.04)
    # 20 seeds all above 0: only the all-plus pattern reaches the sum, and 500 random ones
    # almost surely miss it (chance 500 / 2^20): 1 / 501. All below 0: every pattern
    # reaches it, (1 + 500) / 501.
    assert float(stats.sign_flip_greater(np.full(20, 0.1), n_flips=500, seed=3)) == pytest.approx(1 / 501)
    assert float(stats.sign_flip_greater(np.full(20, -0.1), n_flips=500, seed=3)) == 1.0


def test_sign_flip_random_patterns_follow_the_seed_and_serve_every_study_alike() -> None:
    d = np.random.default_rng(2).normal(0.1, 0.3, size=(3, 16))
    first = stats.sign_flip_greater(d, n_flips=300, seed=1)
    assert first.shape == (3,)
    np.testing.assert_array_equal(first, stats.sign_flip_greater(d, n_flips=300, seed=1))
    assert not np.array_equal(first, stats.sign_flip_greater(d, n_flips=300, seed=2))
    for row in range(3):
        assert float(stats.sign_flip_greater(d[row], n_flips=300, seed=1)) == first[row]


def test_sign_flip_over_leading_axes_is_each_rows_own_p_value() -> None:
    d = np.random.default_rng(2).normal(size=(6, 4, 5))
    together = stats.sign_flip_greater(d, margin=0.1)
    assert together.shape == (6, 4)
    for index in np.ndindex(6, 4):
        assert float(together[index]) == pytest.approx(float(_brute_force_p([repr(float(v)) for v in d[index]], "0.1")),
                                                       abs=1e-15)


def test_sign_flip_smallest_p_value_is_two_to_the_minus_seed_count() -> None:
    """One seed reaches 1/2; 8 seeds, 1/256 = 0.0039: the least that reaches 0.005."""
    for seeds in (1, 3, 8):
        assert float(stats.sign_flip_greater(np.full(seeds, 0.2))) == 2.0**-seeds
    assert [stats.sign_flip_min_seeds(level) for level in (0.5, 0.4, 0.25, 0.005, 1 / 256, 0.0039)] == [
        1, 2, 2, 8, 8, 9]
    for level in (0.3, 0.05, 0.005, 0.001, 1e-4):
        n = stats.sign_flip_min_seeds(level)
        assert 2.0**-n <= level < 2.0 ** -(n - 1)


def test_sign_flip_without_any_seed_gives_no_p_value() -> None:
    p = stats.sign_flip_greater(np.array([[np.nan, np.nan, np.nan], [np.nan, 0.3, np.nan]]))
    assert np.isnan(p[0]) and p[1] == 0.5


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


def test_spearman_takes_each_row_on_its_own() -> None:
    # A row with a missing value has no rho, and the rows beside it keep theirs (claim 1
    # ranks every seed's cells at once). Two distinct points correlate perfectly.
    x = np.array([0.0, 1, 1, 2, 5])
    y = np.array([[0.3, 0.2, 0.5, 0.4, 0.9], [0.3, np.nan, 0.5, 0.4, 0.9], [0.9, 0.7, 0.7, 0.2, 0.1]])
    rho = stats.spearman(x, y)
    np.testing.assert_allclose(rho[[0, 2]], [scipy_stats.spearmanr(x, row).statistic for row in y[[0, 2]]])
    assert np.isnan(rho[1])
    assert float(stats.spearman(np.array([0.0, 1]), np.array([[0.3, 0.1]]))[0]) == pytest.approx(-1.0)


def _holm_by_definition(p: list[float]) -> list[float]:
    """Holm from its definition: the i-th smallest of m p-values gets the running maximum of
    min(1, (m - j + 1) p_(j)) over j <= i; NaN entries are not in the family."""
    performed = [(value, i) for i, value in enumerate(p) if not math.isnan(value)]
    m, adjusted, running = len(performed), [math.nan] * len(p), 0.0
    for j, (value, i) in enumerate(sorted(performed)):
        running = max(running, min(1.0, (m - j) * value))
        adjusted[i] = running
    return adjusted


def test_holm_adjusts_each_row_over_its_own_family() -> None:
    # Rows of different family sizes, one whose scaled p-values pass 1 and one whose step-down
    # maximum changes an entry (0.04 becomes 0.06): what a leading axis of studies holds.
    rows = [[0.01, 0.04, 0.03], [0.6, math.nan, 0.7]]
    adjusted = stats.holm(np.array(rows))
    np.testing.assert_allclose(adjusted, [_holm_by_definition(row) for row in rows])
    np.testing.assert_allclose(adjusted, [[0.03, 0.06, 0.06], [1.0, math.nan, 1.0]])


def test_median_interval_takes_each_rows_own_seed_count_and_the_confidence_asked() -> None:
    first = [0.9, 0.1, 0.5, 0.7, 0.3, 0.2, 0.8, 0.6, 0.4, 0.0]
    values = np.array([[0.5, 0.6, 0.1, 0.9, 0.3] + [np.nan] * 5, first])  # 5 seeds, then 10
    ordered = sorted(first)
    low, high = stats.median_interval(values)
    assert np.isnan(low[0]) and np.isnan(high[0])
    assert (low[1], high[1]) == (ordered[1], ordered[8])  # k = 2 at 95% (see above)

    def widest_first_rank(n: int, confidence: float) -> int:
        # The largest k with 1 - 2 P(B(n, 1/2) <= k - 1) >= confidence, by a search.
        return max(k for k in range(1, n // 2 + 1) if 1 - 2 * scipy_stats.binom.cdf(k - 1, n, 0.5) >= confidence)

    k = widest_first_rank(10, 0.99)
    assert k == 1  # [y(2), y(9)] covers with 1 - 22/1024 = 0.979 only
    low, high = stats.median_interval(values, confidence=0.99)
    assert (low[1], high[1]) == (ordered[k - 1], ordered[10 - k])


def test_a_curve_exactly_at_the_threshold_reaches_it() -> None:
    time, reached = stats.episodes_to_reach(np.array([0.0, 0.5, 0.5]), np.array([10, 20, 30]), 0.5, window=1)
    assert float(time) == 20 and bool(reached)


def test_kaplan_meier_by_hand_with_ties_censoring_and_flags_read_as_numbers() -> None:
    # A run censored at an event time is still at risk then. At 10: 8 at risk, 1 event; at
    # 20: 7 at risk, 2 events (the third run at 20 is censored there); at 40: 3 at risk (two at 40,
    # one at 50), 1 event; at 50: 1 at risk, 1 event. The flags come as 0/1 floats, as a
    # table column holds them.
    times = np.array([10.0, 20, 20, 20, 30, 40, 40, 50])
    reached = np.array([1.0, 1, 1, 0, 0, 1, 0, 1])
    event_times, survival = stats.kaplan_meier(times, reached)
    np.testing.assert_allclose(event_times, [10, 20, 40, 50])
    np.testing.assert_allclose(survival, [7 / 8, 7 / 8 * 5 / 7, 7 / 8 * 5 / 7 * 2 / 3, 0.0])
    assert stats.km_median(times, reached) == 40  # 5/8 > 1/2 >= 5/12


def test_degenerate_inputs_give_their_limits_without_warnings() -> None:
    # No test episodes: no interval. Identical differences: the all-plus pattern alone reaches
    # their sum (p = 1/8), and differences of 0 are reached by every pattern (p = 1). No seed
    # at all: no prediction interval. All runs tied (every cell's area 0): no rho. Silently: a
    # pipeline log is no place for them.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        low, high = stats.wilson_interval(np.array([0.0, 3]), np.array([0.0, 10]))
        p = stats.sign_flip_greater(np.array([[0.5, 0.5, 0.5], [0.0, 0.0, 0.0]]))
        predicted = stats.prediction_interval(np.array([[np.nan] * 5, [0.1, 0.3, 0.2, 0.5, 0.4]]))
        rho = stats.spearman(np.array([0.0, 1, 2]), np.array([[0.0, 0.0, 0.0], [0.1, 0.3, 0.2]]))
    assert np.isnan(low[0]) and np.isnan(high[0]) and np.isfinite(low[1])
    assert p[0] == 0.125 and p[1] == 1.0
    assert np.isnan(predicted[0][0]) and np.isfinite(predicted[0][1])
    assert np.isnan(rho[0]) and rho[1] == pytest.approx(0.5)  # d = (0, 1, 1): 1 - 6 * 2 / 24
