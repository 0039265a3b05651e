"""The claim tests' arithmetic, against values computed here from their definitions: the
contrasts, the pressure, each seed's trend and spread contrast, the sign-flip p-values (by
brute force over every sign pattern), the spread estimate of claim 3, the Bonferroni side
of "better and faster" and claim 4's complement, what each test counts (runs, seeds),
which cells and seeds each takes, and that many studies at once give what each gives alone.
Two small simulations check the level of claims 1 and 3 where the tests they replaced
lost it.

tests/test_claims.py checks the verdicts on made-up studies; this file pins the numbers
behind them."""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import numpy as np
import pytest
from scipy import stats as scipy_stats
from scipy.special import expit, logit

from bonus_her.analysis import claim_tests
from bonus_her.analysis.claim_data import StudyArrays
from bonus_her.study.cells import Cell

TRIALS = 1000
# The study preset's cells: the reference, a negative series of two, a positive cell.
STUDY_CELLS = ("100:0:REF", "50:-10:NG", "0:-10:NG", "50:+1:B")
FLIPS = claim_tests.Flips()


def _arrays(success: np.ndarray, cells=STUDY_CELLS, time: np.ndarray | None = None,
            trials: np.ndarray | int = TRIALS, auc: np.ndarray | None = None) -> StudyArrays:
    """Arrays (..., cells, seeds) from success rates; the area is the success rate unless
    given, the time to half the reference 2000 episodes unless given."""
    success = np.asarray(success, float)
    trials = np.broadcast_to(np.asarray(trials, float), success.shape)
    successes = np.round(success * trials)
    return StudyArrays(cells=tuple(Cell.parse(label) for label in cells), successes=successes,
                       trials=np.array(trials), auc=successes / trials if auc is None else np.asarray(auc, float),
                       time=np.full(success.shape, 2000.0) if time is None else np.asarray(time, float))


def _study(seeds: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Success and time of a study of STUDY_CELLS whose numbers differ per cell and seed."""
    rng = np.random.default_rng(seed)
    success = np.clip(np.array([[0.40], [0.62], [0.58], [0.25]]) + rng.normal(0, 0.05, (4, seeds)), 0.01, 0.99)
    time = np.array([[3000.0], [2000.0], [2200.0], [4000.0]]) * np.exp(rng.normal(0, 0.2, (4, seeds)))
    return success, time


def _flip_p(d, margin: float = 0.0) -> float:
    """A one-sided sign-flip p-value by brute force, in exact rational arithmetic on the given
    floats: the share of all 2^n sign patterns of the present seeds' d - margin whose sum
    reaches the observed sum. A missing seed (NaN) is left out."""
    centred = [Fraction(float(value)) - Fraction(margin) for value in np.ravel(d) if not math.isnan(value)]
    observed = sum(centred)
    patterns = list(itertools.product((1, -1), repeat=len(centred)))
    return sum(1 for signs in patterns if sum(s * c for s, c in zip(signs, centred)) >= observed) / len(patterns)


def _binomial_bound(studies: int, level: float) -> float:
    """The most rejections out of `studies` a test of this level gives with chance 0.999."""
    return scipy_stats.binom.ppf(0.999, studies, level) / studies


# ---- contrasts and pressure ---------------------------------------------------------------

def test_pressure_is_minus_the_expected_bonus_on_a_step_of_the_stage() -> None:
    expected = {"100:0:REF": 0.0, "50:-10:NG": 5.0, "0:-1:B": 1.0, "90:-5:NG": 0.5, "30:+2:G": -1.4}
    for label, value in expected.items():
        assert claim_tests.pressure(Cell.parse(label)) == pytest.approx(value, abs=1e-12), label


def test_a_cell_in_both_sides_of_a_difference_gets_both_weights() -> None:
    assert claim_tests.difference([0, 1], [1]) == {0: 0.5, 1: -0.5}
    # Claim 4 with two series: the reference takes part in both rises, each weighing -1/2.
    rises = [claim_tests.difference([1], [0]), claim_tests.difference([3], [0])]
    assert claim_tests._average(rises) == {1: 0.5, 0: -1.0, 3: 0.5}


def test_every_claim_needs_the_seeds_whose_smallest_p_value_passes_the_first_holm_step() -> None:
    """A one-sided p-value must reach alpha / (2 x 5 claims): 2^-8 = 0.0039 <= 0.005 < 2^-7
    at 0.05; 2^-10 = 0.00098 <= 0.001 at 0.01; 2^-9 = 0.00195 <= 0.0025 at 0.025."""
    assert [claim_tests.min_seeds(alpha) for alpha in (0.05, 0.025, 0.01)] == [8, 9, 10]
    assert claim_tests.min_seeds() == 8


# ---- claim 1: each seed's trend ------------------------------------------------------------

def test_seed_trends_are_each_seeds_spearman_rho_by_hand() -> None:
    """x = 0, 1, 2. Seed 0 rises: 1. Seed 1 ties everywhere: 0. Seed 2 ranks 3, 1, 2:
    1 - 6 (4 + 1 + 1) / 24 = -0.5. Seed 3 differs by 1e-7 only, below the ranking's 5
    decimals: a tie, 0."""
    values = np.array([[0.1, 0.5, 0.3, 0.4], [0.2, 0.5, 0.1, 0.4 + 1e-7], [0.3, 0.5, 0.2, 0.4]])  # (cell, seed)
    x = np.array([0.0, 1.0, 2.0])
    np.testing.assert_allclose(claim_tests.seed_trends(x, values), [1.0, 0.0, -0.5, 0.0], atol=1e-12)
    stacked = claim_tests.seed_trends(x, np.stack([values, values[::-1]]))
    np.testing.assert_allclose(stacked, [[1.0, 0.0, -0.5, 0.0], [-1.0, 0.0, 0.5, 0.0]], atol=1e-12)


def test_a_seed_trend_reverses_when_its_areas_are_reflected_about_their_centre() -> None:
    """Why claim 1's sign flips hold their level when cells differ in spread but not in
    centre: reflecting every area about the common centre c (v -> 2c - v) reverses each
    seed's ranks, so rho -> -rho; when each cell's law is symmetric about c the reflected
    study is as likely as the observed one, so each seed's rho is symmetric about 0 however
    wide each cell is."""
    rng = np.random.default_rng(6)
    values = 0.5 + np.array([[0.2], [0.01], [0.03]]) * rng.standard_normal((3, 10))
    x = np.array([0.0, 5.0, 10.0])
    np.testing.assert_allclose(claim_tests.seed_trends(x, 1.0 - values), -claim_tests.seed_trends(x, values),
                               atol=1e-12)


def test_complete_seeds_are_those_every_named_cell_has() -> None:
    success = np.full((2, 3, 5), 0.5)  # two studies, three cells, five seeds
    success[:, 0, 1] = np.nan
    success[:, 2, 3] = np.nan
    data = _arrays(success, cells=STUDY_CELLS[:3])
    np.testing.assert_array_equal(claim_tests.complete_seeds(data, [0, 1]), [True, False, True, True, True])
    np.testing.assert_array_equal(claim_tests.complete_seeds(data, [0, 2]), [True, False, True, False, True])
    np.testing.assert_array_equal(claim_tests.complete_seeds(data, [1]), [True] * 5)


def test_claim_1_p_values_are_sign_flips_of_the_seeds_rhos_by_brute_force() -> None:
    """Eight seeds of the reference and two negative cells: each seed's rho by scipy, the
    estimate their mean, each p-value the share of the 256 sign patterns of the rhos (or of
    minus the rhos) whose sum reaches theirs. The positive cell takes no part."""
    rng = np.random.default_rng(11)
    auc = np.array([[0.40], [0.45], [0.50], [0.90]]) + rng.normal(0, 0.08, (4, 8))
    data = _arrays(np.full((4, 8), 0.5), auc=auc)
    x = [0.0, 5.0, 10.0]  # 100:0:REF, 50:-10:NG, 0:-10:NG
    rho = np.array([scipy_stats.spearmanr(x, auc[:3, seed]).statistic for seed in range(8)])
    assert 0 < (rho < 0).sum() < 8  # some seeds each way: the p-values are not their extremes
    result = claim_tests.claim_pressure(data, FLIPS)
    assert result.estimate == pytest.approx(rho.mean(), abs=1e-12)
    assert result.p_support == pytest.approx(_flip_p(rho), abs=1e-12)
    assert result.p_contradict == pytest.approx(_flip_p(-rho), abs=1e-12)
    assert 0.004 < result.p_support < 0.5
    assert (result.runs, result.min_seeds) == (24, 8)


def test_claim_1_takes_the_seeds_complete_in_every_cell_when_the_reference_lacks_one() -> None:
    """13 seeds, the reference without seed 3: the trend is over the 12 seeds every cell has
    (0-2 and 4-12), not over the first 12 columns with seed 3 counted as no trend and seed 12
    dropped. With x ranked (1, 2, 3) for (reference, 50:-10:NG, 0:-10:NG), areas ranked
    (1, 2, 3) give rho 1, (1, 3, 2) and (2, 1, 3) give 1 - 6 x 2 / 24 = 0.5, (3, 2, 1) -1.
    Seeds 0-11 but 3 sum to 8 and seed 12 adds 1: the mean is 9/12 = 0.750 on
    the complete seeds, where the first 12 columns would give 8/12 = 0.667."""
    rising, half, against, falling = [0.2, 0.4, 0.6], [0.2, 0.6, 0.4], [0.4, 0.2, 0.6], [0.6, 0.4, 0.2]
    tied = [0.3] * 3  # seed 3: no reference (below), its other cells tied
    by_seed = [rising, rising, half, tied, rising, rising, against, rising, rising, rising, falling, rising, rising]
    expected_rho = [1, 1, 0.5, 1, 1, 0.5, 1, 1, 1, -1, 1, 1]  # seeds 0-2, 4-12
    assert sum(expected_rho) == 9 and sum(expected_rho[:-1]) == 8
    auc = np.array(by_seed).T  # (cell, seed)
    auc[0, 3] = np.nan
    success = np.where(np.isfinite(auc), 0.5, np.nan)
    data = _arrays(success, cells=STUDY_CELLS[:3], auc=auc)
    result = claim_tests.claim_pressure(data, FLIPS)
    assert result.estimate == pytest.approx(0.75, abs=1e-12)
    assert result.p_support == pytest.approx(_flip_p(expected_rho), abs=1e-12)
    assert result.p_contradict == pytest.approx(_flip_p([-r for r in expected_rho]), abs=1e-12)
    assert result.runs == 3 * 12


def test_claim_1_with_too_few_complete_seeds_needs_more() -> None:
    """Eight seeds, the reference lacking one: seven complete, short of the eight needed."""
    success, _ = _study(seeds=8)
    success[0, 5] = np.nan
    result = claim_tests.claim_pressure(_arrays(success), FLIPS)
    assert np.isnan(result.p_support) and result.needs_seeds == 8


def test_claim_1_holds_its_level_when_the_reference_is_far_wider_but_no_higher() -> None:
    """No trend in the centres, but the reference's areas spread 20 times as wide as the
    negative cells': within a seed the reference's area is nearly always the highest or the
    lowest, not two times in three as with exchangeable cells, and the within-seed
    permutation test this replaced rejected too often (0.070 two-sided at 0.05 and 0.019 at
    0.01 over these 8,000 studies; at twice the spread its excess, 0.053 at 0.05, is too
    small for a few thousand studies to show). Each seed's rho stays symmetric about 0
    (above), so its sign flips keep the level (0.031 and 0.0055)."""
    studies, seeds = 8000, 13
    sd = np.array([0.1, 0.005, 0.005])[None, :, None]
    auc = 0.5 + sd * np.random.default_rng(1).standard_normal((studies, 3, seeds))
    data = _arrays(np.full(auc.shape, 0.5), cells=STUDY_CELLS[:3], auc=auc)
    result = claim_tests.claim_pressure(data, FLIPS)
    two_sided = np.minimum(1, 2 * np.minimum(result.p_support, result.p_contradict))
    for level in (0.05, 0.01):
        assert np.mean(two_sided <= level) <= _binomial_bound(studies, level), level


def test_run_tests_draws_every_tests_random_patterns_from_its_seed() -> None:
    """Sixteen seeds, 99 patterns (fewer than 2^8, claim 3's eight pairs of seeds): every
    p-value is from random patterns, the same as each claim's own test with those flips;
    another seed gives other p-values."""
    success, time = _study(seeds=16)
    data = _arrays(success, time=time, auc=success + np.random.default_rng(3).normal(0, 0.1, success.shape))
    tests = (claim_tests.claim_pressure, claim_tests.claim_negative_bonus, claim_tests.claim_seed_variance,
             claim_tests.claim_saturation, claim_tests.claim_positive_bonus)
    for seed in (0, 7):
        found = claim_tests.run_tests(data, n_permutations=99, seed=seed)
        for result, test in zip(found, tests):
            alone = test(data, claim_tests.Flips(99, seed))
            assert (result.p_support, result.p_contradict) == (alone.p_support, alone.p_contradict)
    first = claim_tests.run_tests(data, n_permutations=99, seed=0)
    second = claim_tests.run_tests(data, n_permutations=99, seed=7)
    assert any(a.p_support != b.p_support for a, b in zip(first, second))


def test_run_tests_sets_the_seed_minimum_by_the_level_of_its_family() -> None:
    """At a look's level of 0.01 every claim needs 10 seeds, claim 3 (pairs of seeds) 20:
    studies of 9 and 19 seeds are short of them."""
    success, time = _study(seeds=19)
    full = claim_tests.run_tests(_arrays(success, time=time))
    assert all(np.isfinite(result.p_support) for result in full)
    for claim, result in enumerate(claim_tests.run_tests(_arrays(success[:, :9], time=time[:, :9]), alpha=0.01), 1):
        needed = 20 if claim == 3 else 10
        assert (result.needs_seeds, result.min_seeds) == (needed, needed) and np.isnan(result.p_support), claim
    at_19 = claim_tests.run_tests(_arrays(success, time=time), alpha=0.01)
    assert [np.isfinite(result.p_support) for result in at_19] == [True, True, False, True, True]
    assert at_19[2].needs_seeds == 20


# ---- which cells each test takes ----------------------------------------------------------

def test_a_zero_bonus_cell_that_is_not_the_reference_is_in_no_negative_test() -> None:
    """50:0:NG never changes a reward: it is neither a negative- nor a positive-bonus cell."""
    success, time = _study(seeds=16)
    with_zero = np.concatenate([success, success[2:3] * 0.5], axis=0)
    time_with_zero = np.concatenate([time, time[2:3] * 3], axis=0)
    plain = claim_tests.run_tests(_arrays(success, time=time))
    extra = claim_tests.run_tests(_arrays(with_zero, cells=(*STUDY_CELLS, "50:0:NG"), time=time_with_zero))
    for claim, (alone, beside) in enumerate(zip(plain, extra), start=1):
        assert np.isfinite(alone.p_support), claim
        for name in ("estimate", "p_support", "p_contradict"):
            assert getattr(beside, name) == pytest.approx(getattr(alone, name), rel=1e-12), (claim, name)
    with_zero_series = (*STUDY_CELLS, "50:0:NG", "0:0:NG")
    assert claim_tests.negative_series(tuple(Cell.parse(label) for label in with_zero_series)) == {"-10:NG": [1, 2]}


def test_a_negative_series_of_two_cells_counts_from_least_to_most_adverse() -> None:
    cells = tuple(Cell.parse(label) for label in ("0:-10:NG", "100:0:REF", "50:-10:NG", "90:-1:B"))
    assert claim_tests.negative_series(cells) == {"-10:NG": [2, 0]}


# ---- what each test counts ----------------------------------------------------------------

def test_seven_training_seeds_are_short_of_every_test_and_eight_run_all_but_claim_3() -> None:
    """Each test counts its runs: seeds times the cells it compares. Claim 3 flips signs over
    pairs of seeds: 15 seeds are short of its 16, and with 17 its odd last seed is not
    compared."""
    success, time = _study(seeds=17)
    short = claim_tests.run_tests(_arrays(success[:, :7], time=time[:, :7]))
    for claim, result in enumerate(short, start=1):
        needed = 16 if claim == 3 else 8
        assert np.isnan(result.p_support) and (result.needs_seeds, result.min_seeds) == (needed, needed), claim
    eight = claim_tests.run_tests(_arrays(success[:, :8], time=time[:, :8]))
    for claim, (result, runs) in enumerate(zip(eight, (24, 24, None, 24, 16)), start=1):
        if claim == 3:
            assert np.isnan(result.p_support) and result.needs_seeds == 16
            continue
        assert np.isfinite(result.p_support) and (result.runs, result.min_seeds, result.needs_seeds) == (runs, 8, 0), \
            claim
    for seeds in (15, 16, 17):
        result = claim_tests.claim_seed_variance(_arrays(success[:, :seeds]), FLIPS)
        assert result.needs_seeds == (16 if seeds == 15 else 0), seeds
        assert result.runs == (0 if seeds == 15 else 48), seeds


def test_claim_3_needs_twice_the_seeds_of_a_sign_flip_test() -> None:
    """At a level of 0.9 a sign-flip test needs 4 units (2^-4 <= 0.09): claim 3's units are
    pairs of seeds, so it needs 8 seeds."""
    assert claim_tests.min_seeds(0.9) == 4
    success, _ = _study(seeds=8)
    assert claim_tests.claim_seed_variance(_arrays(success[:, :7]), FLIPS, alpha=0.9).needs_seeds == 8
    assert np.isfinite(claim_tests.claim_seed_variance(_arrays(success), FLIPS, alpha=0.9).p_support)


def test_claim_3_refuses_runs_that_differ_by_one_test_episode() -> None:
    success, _ = _study(seeds=16)
    trials = np.full(success.shape, TRIALS)
    trials[1, 0] = TRIALS + 1
    result = claim_tests.claim_seed_variance(_arrays(success, trials=trials), FLIPS)
    assert np.isnan(result.p_support) and "the same number of test episodes" in result.missing


# ---- claim 3: spread ---------------------------------------------------------------------

def test_spread_contrasts_by_hand() -> None:
    """Four seeds, two pairs; the reference is row 2 [0, 1, 4, 4.5]: gaps 1 and 0.5.
    Negative row 0 [2, 2.5, 2, 2]: gaps 0.5 and 0; ranked with the reference's, 0 -> 1, the
    two 0.5 -> 2.5, 1 -> 4: per pair 4 - 2.5 and 2.5 - 1. Negative row 1 [5, 5.2, 4, 7]: gaps
    0.2 and 3; 0.2 -> 1, 0.5 -> 2, 1 -> 3, 3 -> 4: per pair 3 - 1 and 2 - 4. A fifth seed has
    no partner and changes nothing."""
    scale = np.array([[2.0, 2.5, 2.0, 2.0], [5.0, 5.2, 4.0, 7.0], [0.0, 1.0, 4.0, 4.5]])
    np.testing.assert_allclose(claim_tests.spread_contrasts(scale, 0, 2), [1.5, 1.5])
    np.testing.assert_allclose(claim_tests.spread_contrasts(scale, 1, 2), [2.0, -2.0])
    odd = np.concatenate([scale, [[9.0], [-9.0], [0.0]]], axis=1)
    np.testing.assert_allclose(claim_tests.spread_contrasts(odd, 1, 2), [2.0, -2.0])
    # Over a leading axis of studies, each ranked on its own: one shifted and scaled (the
    # same ranks), one whose reference is [0, 3, 4, 4.1]: gaps 3 and 0.1 against 0.5 and 0,
    # ranks 4 and 2 against 3 and 1.
    other = scale.copy()
    other[2] = [0.0, 3.0, 4.0, 4.1]
    stacked = claim_tests.spread_contrasts(np.stack([2 * scale + 1.0, other]), 0, 2)
    np.testing.assert_allclose(stacked, [[1.5, 1.5], [1.0, 1.0]])


def _ranks_by_hand(values: np.ndarray) -> np.ndarray:
    """Average ranks: 1 + the values below + half the others equal."""
    flat = values.ravel()
    return np.array([1 + np.sum(flat < v) + 0.5 * (np.sum(flat == v) - 1) for v in flat]).reshape(values.shape)


def test_claim_3_spread_and_p_values_by_hand() -> None:
    """The seed sd of each side on Anscombe's arcsine scale, within-cell variances pooled with
    sum(n_c - 1) degrees of freedom, the evaluation variance 1/(4n + 2) taken out. The
    p-values: for each negative cell, per pair of seeds (1st-2nd, 3rd-4th, ...) the rank of
    the reference's gap |x_1 - x_2| minus the rank of the cell's, ranked among both cells'
    gaps, sign flips over the 8 pairs; supported by the largest of the three, contradicted by
    three times the smallest of the other side."""
    cells = ("100:0:REF", "50:-10:NG", "0:-10:NG", "90:-5:NG")
    rng = np.random.default_rng(5)
    success = np.clip(np.array([[0.5], [0.6], [0.55], [0.7]]) + rng.normal(0, [[0.15], [0.03], [0.05], [0.04]],
                                                                           (4, 16)), 0.01, 0.99)
    data = _arrays(success, cells=cells)
    result = claim_tests.claim_seed_variance(data, FLIPS)
    k = np.round(success * TRIALS)
    scale = np.arcsin(np.sqrt((k + 3 / 8) / (TRIALS + 3 / 4)))
    noise = 1 / (4 * TRIALS + 2)

    def pooled_sd(rows: list[int]) -> float:
        squares = sum(np.sum((scale[row] - scale[row].mean()) ** 2) for row in rows)
        return math.sqrt(max(0.0, squares / sum(len(scale[row]) - 1 for row in rows) - noise))

    assert result.details["sd_negative"] == pytest.approx(pooled_sd([1, 2, 3]), rel=1e-10)
    assert result.details["sd_reference"] == pytest.approx(pooled_sd([0]), rel=1e-10)
    assert result.estimate == pytest.approx(pooled_sd([1, 2, 3]) - pooled_sd([0]), rel=1e-10)
    gaps = np.abs(scale[:, 0::2] - scale[:, 1::2])
    supports, contradicts = [], []
    for negative in (1, 2, 3):
        ranks = _ranks_by_hand(gaps[[0, negative]])
        contrast = ranks[0] - ranks[1]
        supports.append(_flip_p(contrast))
        contradicts.append(_flip_p(-contrast))
    assert result.p_support == pytest.approx(max(supports), abs=1e-12)
    assert result.p_contradict == pytest.approx(min(1.0, 3 * min(contradicts)), abs=1e-12)
    assert 1 / 256 < result.p_support < 0.05 < result.p_contradict  # the reference is the widest
    assert (result.runs, result.min_seeds) == (64, 16)


def test_claim_3_takes_only_the_seeds_every_compared_cell_has() -> None:
    """Seventeen seeds, the reference lacking seed 4: the test is the one on the other 16,
    paired in their order."""
    success, _ = _study(seeds=17)
    gapped = success.copy()
    gapped[0, 4] = np.nan
    found = claim_tests.claim_seed_variance(_arrays(gapped), FLIPS)
    alone = claim_tests.claim_seed_variance(_arrays(np.delete(success, 4, axis=1)), FLIPS)
    for name in ("estimate", "p_support", "p_contradict"):
        assert getattr(found, name) == pytest.approx(getattr(alone, name), rel=1e-12), name
    assert found.runs == 16 * 3


def _claim_3_level_holds(success: np.ndarray) -> None:
    """Each one-sided p-value of claim 3 at most its level (0.01, 0.05) in all but a
    binomial 0.001 of these studies (..., 3 cells, seeds), drawn with no effect."""
    result = claim_tests.claim_seed_variance(_arrays(success, cells=STUDY_CELLS[:3], trials=500), FLIPS)
    for side in (result.p_support, result.p_contradict):
        for level in (0.01, 0.05):
            assert np.mean(side <= level) <= _binomial_bound(len(success), level), level


def test_claim_3_holds_its_level_when_the_negative_cells_move_together_within_a_seed() -> None:
    """Every cell drawn alike, but the two negative cells share 95% of their seed variance:
    their runs nearly repeat each other. A rank-sum test of all runs pooled as independent
    counted each seed twice and rejected too often (0.078 two-sided at 0.05 over 4,000
    studies); with pairs of seeds as the unit the level holds."""
    studies, seeds = 4000, 16
    rng = np.random.default_rng(1)
    common = rng.standard_normal((studies, 1, seeds))
    z = rng.standard_normal((studies, 3, seeds))
    negative = np.array([False, True, True])[None, :, None]
    z = np.where(negative, math.sqrt(0.95) * common + math.sqrt(0.05) * z, z)
    _claim_3_level_holds(rng.binomial(500, expit(logit(0.6) + 0.4 * z)) / 500)


def test_claim_3_holds_its_level_when_one_run_in_four_fails() -> None:
    """Every cell drawn alike, but a quarter of the runs fail (success 0.02). The contrast
    this replaced, the reference's rank of its distance from its cell's median minus the
    mean rank of the seed's two negative runs, is skewed then (+d when the reference's run
    fails, -d/2 twice as often): over these studies it supported the claim at 0.01 in 0.030
    of them. Between two runs of one cell no centre is estimated, and the test holds."""
    studies, seeds = 4000, 16
    rng = np.random.default_rng(2)
    plateau = expit(logit(0.6) + 0.4 * rng.standard_normal((studies, 3, seeds)))
    plateau = np.where(rng.random((studies, 3, seeds)) < 0.25, 0.02, plateau)
    _claim_3_level_holds(rng.binomial(500, plateau) / 500)


# ---- the paired tests -----------------------------------------------------------------------

def test_the_paired_tests_are_sign_flips_of_the_per_seed_contrasts_by_brute_force() -> None:
    """Claim 2 on eight seeds: the negative cells' mean minus the reference, in success and
    in minus the log time; each p-value the share of the 256 sign patterns reaching the
    observed sum; better and faster, the larger of the two."""
    success, time = _study(seeds=8, seed=3)
    success[1:3] = success[0] + np.random.default_rng(8).normal(0.02, 0.05, (2, 8))
    data = _arrays(success, time=time)
    weights = claim_tests.difference([1, 2], [0])
    rate = data.successes / TRIALS
    better = (rate[1] + rate[2]) / 2 - rate[0]
    faster = np.log(time[0]) - (np.log(time[1]) + np.log(time[2])) / 2
    p_better, p_faster = _flip_p(better), _flip_p(faster)
    assert 1 / 256 < p_better < 0.5  # not an extreme: seeds fall on both sides
    assert claim_tests.paired_success(data, weights, FLIPS) == pytest.approx(p_better, abs=1e-12)
    assert claim_tests.paired_faster(data, weights, FLIPS) == pytest.approx(p_faster, abs=1e-12)
    result = claim_tests.claim_negative_bonus(data, FLIPS)
    assert result.p_support == pytest.approx(max(p_better, p_faster), abs=1e-12)
    assert p_better != pytest.approx(scipy_stats.ttest_1samp(better, 0.0, alternative="greater").pvalue, rel=0.05)


def test_log_times_that_differ_by_a_constant_give_the_smallest_p_value() -> None:
    """Every seed 1.5x faster, whatever the seed's own speed: no pattern but the observed one
    reaches the sum, so p = 2^-8; the other way every pattern reaches it, p = 1."""
    reference_time = np.array([3000.0, 2400.0, 3600.0, 2000.0, 2600.0, 3100.0, 2900.0, 4000.0])
    time = np.stack([reference_time, reference_time / 1.5, reference_time, reference_time])
    data = _arrays(np.full((4, 8), 0.5), time=time)
    assert claim_tests.paired_faster(data, claim_tests.difference([1], [0]), FLIPS) == 2.0**-8
    assert claim_tests.paired_faster(data, claim_tests.difference([0], [1]), FLIPS) == 1.0


def test_worse_or_slower_is_bonferroni_over_the_two_capped_at_one() -> None:
    """Claim 2's contradicting side: min(1, 2 min(p worse, p slower)), each by brute force."""
    seeds = 8
    rng = np.random.default_rng(11)
    success = np.array([[0.40] * seeds, [0.60] * seeds, [0.61] * seeds, [0.30] * seeds])
    success[1:3] += rng.normal(0, 0.02, (2, seeds))
    time = np.full((4, seeds), 2000.0)
    time[1:3] *= np.exp(0.08 + rng.normal(0, 0.1, (2, seeds)))  # the negative cells are better but slower
    result = claim_tests.claim_negative_bonus(_arrays(success, time=time), FLIPS)
    slower = np.mean(np.log(time[1:3]), axis=0) - np.log(time[0])
    p_slower = _flip_p(slower)
    assert 0.005 < 2 * p_slower < 0.9
    assert result.p_contradict == pytest.approx(2 * p_slower, abs=1e-12)
    # Better and faster: both contradicting p-values are near 1, and their Bonferroni is capped at 1.
    faster = claim_tests.claim_negative_bonus(_arrays(success, time=np.where(np.arange(4)[:, None] == 0, 2000.0,
                                                                             1500.0 + 10 * np.arange(seeds))), FLIPS)
    assert faster.p_contradict == 1.0


def test_claim_4_reports_each_series_with_the_plateau_margin() -> None:
    """With one series the per-series p-value is the claim's: the larger of the rise over the
    reference and the non-superiority of the most adverse cell by 0.05, each by brute force."""
    seeds = 8
    rng = np.random.default_rng(5)
    success = np.array([[0.40] * seeds, [0.60] * seeds, [0.63] * seeds, [0.30] * seeds]) + rng.normal(
        0, 0.03, (4, seeds))
    data = _arrays(success)
    result = claim_tests.claim_saturation(data, FLIPS)
    k = data.successes / TRIALS
    p_level = _flip_p(k[1] - k[2], margin=-0.05)  # the second most adverse cell minus the most adverse one
    p_rise = _flip_p(k[1] - k[0])
    assert 1 / 256 < p_level < 0.5 and p_rise == 1 / 256
    assert result.details["per_series"] == pytest.approx([p_level], abs=1e-12)
    assert result.p_support == pytest.approx(max(p_level, p_rise), abs=1e-12)


def test_claim_4_is_contradicted_by_the_complement_of_its_support() -> None:
    """Not supported means k does not beat the reference, or the most adverse cell beats k by
    the margin or more: min(1, 2 min(p(adverse - k > 0.05), p(reference - k > 0))). Here k
    is 0.20 above the reference and the most adverse cell 0.03 above k on every seed: inside
    the margin, so the contradiction's p-values are large and the support's the smallest."""
    seeds = 8
    noise = np.random.default_rng(9).normal(0, 0.003, (3, seeds))
    success = np.array([[0.40], [0.60], [0.63]]) + noise  # reference, k = 50:-10:NG, most adverse 0:-10:NG
    data = _arrays(success, cells=STUDY_CELLS[:3])
    k = data.successes / TRIALS
    result = claim_tests.claim_saturation(data, FLIPS)
    beyond_margin = _flip_p(k[2] - k[1], margin=0.05)
    below_reference = _flip_p(k[0] - k[1])
    assert result.p_contradict == pytest.approx(min(1.0, 2 * min(beyond_margin, below_reference)), abs=1e-12)
    assert result.p_contradict == 1.0 and result.p_support == 2.0**-seeds
    # A step beyond the margin (the most adverse cell 0.08 above k) is the contradiction.
    further = _arrays(success + np.array([[0.0], [0.0], [0.05]]), cells=STUDY_CELLS[:3])
    assert claim_tests.claim_saturation(further, FLIPS).p_contradict == 2 * 2.0**-seeds


# ---- many studies at once -----------------------------------------------------------------

@pytest.mark.parametrize("studies", [1, 3])
def test_many_studies_at_once_give_what_each_gives_alone(studies: int) -> None:
    """The simulations run thousands of studies along leading axes: every estimate, p-value
    and per-cell detail must be the single study's, with the study axis first. Sixteen
    seeds and 99 patterns: the random patterns too are the same for every study."""
    draws = [_study(seeds=16, seed=20 + index) for index in range(studies)]
    batched = claim_tests.run_tests(_arrays(np.stack([s for s, _ in draws]), time=np.stack([t for _, t in draws])),
                                    n_permutations=99)
    for index, (success, time) in enumerate(draws):
        alone = claim_tests.run_tests(_arrays(success, time=time), n_permutations=99)
        for claim, (many, one) in enumerate(zip(batched, alone), start=1):
            assert np.isfinite(one.p_support), claim
            for name in ("estimate", "p_support", "p_contradict"):
                assert np.shape(getattr(many, name)) == (studies,), (claim, name)
                assert getattr(many, name)[index] == pytest.approx(getattr(one, name), rel=1e-9), (claim, name)
            for key, value in one.details.items():
                if isinstance(value, np.ndarray):
                    assert np.asarray(many.details[key])[index] == pytest.approx(value, rel=1e-9), (claim, key)


def test_a_test_that_cannot_run_gives_nan_per_study() -> None:
    success = np.full((3, 2, 4), 0.5)  # three studies of a reference and a positive cell
    results = claim_tests.run_tests(_arrays(success, cells=("100:0:REF", "50:+1:B")), n_permutations=99)
    for claim in (0, 1, 2, 3):
        assert results[claim].p_support.shape == (3,) and np.isnan(results[claim].p_support).all()
        assert results[claim].missing, claim


@pytest.mark.parametrize("test", [claim_tests.claim_negative_bonus, claim_tests.claim_saturation,
                                  claim_tests.claim_positive_bonus])
def test_the_paired_tests_count_the_seeds_complete_in_every_compared_cell(test) -> None:
    """Nine seeds, the reference lacking seed 0 and each other cell seed 1: every cell has 8,
    but only 7 are complete, too few for 2^-7 to reach 0.005."""
    cells = tuple(Cell.parse(label) for label in STUDY_CELLS)
    successes = np.array([[400.0], [700.0], [650.0], [200.0]]) + np.arange(9)
    successes[0, 0] = np.nan
    successes[1:, 1] = np.nan
    data = StudyArrays(cells=cells, successes=successes, trials=np.full(successes.shape, 1000.0),
                       auc=successes / 1000, time=np.full(successes.shape, 2000.0))
    result = test(data, claim_tests.Flips())
    assert result.needs_seeds == 8 and np.isnan(result.p_support)
    complete = np.delete(successes, [0, 1], axis=1)
    eight = np.concatenate([complete, complete[:, :1] + 1], axis=1)
    data = StudyArrays(cells=cells, successes=eight, trials=np.full(eight.shape, 1000.0), auc=eight / 1000,
                       time=np.full(eight.shape, 2000.0))
    result = test(data, claim_tests.Flips())
    cells_compared = 2 if test is claim_tests.claim_positive_bonus else 3
    assert result.needs_seeds == 0 and result.runs == 8 * cells_compared
