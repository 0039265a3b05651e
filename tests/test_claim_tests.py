"""The claim tests' arithmetic, against values computed here from their definitions: the
contrasts, the pressure, the permutation p-values, the spread estimate of claim 3, the
Bonferroni side of "better and faster", what each test counts (runs, seeds), which cells
each takes, and that many studies at once give what each gives alone.

tests/test_claims.py checks the verdicts on made-up studies; this file pins the numbers
behind them."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats as scipy_stats

from bonus_her.analysis import claim_tests
from bonus_her.analysis.claim_data import StudyArrays
from bonus_her.study.cells import Cell

TRIALS = 1000
RESOLUTION = 200.0
# The study preset's cells: the reference, a negative series of two, a positive cell.
STUDY_CELLS = ("100:0:REF", "50:-10:NG", "0:-10:NG", "50:+1:B")


def _arrays(success: np.ndarray, cells=STUDY_CELLS, time: np.ndarray | None = None,
            trials: np.ndarray | int = TRIALS) -> StudyArrays:
    """Arrays (..., cells, seeds) from success rates; the area is the success rate, the time
    to half the reference 2000 episodes unless given."""
    success = np.asarray(success, float)
    trials = np.broadcast_to(np.asarray(trials, float), success.shape)
    successes = np.round(success * trials)
    return StudyArrays(cells=tuple(Cell.parse(label) for label in cells), successes=successes,
                       trials=np.array(trials), auc=successes / trials,
                       time=np.full(success.shape, 2000.0) if time is None else np.asarray(time, float),
                       resolution=RESOLUTION)


def _study(seeds: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Success and time of a study of STUDY_CELLS whose numbers differ per cell and seed."""
    rng = np.random.default_rng(seed)
    success = np.clip(np.array([[0.40], [0.62], [0.58], [0.25]]) + rng.normal(0, 0.05, (4, seeds)), 0.01, 0.99)
    time = np.array([[3000.0], [2000.0], [2200.0], [4000.0]]) * np.exp(rng.normal(0, 0.2, (4, seeds)))
    return success, time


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


# ---- claim 1's trend and its permutations -------------------------------------------------

def test_a_seed_whose_cells_all_tie_counts_as_no_trend() -> None:
    values = np.array([[0.1, 0.5], [0.2, 0.5], [0.3, 0.5]])  # (cell, seed): seed 1 ties everywhere
    assert claim_tests.trend(np.array([0.0, 1.0, 2.0]), values) == pytest.approx(0.5)


def test_permutation_p_values_estimate_the_exact_enumeration() -> None:
    """4,000 permutations (20 chunks of 200) against all (3!)^2 = 36 ways to deal two seeds'
    runs to three cells."""
    x = np.array([0.0, 1.0, 2.0])
    values = np.array([[0.30, 0.52], [0.41, 0.47], [0.35, 0.61]])
    rho = claim_tests.trend(x, values)
    dealt = []
    for first, second in itertools.product(itertools.permutations(range(3)), repeat=2):
        shuffled = np.stack([values[list(first), 0], values[list(second), 1]], axis=-1)
        dealt.append(claim_tests.trend(x, shuffled))
    exact_greater = np.mean(np.array(dealt) >= rho - 1e-12)
    exact_less = np.mean(np.array(dealt) <= rho + 1e-12)
    assert 0.2 < exact_greater < 0.8 and exact_less > 0.2
    found_rho, greater, less = claim_tests.permutation_spearman(x, values, 4000, seed=3)
    assert found_rho == pytest.approx(rho)
    # Monte Carlo error of a p-value from 4,000 draws: sd 0.008 at most.
    assert greater == pytest.approx(exact_greater, abs=0.03) and less == pytest.approx(exact_less, abs=0.03)


def test_run_tests_deals_claim_1s_permutations_from_its_seed() -> None:
    success, _ = _study(seeds=4)
    data = _arrays(success)
    for seed in (0, 7):
        found = claim_tests.run_tests(data, n_permutations=199, seed=seed)[0]
        alone = claim_tests.claim_pressure(data, n_permutations=199, seed=seed)
        assert (found.p_support, found.p_contradict) == (alone.p_support, alone.p_contradict)
    first = claim_tests.run_tests(data, n_permutations=199, seed=0)[0]
    second = claim_tests.run_tests(data, n_permutations=199, seed=7)[0]
    assert first.p_support != second.p_support


def test_claim_1_runs_on_three_distinct_pressures_and_counts_its_runs() -> None:
    """The study preset's design: the reference and two negative cells are the three pressures
    the trend needs; 3 seeds give (3!)^3 = 216 arrangements, enough for the first Holm step."""
    assert claim_tests.permutation_min_seeds(3) == 3
    success, _ = _study(seeds=3)
    result = claim_tests.claim_pressure(_arrays(success), n_permutations=199)
    assert np.isfinite(result.p_support) and (result.runs, result.min_seeds) == (9, 3)


# ---- which cells each test takes ----------------------------------------------------------

def test_a_zero_bonus_cell_that_is_not_the_reference_is_in_no_negative_test() -> None:
    """50:0:NG never changes a reward: it is neither a negative- nor a positive-bonus cell."""
    success, time = _study(seeds=6)
    with_zero = np.concatenate([success, success[2:3] * 0.5], axis=0)
    time_with_zero = np.concatenate([time, time[2:3] * 3], axis=0)
    plain = claim_tests.run_tests(_arrays(success, time=time), n_permutations=199)
    extra = claim_tests.run_tests(_arrays(with_zero, cells=(*STUDY_CELLS, "50:0:NG"), time=time_with_zero),
                                  n_permutations=199)
    for claim, (alone, beside) in enumerate(zip(plain, extra), start=1):
        for name in ("estimate", "p_support", "p_contradict"):
            assert getattr(beside, name) == pytest.approx(getattr(alone, name), rel=1e-12), (claim, name)
    with_zero_series = (*STUDY_CELLS, "50:0:NG", "0:0:NG")
    assert claim_tests.negative_series(tuple(Cell.parse(label) for label in with_zero_series)) == {"-10:NG": [1, 2]}


def test_a_negative_series_of_two_cells_counts_from_least_to_most_adverse() -> None:
    cells = tuple(Cell.parse(label) for label in ("0:-10:NG", "100:0:REF", "50:-10:NG", "90:-1:B"))
    assert claim_tests.negative_series(cells) == {"-10:NG": [2, 0]}


# ---- what each test counts ----------------------------------------------------------------

def test_two_training_seeds_are_enough_for_the_paired_tests() -> None:
    """The quick preset's two seeds: claims 2, 4 and 5 run, and say how many runs they used."""
    success, time = _study(seeds=2)
    _, negative, variance, saturation, positive = claim_tests.run_tests(_arrays(success, time=time), 199)
    for result, runs in ((negative, 6), (saturation, 6), (positive, 4)):
        assert np.isfinite(result.p_support) and (result.runs, result.min_seeds) == (runs, 2)
    assert np.isnan(variance.p_support) and variance.needs_seeds == 5


def test_claim_3_counts_its_runs_and_needs_five_seeds() -> None:
    success, _ = _study(seeds=6)
    result = claim_tests.claim_seed_variance(_arrays(success))
    assert (result.runs, result.min_seeds) == (18, 5)


def test_claim_3_refuses_runs_that_differ_by_one_test_episode() -> None:
    success, _ = _study(seeds=6)
    trials = np.full(success.shape, TRIALS)
    trials[1, 0] = TRIALS + 1
    result = claim_tests.claim_seed_variance(_arrays(success, trials=trials))
    assert np.isnan(result.p_support) and "the same number of test episodes" in result.missing


# ---- the numbers --------------------------------------------------------------------------

def test_claim_3_spread_and_p_values_by_hand() -> None:
    """The seed sd of each side on Anscombe's arcsine scale, within-cell variances pooled with
    sum(n_c - 1) degrees of freedom, the evaluation variance 1/(4n + 2) taken out; the p-values
    are the rank-sum test of the runs' deviations from their cell's median."""
    cells = ("100:0:REF", "50:-10:NG", "0:-10:NG", "90:-5:NG")
    rng = np.random.default_rng(4)
    success = np.clip(np.array([[0.5], [0.6], [0.55], [0.7]]) + rng.normal(0, [[0.08], [0.03], [0.05], [0.04]],
                                                                           (4, 7)), 0.01, 0.99)
    data = _arrays(success, cells=cells)
    result = claim_tests.claim_seed_variance(data)
    k = np.round(success * TRIALS)
    scale = np.arcsin(np.sqrt((k + 3 / 8) / (TRIALS + 3 / 4)))
    noise = 1 / (4 * TRIALS + 2)

    def pooled_sd(rows: list[int]) -> float:
        squares = sum(np.sum((scale[row] - scale[row].mean()) ** 2) for row in rows)
        return math.sqrt(max(0.0, squares / sum(len(scale[row]) - 1 for row in rows) - noise))

    assert result.details["sd_negative"] == pytest.approx(pooled_sd([1, 2, 3]), rel=1e-10)
    assert result.details["sd_reference"] == pytest.approx(pooled_sd([0]), rel=1e-10)
    assert result.estimate == pytest.approx(pooled_sd([1, 2, 3]) - pooled_sd([0]), rel=1e-10)
    deviations = [sorted(np.abs(scale[row] - np.median(scale[row])))[1:] for row in range(4)]  # 7 seeds: odd
    pooled = deviations[1] + deviations[2] + deviations[3]
    for side, found in (("less", result.p_support), ("greater", result.p_contradict)):
        expected = scipy_stats.mannwhitneyu(pooled, deviations[0], alternative=side, method="asymptotic").pvalue
        assert found == pytest.approx(expected, rel=1e-12)


def test_log_times_that_differ_by_a_constant_get_the_epoch_resolution_floor() -> None:
    """Every seed 1.5x faster: no seed-to-seed variance, so the t test's variance is the floor,
    the mean over seeds of the contrast's weighted (h / t)^2 / 12."""
    seeds = 4
    reference_time = np.array([3000.0, 2400.0, 3600.0, 2000.0])
    time = np.stack([reference_time, reference_time / 1.5, reference_time, reference_time])
    success = np.full((4, seeds), 0.5)
    data = _arrays(success, time=time)
    weights = claim_tests.difference([1], [0])
    floor = np.mean((RESOLUTION / time[1]) ** 2 / 12 + (RESOLUTION / time[0]) ** 2 / 12)
    t = math.log(1.5) / math.sqrt(floor / seeds)
    assert claim_tests.paired_faster(data, weights) == pytest.approx(scipy_stats.t.sf(t, seeds - 1), rel=1e-9)


def test_worse_or_slower_is_bonferroni_over_the_two_capped_at_one() -> None:
    """Claim 2's contradicting side: min(1, 2 min(p worse, p slower))."""
    seeds = 6
    rng = np.random.default_rng(11)
    success = np.array([[0.40] * seeds, [0.60] * seeds, [0.61] * seeds, [0.30] * seeds])
    success[1:3] += rng.normal(0, 0.02, (2, seeds))
    time = np.full((4, seeds), 2000.0)
    time[1:3] *= np.exp(0.04 + rng.normal(0, 0.1, (2, seeds)))  # the negative cells are better but slower
    result = claim_tests.claim_negative_bonus(_arrays(success, time=time))
    slower = np.mean(np.log(time[1:3]), axis=0) - np.log(time[0])
    p_slower = scipy_stats.ttest_1samp(slower, 0.0, alternative="greater").pvalue
    assert 0.005 < 2 * p_slower < 0.9
    assert result.p_contradict == pytest.approx(2 * p_slower, rel=1e-9)
    # Better and faster: both contradicting p-values are near 1, and their Bonferroni is capped at 1.
    faster = claim_tests.claim_negative_bonus(_arrays(success, time=np.where(np.arange(4)[:, None] == 0, 2000.0,
                                                                             1500.0 + 10 * np.arange(seeds))))
    assert faster.p_contradict == 1.0


def test_claim_4_reports_each_series_with_the_plateau_margin() -> None:
    """With one series the per-series p-value is the claim's: the larger of the rise over the
    reference and the non-superiority of the most adverse cell by 0.05."""
    seeds = 6
    rng = np.random.default_rng(5)
    success = np.array([[0.40] * seeds, [0.60] * seeds, [0.57] * seeds, [0.30] * seeds]) + rng.normal(
        0, 0.02, (4, seeds))
    data = _arrays(success)
    result = claim_tests.claim_saturation(data)
    k = data.successes / TRIALS
    level = k[1] - k[2]  # the second most adverse cell minus the most adverse one
    shrunk = (data.successes + 0.5) / (TRIALS + 1)
    floor = np.mean(shrunk[1] * (1 - shrunk[1]) / TRIALS + shrunk[2] * (1 - shrunk[2]) / TRIALS)
    variance = max(np.var(level, ddof=1), floor)
    p_level = scipy_stats.t.sf((level.mean() + 0.05) / math.sqrt(variance / seeds), seeds - 1)
    assert 1e-6 < p_level < 0.5
    assert result.details["per_series"] == pytest.approx([p_level], rel=1e-9)
    assert result.p_support == pytest.approx(p_level, rel=1e-9)


# ---- many studies at once -----------------------------------------------------------------

@pytest.mark.parametrize("studies", [1, 3])
def test_many_studies_at_once_give_what_each_gives_alone(studies: int) -> None:
    """The simulations run thousands of studies along leading axes: every estimate, p-value
    and per-cell detail must be the single study's, with the study axis first."""
    draws = [_study(seeds=7, seed=20 + index) for index in range(studies)]
    batched = claim_tests.run_tests(_arrays(np.stack([s for s, _ in draws]), time=np.stack([t for _, t in draws])),
                                    n_permutations=99)
    for index, (success, time) in enumerate(draws):
        alone = claim_tests.run_tests(_arrays(success, time=time), n_permutations=99)
        for claim, (many, one) in enumerate(zip(batched, alone), start=1):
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
