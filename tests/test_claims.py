"""The abstract's claims as hypothesis tests: made-up runs that must come out supported,
contradicted or inconclusive, the shared verdict rule, and the minimum data of each test."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
import pytest
from scipy import stats as scipy_stats

from bonus_her.analysis import claim_data, claim_tests, claims, stats
from bonus_her.common.errors import UserError
from bonus_her.study.cells import Cell

PERMUTATIONS = 999
TRIALS = 1000
SPACING = 200


def _frames(success: dict[str, Sequence[float]], time: dict[str, Sequence[float]] | None = None,
            auc: dict[str, Sequence[float]] | None = None, trials: int = TRIALS,
            realised: dict[str, float] | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """seeds.csv and curves.csv of a run: per cell, one success rate per training seed; time
    (episodes to reach half the reference) defaults to 2000, the area to the success rate."""
    seeds, curves = [], []
    for label, values in success.items():
        cell = Cell.parse(label)
        for seed, value in enumerate(values):
            seeds.append({
                "cell": cell.label, "train_seed": seed, "test_episodes": trials,
                "test_successes": round(value * trials),
                "auc_test_success": (auc or {}).get(label, values)[seed],
                "episodes_to_50": (time or {}).get(label, [2000.0] * len(values))[seed],
                "realised_pressure": (realised or {}).get(label, claim_tests.pressure(cell)),
            })
            curves += [{"cell": cell.label, "train_seed": seed, "episodes": SPACING * epoch} for epoch in range(1, 4)]
    return pd.DataFrame(seeds), pd.DataFrame(curves)


def _check(success: dict[str, Sequence[float]], **options: object) -> pd.DataFrame:
    seeds, curves = _frames(success, **options)
    return claims.check_claims(seeds, curves, n_permutations=PERMUTATIONS).set_index("claim")


def _spread(centre: float, seeds: int, step: float = 0.01) -> list[float]:
    return [centre + step * (index - (seeds - 1) / 2) for index in range(seeds)]


# Pressure -B(1 - P/100): 0 (REF), 0.1, 0.5, 1, 2.5, 4.5, 5, 10.
NEGATIVE = ("100:0:REF", "90:-1:B", "50:-1:B", "0:-1:B", "50:-5:NG", "10:-5:NG", "0:-5:NG", "0:-10:NG")


def test_claims_have_five_rows_with_the_documented_columns() -> None:
    result = claims.check_claims(*_frames(dict.fromkeys(NEGATIVE, [0.5])), n_permutations=PERMUTATIONS)
    assert list(result.columns) == list(claims.CLAIM_COLUMNS)
    assert result["claim"].tolist() == [1, 2, 3, 4, 5]
    assert (result["n_unit"] == "training runs").all()
    assert result["statement"].str.len().min() > 10 and result["test"].str.len().min() > 10


def test_the_verdict_follows_the_holm_adjusted_p_value_and_its_side() -> None:
    shape = ()
    results = [
        claim_data.ClaimTest(np.array(0.0), np.array(0.001), np.array(0.999)),  # two-sided 0.002
        claim_data.ClaimTest(np.array(0.0), np.array(0.99), np.array(0.004)),  # 0.008
        claim_data.ClaimTest(np.array(0.0), np.array(0.012), np.array(0.988)),  # 0.024
        claim_data.not_run(shape, 2, short=True),
        claim_data.ClaimTest(np.array(0.0), np.array(0.3), np.array(0.7)),  # 0.6
    ]
    p_values, adjusted, codes = claims.verdict_codes(results)
    np.testing.assert_allclose(p_values[[0, 1, 2, 4]], [0.002, 0.008, 0.024, 0.6])
    # Four tests ran: 4 x 0.002, 3 x 0.008, 2 x 0.024, 1 x 0.6.
    np.testing.assert_allclose(adjusted[[0, 1, 2, 4]], [0.008, 0.024, 0.048, 0.6])
    assert np.isnan(adjusted[3])
    assert codes.tolist() == [1, -1, 1, 0, 0]
    assert claims.verdict_text(0, results[3]) == "inconclusive: needs 2 training seeds"
    assert claims.verdict_text(codes[1], results[1]) == "contradicted"


def test_claims_table_p_adjusted_is_holm_over_the_tests_that_ran() -> None:
    success = {"100:0:REF": _spread(0.4, 3), "50:-5:NG": _spread(0.9, 3), "0:-5:NG": _spread(0.5, 3),
               "0:+1:B": _spread(0.1, 3)}
    result = _check(success, time={"100:0:REF": [3000.0, 3400, 3200], "50:-5:NG": [1000.0, 1200, 1100],
                                   "0:-5:NG": [3000.0, 3200, 3400], "0:+1:B": [4000.0, 4000, 4000]})
    ran = result["p_value"].notna()
    np.testing.assert_allclose(result.loc[ran, "p_adjusted"], stats.holm(result.loc[ran, "p_value"].to_numpy()))
    assert result.loc[3, "verdict"] == "inconclusive: needs 5 training seeds"


# ---- claim 1 ---------------------------------------------------------------------------


def test_claim_1_area_rising_with_pressure_is_supported_with_one_seed() -> None:
    auc = {label: [0.1 * index] for index, label in enumerate(NEGATIVE)}
    row = _check(dict.fromkeys(NEGATIVE, [0.5]), auc=auc).loc[1]
    assert row["estimate"] == pytest.approx(1.0)
    # Only the identity arrangement gives rho = 1: the smallest p-value the permutations allow.
    assert row["p_support"] == pytest.approx(1 / (PERMUTATIONS + 1))
    assert row["verdict"] == "supported" and row["n"] == len(NEGATIVE)


def test_claim_1_area_falling_with_pressure_is_contradicted_and_positives_are_ignored() -> None:
    auc = {label: [0.8 - 0.1 * index] for index, label in enumerate(NEGATIVE)}
    success = {**dict.fromkeys(NEGATIVE, [0.5]), "0:+1:B": [0.0], "50:+1:B": [0.0]}
    row = _check(success, auc={**auc, "0:+1:B": [0.99], "50:+1:B": [0.99]}).loc[1]
    assert row["verdict"] == "contradicted" and row["estimate"] == pytest.approx(-1.0)
    assert row["n"] == len(NEGATIVE)


def test_claim_1_unrelated_areas_are_inconclusive() -> None:
    auc = dict(zip(NEGATIVE, ([0.5], [0.2], [0.7], [0.4], [0.6], [0.3], [0.5], [0.45])))
    assert _check(dict.fromkeys(NEGATIVE, [0.5]), auc=auc).loc[1, "verdict"] == "inconclusive"


@pytest.mark.parametrize("seeds", [1, 2, 3])
def test_claim_1_permutations_deal_each_seeds_runs_anew_by_brute_force(seeds: int) -> None:
    rng = np.random.default_rng(11)
    x = np.array([0.0, 0.5, 1.0, 2.0, 5.0])
    values = rng.random((3, len(x), seeds))
    rho, greater, less = claim_tests.permutation_spearman(x, values, 50, seed=4)
    # Permutation p, seed s: cell i gets the run that row order[p, s, i] had on seed s.
    order = np.argsort(np.random.default_rng(4).random((50, seeds, len(x))), axis=-1)
    for row in range(3):
        def statistic(runs: np.ndarray) -> float:
            return np.mean([scipy_stats.spearmanr(x, runs[:, s]).statistic for s in range(seeds)])
        observed = statistic(values[row])
        shuffled = np.array([
            statistic(np.array([[values[row, order[p, s, i], s] for s in range(seeds)] for i in range(len(x))]))
            for p in range(50)])
        assert rho[row] == pytest.approx(observed)
        assert greater[row] == pytest.approx((1 + np.sum(shuffled >= observed - 1e-12)) / 51)
        assert less[row] == pytest.approx((1 + np.sum(shuffled <= observed + 1e-12)) / 51)


def test_claim_1_a_seed_good_in_every_cell_makes_no_trend() -> None:
    """Seed 0 is 0.4 better than seed 1 in every cell; within each seed the areas are the
    same set in a shuffled order. Dealing runs across seeds would mix the good seed's runs
    into some cells only; within seeds the observed trend is the permutations' typical one."""
    cells = len(NEGATIVE)
    base = np.random.default_rng(2).permutation(cells) / 100
    values = np.stack([base + 0.4, np.random.default_rng(3).permutation(base)], axis=-1)
    x = np.array([claim_tests.pressure(Cell.parse(label)) for label in NEGATIVE])
    _, greater, less = claim_tests.permutation_spearman(x, values, PERMUTATIONS, seed=0)
    assert min(greater, less) > 0.05


def test_claim_1_needs_enough_arrangements_to_reach_the_first_holm_step() -> None:
    assert [claim_tests.permutation_min_seeds(cells) for cells in (2, 3, 4, 6)] == [8, 3, 2, 1]
    four = NEGATIVE[:4]
    row = _check({label: [0.5] for label in four}, auc={label: [0.1 * i] for i, label in enumerate(four)}).loc[1]
    assert row["verdict"] == "inconclusive: needs 2 training seeds" and np.isnan(row["p_value"])
    assert row["min_seeds"] == 2


def test_claim_1_reports_the_realised_pressure_as_descriptive() -> None:
    auc = {label: [0.1 * index] for index, label in enumerate(NEGATIVE)}
    realised = {label: -0.1 * index for index, label in enumerate(NEGATIVE)}
    note = _check(dict.fromkeys(NEGATIVE, [0.5]), auc=auc, realised=realised).loc[1, "note"]
    assert note == "realised pressure: rho = -1.000 (descriptive)"


def test_claim_1_without_three_distinct_pressures_says_what_it_lacks() -> None:
    row = _check({"100:0:REF": [0.4] * 5, "50:-1:B": [0.6] * 5, "0:+1:B": [0.0] * 5}).loc[1]
    assert row["verdict"] == "inconclusive" and "3 or more distinct pressures" in row["note"]


# ---- claim 2 ---------------------------------------------------------------------------

FAST = [800.0, 1000, 1200]
SLOW = [3000.0, 3400, 3200]


def test_claim_2_negative_cells_better_and_faster_on_average_are_supported() -> None:
    """The mean of two negative cells against the reference, seed by seed. Every cell moves
    alike from seed to seed, so the success contrast is 0.3 on each seed (only the binomial
    floor gives it a variance) and the speed p-value is the paired t test's on the log times."""
    success = {"100:0:REF": _spread(0.4, 3), "50:-5:NG": _spread(0.9, 3), "0:-5:NG": _spread(0.5, 3),
               "0:+1:B": _spread(0.3, 3)}
    time = {"100:0:REF": SLOW, "50:-5:NG": FAST, "0:-5:NG": SLOW, "0:+1:B": SLOW}
    row = _check(success, time=time).loc[2]
    assert row["verdict"] == "supported"
    assert row["estimate"] == pytest.approx(0.3)
    # The reference's log time minus the mean of the two cells' log times, seed by seed.
    gained = [np.log(slow) - (np.log(fast) + np.log(slow)) / 2 for slow, fast in zip(SLOW, FAST)]
    expected = scipy_stats.ttest_1samp(gained, 0.0, alternative="greater").pvalue
    assert row["p_support"] == pytest.approx(expected)
    ratio = np.exp(np.mean(gained))
    assert row["n"] == 9 and "strongest cell 50:-5:NG" in row["note"] and f"{ratio:.2f}x as fast" in row["note"]


def test_claim_2_pairs_the_cells_of_each_training_seed() -> None:
    """Seeds differ a lot (0.2 to 0.8) but the negative cell is 0.1 above the reference on
    every one: unpaired, that gain would drown in the seed spread; paired, it is plain."""
    seeds = [0.2, 0.5, 0.8, 0.35, 0.65]
    success = {"100:0:REF": seeds, "50:-5:NG": [value + 0.1 for value in seeds]}
    faster = [value - 500 for value in SLOW + SLOW[:2]]
    row = _check(success, time={"100:0:REF": SLOW + SLOW[:2], "50:-5:NG": faster}).loc[2]
    assert row["verdict"] == "supported" and row["estimate"] == pytest.approx(0.1)
    unpaired = scipy_stats.ttest_ind([value + 0.1 for value in seeds], seeds, alternative="greater").pvalue
    assert unpaired > 0.2 and row["p_support"] < 1e-3


def test_claim_2_better_but_not_faster_is_not_supported() -> None:
    success = {"100:0:REF": _spread(0.4, 3), "50:-5:NG": _spread(0.9, 3), "0:+1:B": _spread(0.3, 3)}
    row = _check(success, time={"100:0:REF": FAST, "50:-5:NG": FAST, "0:+1:B": SLOW}).loc[2]
    assert row["verdict"] == "inconclusive" and row["p_support"] > 0.3


def test_claim_2_every_cell_worse_is_contradicted() -> None:
    success = {"100:0:REF": _spread(0.8, 3), "50:-5:NG": _spread(0.3, 3), "0:+1:B": _spread(0.1, 3)}
    assert _check(success).loc[2, "verdict"] == "contradicted"


def test_claim_2_with_one_training_seed_needs_two() -> None:
    row = _check({"100:0:REF": [0.4], "50:-5:NG": [0.9], "0:+1:B": [0.1]}).loc[2]
    assert row["verdict"] == "inconclusive: needs 2 training seeds"
    assert np.isnan(row["p_value"]) and "this run has 1" in row["note"]


def test_claim_2_without_the_reference_says_so() -> None:
    row = _check({"50:-5:NG": _spread(0.3, 3), "0:+1:B": _spread(0.1, 3)}).loc[2]
    assert row["verdict"] == "inconclusive" and "the reference" in row["note"]


def test_claims_2_and_5_without_a_learning_speed_say_why_they_do_not_run() -> None:
    """A reference that never succeeds sets no level, so seeds.csv has no times (NaN): the
    speed half of claims 2 and 5 cannot run, and the note says why, not 'nanx as fast'."""
    success = {"100:0:REF": [0.0, 0.0, 0.0], "50:-5:NG": _spread(0.3, 3), "0:+1:B": _spread(0.1, 3)}
    nan = [float("nan")] * 3
    table = _check(success, time={"100:0:REF": nan, "50:-5:NG": nan, "0:+1:B": nan})
    for claim in (2, 5):
        row = table.loc[claim]
        assert row["verdict"] == "inconclusive" and np.isnan(row["p_value"]) and row["n"] == 0
        assert row["note"] == f"needs {claim_tests.NO_SPEED}"


# ---- claim 3 ---------------------------------------------------------------------------


def test_claim_3_steadier_negative_cells_are_supported_and_shakier_ones_contradicted() -> None:
    steady = {label: _spread(0.5, 5, 0.005) for label in NEGATIVE[1:]}
    supported = _check({"100:0:REF": _spread(0.5, 5, 0.15), **steady}).loc[3]
    assert supported["verdict"] == "supported" and supported["estimate"] < 0
    # To show the reverse, the reference's own variance must be known well: 10 seeds.
    shaky = {label: _spread(0.5, 10, 0.05) for label in NEGATIVE[1:]}
    contradicted = _check({"100:0:REF": _spread(0.5, 10, 0.002), **shaky}).loc[3]
    assert contradicted["verdict"] == "contradicted" and contradicted["estimate"] > 0


def test_claim_3_evaluation_noise_alone_is_not_steadiness() -> None:
    """No seed varies: only binomial noise, small at 0.98 success and large at 0.5. The raw
    variances differ sixfold; after the evaluation variance is taken out, nothing is left."""
    rng = np.random.default_rng(5)
    success = {"100:0:REF": list(rng.binomial(100, 0.5, 5) / 100)}
    success |= {label: list(rng.binomial(100, 0.98, 5) / 100) for label in NEGATIVE[1:]}
    row = _check(success, trials=100).loc[3]
    assert row["verdict"] == "inconclusive" and row["p_support"] > 0.05


@pytest.mark.parametrize("failed_seeds", [1, 2])
def test_claim_3_failed_reference_seeds_cannot_decide_it(failed_seeds: int) -> None:
    """Every cell alike, but one or two of the reference's five seeds failed: their variance
    alone would make the negative cells look steadier. On ranks, a failed run is one large
    deviation however far it fell, so the claim stays undecided; a reference that is wide on
    every seed is still found."""
    rng = np.random.default_rng(3)
    alike = {label: list(np.clip(rng.normal(0.6, 0.04, 5), 0, 1)) for label in NEGATIVE}
    failed = {**alike, "100:0:REF": [0.0] * failed_seeds + alike["100:0:REF"][failed_seeds:]}
    row = _check(failed).loc[3]
    assert row["verdict"] == "inconclusive" and row["p_support"] > 0.05
    wide = {**alike, "100:0:REF": [0.1, 0.3, 0.55, 0.8, 0.95]}
    assert _check(wide).loc[3]["verdict"] == "supported"


def test_claim_3_needs_the_same_test_episodes_in_every_run() -> None:
    seeds, curves = _frames({label: _spread(0.5, 5) for label in NEGATIVE})
    seeds.loc[0, ["test_episodes", "test_successes"]] = [500, 250]
    row = claims.check_claims(seeds, curves, n_permutations=PERMUTATIONS).set_index("claim").loc[3]
    assert row["verdict"] == "inconclusive" and "the same number of test episodes" in row["note"]


@pytest.mark.parametrize("seeds", [5, 6, 9])
def test_claim_3_scale_test_is_the_one_sided_rank_sum_of_deviations_by_hand(seeds: int) -> None:
    """Over leading axes (several studies at once): each run's |value - its cell's median|,
    the median run's zero dropped when the seed count is odd, negative cells pooled against
    the reference, scipy's asymptotic one-sided rank-sum p-values."""
    rng = np.random.default_rng(8)
    scale = rng.normal(0.8, [[0.02], [0.05], [0.1]], size=(4, 3, seeds))  # (study, cell, seed); cell 2: reference
    less, greater = claim_tests.scale_test(scale, negatives=[0, 1], reference=2)
    assert less.shape == greater.shape == (4,)
    for study in range(4):
        deviations = []
        for cell in range(3):
            values = scale[study, cell]
            deviation = sorted(np.abs(values - np.median(values)))
            deviations.append(deviation[1:] if seeds % 2 else deviation)
        pooled, against = deviations[0] + deviations[1], deviations[2]
        for side, found in (("less", less), ("greater", greater)):
            expected = scipy_stats.mannwhitneyu(pooled, against, alternative=side, method="asymptotic").pvalue
            assert found[study] == pytest.approx(expected, rel=1e-12)
    assert (less < greater).all()  # the reference is the widest: the negative cells look steadier


def test_claim_3_needs_five_training_seeds() -> None:
    row = _check({label: _spread(0.5, 4) for label in NEGATIVE}).loc[3]
    assert row["verdict"] == "inconclusive: needs 5 training seeds" and row["min_seeds"] == 5


# ---- claim 4 ---------------------------------------------------------------------------

PEAKED = {"100:0:REF": _spread(0.3, 3), "90:-1:B": _spread(0.5, 3), "50:-1:B": _spread(0.7, 3),
          "0:-1:B": _spread(0.4, 3), "90:-5:NG": _spread(0.6, 3), "50:-5:NG": _spread(0.8, 3),
          "0:-5:NG": _spread(0.5, 3)}


def test_claim_4_a_peak_before_the_most_adverse_cell_is_supported() -> None:
    row = _check(PEAKED).loc[4]
    assert row["verdict"] == "supported"
    # The last step of pressure, averaged over the series: (0.7 - 0.4 + 0.8 - 0.5) / 2.
    assert row["estimate"] == pytest.approx(0.3)
    assert row["n"] == 21 and row["note"].startswith("p per series: ")
    assert "-1:B " in row["note"] and "-5:NG " in row["note"]


def test_claim_4_a_plateau_within_the_margin_counts() -> None:
    # Showing "no better by the margin" takes precision: many test episodes, steady seeds.
    plateau = {**PEAKED, "0:-1:B": _spread(0.7, 3), "0:-5:NG": _spread(0.8, 3)}
    assert _check(plateau, trials=20_000).loc[4, "verdict"] == "supported"
    # Twice the margin above the next cell in both series: the last step still helps.
    beyond = {**PEAKED, "0:-1:B": _spread(0.7 + 2 * claim_tests.PLATEAU_MARGIN, 3),
              "0:-5:NG": _spread(0.8 + 2 * claim_tests.PLATEAU_MARGIN, 3)}
    row = _check(beyond, trials=20_000).loc[4]
    assert row["verdict"] == "contradicted" and row["p_support"] > 0.99


def test_claim_4_averages_the_series_and_reports_each() -> None:
    """One series peaks by 0.3, the other still rises by 0.1: on average the last step loses
    0.1, which the pooled test reads as levelling off; the per-series note shows the split."""
    mixed = {**PEAKED, "0:-5:NG": _spread(0.9, 3)}
    row = _check(mixed, trials=20_000).loc[4]
    assert row["estimate"] == pytest.approx((0.3 - 0.1) / 2)
    per_series = dict(part.split() for part in row["note"].removeprefix("p per series: ").split("; "))
    assert float(per_series["-1:B"]) < 0.01 and float(per_series["-5:NG"]) > 0.5


def test_claim_4_success_still_rising_at_the_most_adverse_setting_is_contradicted() -> None:
    rising = {**PEAKED, "0:-1:B": _spread(0.9, 3), "0:-5:NG": _spread(0.95, 3)}
    row = _check(rising).loc[4]
    assert row["verdict"] == "contradicted"


def test_claim_4_needs_a_negative_series_of_two_cells() -> None:
    row = _check({"100:0:REF": _spread(0.3, 3), "0:-1:B": _spread(0.8, 3), "0:-5:NG": _spread(0.4, 3)}).loc[4]
    assert row["verdict"] == "inconclusive" and "series of 2+ cells" in row["note"]


# ---- claim 5 ---------------------------------------------------------------------------


def test_claim_5_positive_bonuses_worse_and_slower_are_supported() -> None:
    success = {"100:0:REF": _spread(0.6, 3), "0:+1:B": _spread(0.1, 3), "50:+1:NG": _spread(0.2, 3),
               "0:-1:B": _spread(0.6, 3)}
    row = _check(success, time={"100:0:REF": FAST, "0:+1:B": SLOW, "50:+1:NG": SLOW}).loc[5]
    assert row["verdict"] == "supported"
    assert row["estimate"] == pytest.approx(0.15 - 0.6)
    assert "2 of 2 positive cells below" in row["note"]


def test_claim_5_needs_the_positive_cells_slower_too() -> None:
    success = {"100:0:REF": _spread(0.6, 3), "0:+1:B": _spread(0.1, 3), "50:+1:NG": _spread(0.2, 3)}
    row = _check(success, time={"100:0:REF": FAST, "0:+1:B": FAST, "50:+1:NG": FAST}).loc[5]
    assert row["verdict"] == "inconclusive"
    # On average: one positive cell slower by 2200 episodes, the other as fast, still slower.
    row = _check(success, time={"100:0:REF": FAST, "0:+1:B": SLOW, "50:+1:NG": FAST}).loc[5]
    assert row["verdict"] == "supported"


def test_claim_5_seeds_tied_at_the_ceiling_are_no_evidence() -> None:
    """Every reference seed 250 of 250, every positive seed 249 of 250: no sample variance at
    all, so only the binomial floor keeps one episode from counting as a certain loss."""
    success = {"100:0:REF": [1.0] * 3, "0:+1:B": [0.996] * 3, "50:+1:B": [0.996] * 3}
    slow = [3000.0] * 3
    row = _check(success, trials=250, time={"100:0:REF": FAST, "0:+1:B": slow, "50:+1:B": slow}).loc[5]
    assert row["verdict"] == "inconclusive" and 0.01 < row["p_support"] < 0.5


def test_claim_5_a_positive_cell_above_the_reference_is_contradicted() -> None:
    success = {"100:0:REF": _spread(0.2, 3), "0:+1:B": _spread(0.7, 3), "50:+1:NG": _spread(0.1, 3)}
    assert _check(success).loc[5, "verdict"] == "contradicted"


# ---- data handling -----------------------------------------------------------------------


def test_claims_are_the_same_for_the_same_seed_whatever_the_row_order() -> None:
    seeds, curves = _frames(PEAKED)
    first = claims.check_claims(seeds, curves, seed=3, n_permutations=PERMUTATIONS)
    again = claims.check_claims(seeds.iloc[::-1], curves.iloc[::-1], seed=3, n_permutations=PERMUTATIONS)
    pd.testing.assert_frame_equal(first, again)


def test_the_speed_resolution_is_the_widest_gap_between_evaluation_points() -> None:
    seeds, curves = _frames({"100:0:REF": [0.5, 0.6]})
    assert claim_data.study_arrays(seeds, curves).resolution == SPACING


def test_bad_input_is_refused_with_its_reason() -> None:
    seeds, curves = _frames(PEAKED)
    with pytest.raises(UserError, match="test_successes"):
        claims.check_claims(seeds.drop(columns="test_successes"), curves)
    with pytest.raises(UserError, match="test_successes <= test_episodes"):
        claims.check_claims(seeds.assign(test_successes=TRIALS + 1), curves)
    with pytest.raises(UserError, match="more than one row"):
        claims.check_claims(pd.concat([seeds, seeds.iloc[:1]]), curves)
    with pytest.raises(UserError, match="n_permutations"):
        claims.check_claims(seeds, curves, n_permutations=0)


def test_runs_with_no_spread_at_all_leave_the_claims_inconclusive_not_failing() -> None:
    """Every seed of every cell at 0 success, one curve point each (a first epoch, or a task
    nothing learns): no comparison has a variance, so none has a p-value."""
    seeds, curves = _frames({"100:0:REF": [0.0] * 3, "50:-5:NG": [0.0] * 3, "0:-1:B": [0.0] * 3,
                             "0:+1:B": [0.0] * 3})
    curves = curves.drop_duplicates(["cell", "train_seed"])
    table = claims.check_claims(seeds, curves, n_permutations=PERMUTATIONS).set_index("claim")
    assert (table.loc[[2, 4, 5], "verdict"] == "inconclusive").all(), table["verdict"].to_dict()
    assert np.isnan(table.loc[2, "p_value"])
    assert "no cell could be compared" in table.loc[2, "note"]


def test_claim_one_does_not_depend_on_float_noise_or_the_csv_rounding():
    """Areas are means of k/n successes: cells often hold equal values, whose means may differ
    by summation order alone. The p-value must be the same for the exact areas, for the areas
    as seeds.csv stores them (6 decimals), and for the areas times (1 + 1e-15)."""
    import dataclasses

    from bonus_her.analysis import simulate

    data = simulate.draw_studies(simulate.SHAPES["study"], simulate.effect_scenario(1, 1.0), 40,
                                 np.random.default_rng(1))
    exact = claim_tests.claim_pressure(data, 999, 0)
    for auc in (np.round(data.auc, 6), data.auc * (1 + 1e-15)):
        again = claim_tests.claim_pressure(dataclasses.replace(data, auc=auc), 999, 0)
        np.testing.assert_array_equal(again.p_support, exact.p_support)
        np.testing.assert_array_equal(again.p_contradict, exact.p_contradict)


# ---- the table and the verdict rule, beyond one claim --------------------------------------


def _holm_by_hand(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down: the k-th smallest of m times (m - k + 1), kept non-decreasing, at most 1."""
    order = sorted(range(len(p_values)), key=lambda i: p_values[i])
    adjusted, running = [0.0] * len(p_values), 0.0
    for step, i in enumerate(order):
        running = max(running, min(1.0, (len(p_values) - step) * p_values[i]))
        adjusted[i] = running
    return adjusted


def test_claims_table_holds_every_claims_method_and_both_sides_when_all_five_run() -> None:
    """Five seeds, negative series of 2+ cells and positive cells: every test runs, so every
    p-value column is a number, the two-sided one from the table's own one-sided ones."""
    success = {**{label: _spread(values[1], 5) for label, values in PEAKED.items()},
               "0:+1:B": _spread(0.2, 5), "50:+1:NG": _spread(0.3, 5)}
    table = claims.check_claims(*_frames(success), n_permutations=PERMUTATIONS)
    assert table["method"].tolist() == [claim.method for claim in claims.CLAIMS]
    assert table[["p_support", "p_contradict", "p_value", "p_adjusted"]].notna().all().all()
    two_sided = np.minimum(1.0, 2 * np.minimum(table["p_support"], table["p_contradict"]))
    np.testing.assert_allclose(table["p_value"], two_sided)
    np.testing.assert_allclose(table["p_adjusted"], _holm_by_hand(table["p_value"].tolist()))


def test_the_two_sided_p_value_is_at_most_one() -> None:
    """Equal areas everywhere: every permutation ties with the observed trend, so both
    one-sided p-values are 1 and twice their minimum, 2, is capped."""
    row = _check(dict.fromkeys(NEGATIVE, [0.5])).loc[1]
    assert row["p_support"] == row["p_contradict"] == 1.0
    assert row["p_value"] == 1.0
    assert claims.two_sided(np.array([0.8, 0.3]), np.array([0.9, 0.7])).tolist() == [1.0, 0.6]


def test_an_adjusted_p_value_of_exactly_alpha_is_significant() -> None:
    # Only one test ran, so Holm leaves 2 x 0.025 = ALPHA (exact in binary) as it is.
    results = [claim_data.ClaimTest(np.array(0.0), np.array(0.025), np.array(0.975))]
    results += [claim_data.not_run((), 2, short=True) for _ in range(4)]
    _, adjusted, codes = claims.verdict_codes(results)
    assert adjusted[0] == claim_data.ALPHA
    assert codes.tolist() == [1, 0, 0, 0, 0]


def test_a_batch_of_studies_gets_each_studys_own_verdicts() -> None:
    """Three studies at once (as simulate runs them): the claims are the last axis."""
    p_support = np.array([[0.001, 0.99, 0.012, 0.3, 0.5],
                          [0.3, 0.3, 0.3, 0.3, 0.3],
                          [0.999, 0.004, 0.988, 0.7, 0.0001]])
    results = [claim_data.ClaimTest(np.zeros(3), p_support[:, claim], 1 - p_support[:, claim]) for claim in range(5)]
    p_values, adjusted, codes = claims.verdict_codes(results)
    assert p_values.shape == adjusted.shape == codes.shape == (3, 5)
    for study in range(3):
        two_sided = [min(1.0, 2 * min(p, 1 - p)) for p in p_support[study]]
        np.testing.assert_allclose(p_values[study], two_sided)
        np.testing.assert_allclose(adjusted[study], _holm_by_hand(two_sided))
    # Study 0: Holm gives 5 x 0.002 = 0.01, then 4 x 0.02 = 0.08: one claim, on its support side.
    # Study 2: 5 x 0.0002, 4 x 0.002, 3 x 0.008, 2 x 0.024 = 0.048: four, each on its smaller side.
    assert codes.tolist() == [[1, 0, 0, 0, 0], [0, 0, 0, 0, 0], [-1, 1, -1, 0, 1]]


def test_claims_table_draws_claim_1s_permutations_from_the_given_seed_and_0_by_default() -> None:
    """analysis_tables calls check_claims without a seed: its claims.csv is seed 0's."""
    auc = dict(zip(NEGATIVE, ([0.5], [0.2], [0.7], [0.4], [0.6], [0.3], [0.55], [0.45])))
    seeds, curves = _frames(dict.fromkeys(NEGATIVE, [0.5]), auc=auc)
    data = claim_data.study_arrays(seeds, curves)
    expected = {seed: float(claim_tests.claim_pressure(data, PERMUTATIONS, seed).p_support) for seed in (0, 7)}
    assert expected[0] != expected[7]  # else this data could not tell the seeds apart
    default = claims.check_claims(seeds, curves, n_permutations=PERMUTATIONS)
    assert default.loc[0, "p_support"] == expected[0]
    assert claims.check_claims(seeds, curves, seed=7, n_permutations=PERMUTATIONS).loc[0, "p_support"] == expected[7]


def test_a_single_permutation_is_allowed() -> None:
    # With one permutation a one-sided p-value is (1 + 0) / 2 or (1 + 1) / 2.
    auc = {label: [0.1 * index] for index, label in enumerate(NEGATIVE)}
    seeds, curves = _frames(dict.fromkeys(NEGATIVE, [0.5]), auc=auc)
    row = claims.check_claims(seeds, curves, n_permutations=1).set_index("claim").loc[1]
    assert row["p_support"] in (0.5, 1.0) and row["p_contradict"] in (0.5, 1.0)


# ---- notes ---------------------------------------------------------------------------------


def test_claim_1_realised_note_is_over_the_claim_1_cells_only_and_three_suffice() -> None:
    """The reference and two negative cells (three seeds: enough arrangements); a cell with a
    bonus of 0 and a positive cell take no part, whatever their areas."""
    three = {"100:0:REF": [0.2, 0.3, 0.1], "50:-1:B": [0.5, 0.4, 0.6], "0:-1:B": [0.3, 0.35, 0.4]}
    realised = {"100:0:REF": 0.0, "50:-1:B": 0.3, "0:-1:B": 0.9, "50:0:B": 0.0, "0:+1:B": -1.0}
    auc = {**three, "50:0:B": [0.9, 0.9, 0.9], "0:+1:B": [0.95, 0.95, 0.95]}
    row = _check({label: [0.5] * 3 for label in auc}, auc=auc, realised=realised).loc[1]
    # Realised pressure ranks 1, 2, 3; mean areas 0.2, 0.5, 0.35 rank 1, 3, 2: rho = 1 - 6 x 2 / (3 x 8).
    assert row["note"] == "realised pressure: rho = 0.500 (descriptive)"


def test_claim_1_realised_note_is_left_out_when_a_runs_pressure_is_unknown() -> None:
    # aggregate.realised_pressure is NaN for a run with no training steps.
    auc = {label: [0.1 * index] for index, label in enumerate(NEGATIVE)}
    realised = {label: float(index) for index, label in enumerate(NEGATIVE)} | {"0:-5:NG": float("nan")}
    row = _check(dict.fromkeys(NEGATIVE, [0.5]), auc=auc, realised=realised).loc[1]
    assert row["verdict"] == "supported" and row["note"] == ""


def test_claim_5_note_counts_only_the_cells_strictly_below_the_reference() -> None:
    # One positive cell below, one tied with the reference seed for seed, one above.
    success = {"100:0:REF": _spread(0.5, 3), "0:+1:B": _spread(0.3, 3), "50:+1:B": _spread(0.5, 3),
               "90:+1:NG": _spread(0.7, 3)}
    assert _check(success).loc[5, "note"] == "1 of 3 positive cells below the reference"
