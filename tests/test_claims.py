"""The abstract's claims as hypothesis tests: made-up runs that must come out supported,
contradicted or inconclusive, the shared verdict rule, and the minimum data of each test."""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from fractions import Fraction

import numpy as np
import output_columns
import pandas as pd
import pytest
from scipy import stats as scipy_stats

from bonus_her.analysis import claim_data, claim_tests, claims, stats
from bonus_her.common.errors import UserError
from bonus_her.study.cells import Cell

PERMUTATIONS = claim_tests.N_PERMUTATIONS  # every sign pattern is enumerated up to 13 seeds
TRIALS = 1000
SEEDS = 10  # enough for a verdict: 2^-10 passes the first Holm step with room
CLAIM_3_SEEDS = 20  # claim 3 flips signs over pairs of seeds: 10 pairs, the same room


def _frames(success: dict[str, Sequence[float]], time: dict[str, Sequence[float]] | None = None,
            auc: dict[str, Sequence[float]] | None = None, trials: int = TRIALS,
            realised: dict[str, float] | None = None) -> pd.DataFrame:
    """seeds.csv of a run: per cell, one success rate per training seed; time (episodes to
    reach half the reference) defaults to 2000, the area to the success rate."""
    seeds = []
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
    return pd.DataFrame(seeds)


def _check(success: dict[str, Sequence[float]], **options: object) -> pd.DataFrame:
    return claims.check_claims(_frames(success, **options), n_permutations=PERMUTATIONS).set_index("claim")


def _spread(centre: float, seeds: int = SEEDS, step: float = 0.01) -> list[float]:
    return [centre + step * (index - (seeds - 1) / 2) for index in range(seeds)]


def _flip_p(d: Sequence[float]) -> float:
    """A one-sided sign-flip p-value by brute force, in exact rational arithmetic on the
    given floats: the share of all 2^n sign patterns of d whose sum reaches the observed one."""
    exact = [Fraction(float(value)) for value in d]
    patterns = list(itertools.product((1, -1), repeat=len(exact)))
    return sum(1 for signs in patterns if sum(s * v for s, v in zip(signs, exact)) >= sum(exact)) / len(patterns)


# Pressure -B(1 - P/100): 0 (REF), 0.1, 0.5, 1, 2.5, 4.5, 5, 10.
NEGATIVE = ("100:0:REF", "90:-1:B", "50:-1:B", "0:-1:B", "50:-5:NG", "10:-5:NG", "0:-5:NG", "0:-10:NG")


def test_claims_have_five_rows_with_the_documented_columns() -> None:
    result = claims.check_claims(_frames(dict.fromkeys(NEGATIVE, [0.5])), n_permutations=PERMUTATIONS)
    assert tuple(result.columns) == output_columns.CLAIMS
    assert result["claim"].tolist() == [1, 2, 3, 4, 5]
    assert (result["n_unit"] == "training runs").all()
    assert result["statement"].str.len().min() > 10 and result["test"].str.len().min() > 10


def test_a_study_without_a_design_is_one_look_at_the_whole_alpha() -> None:
    """The look and its level: one look at 0.05, the verdicts of a plain Holm family, and no
    word of looks in the notes."""
    auc = {label: [0.1 * index] * SEEDS for index, label in enumerate(NEGATIVE)}
    table = _check(dict.fromkeys(NEGATIVE, [0.5] * SEEDS), auc=auc)
    assert (table["look"] == 1).all() and (table["alpha"] == 0.05).all()
    assert not table["note"].str.contains("look").any()
    ran = table["p_value"].notna()
    np.testing.assert_allclose(table.loc[ran, "p_adjusted"], stats.holm(table.loc[ran, "p_value"].to_numpy()))
    assert table.loc[1, "verdict"] == "supported"


def test_the_verdict_follows_the_holm_adjusted_p_value_and_its_side() -> None:
    shape = ()
    results = [
        claim_data.ClaimTest(np.array(0.0), np.array(0.001), np.array(0.999)),  # two-sided 0.002
        claim_data.ClaimTest(np.array(0.0), np.array(0.99), np.array(0.004)),  # 0.008
        claim_data.ClaimTest(np.array(0.0), np.array(0.012), np.array(0.988)),  # 0.024
        claim_data.not_run(shape, 8, short=True),
        claim_data.ClaimTest(np.array(0.0), np.array(0.3), np.array(0.7)),  # 0.6
    ]
    p_values, adjusted, codes = claims.verdict_codes(results)
    np.testing.assert_allclose(p_values[[0, 1, 2, 4]], [0.002, 0.008, 0.024, 0.6])
    # Four tests ran: 4 x 0.002, 3 x 0.008, 2 x 0.024, 1 x 0.6.
    np.testing.assert_allclose(adjusted[[0, 1, 2, 4]], [0.008, 0.024, 0.048, 0.6])
    assert np.isnan(adjusted[3])
    assert codes.tolist() == [1, -1, 1, 0, 0]
    assert claims.verdict_text(0, results[3]) == "inconclusive: needs 8 training seeds"
    assert claims.verdict_text(codes[1], results[1]) == "contradicted"
    assert claims.verdict_text(0, claim_data.not_run(shape, 8, missing="the reference")) == "not tested"


def test_claims_table_p_adjusted_is_holm_over_the_tests_that_ran() -> None:
    """One negative cell: claim 1 (3 pressures) and claim 4 (a series of 2) are not tested and
    leave the family; Holm runs over claims 2, 3 and 5."""
    seeds = CLAIM_3_SEEDS
    success = {"100:0:REF": _spread(0.4, seeds), "50:-5:NG": _spread(0.9, seeds), "0:+1:B": _spread(0.1, seeds)}
    result = _check(success, time={"100:0:REF": _spread(3000, seeds, step=100),
                                   "50:-5:NG": _spread(1000, seeds, step=100), "0:+1:B": _spread(4000, seeds, step=100)})
    ran = result["p_value"].notna()
    assert ran.tolist() == [False, True, True, False, True]
    np.testing.assert_allclose(result.loc[ran, "p_adjusted"], stats.holm(result.loc[ran, "p_value"].to_numpy()))
    assert result.loc[[1, 4], "verdict"].tolist() == ["not tested", "not tested"]


def test_claims_whose_cells_the_run_did_not_train_are_not_tested_and_say_what_they_need() -> None:
    """A run of the reference and positive cells only: claims 1 to 4 compare negative-bonus
    cells it never trained. Their verdict is "not tested", not "inconclusive" (which would
    read as tested without a decision), and the note says what each lacks; claim 5 runs."""
    success = {"100:0:REF": _spread(0.6), "0:+1:B": _spread(0.1), "50:+1:B": _spread(0.2)}
    table = _check(success, time={"100:0:REF": _spread(1000, step=50), "0:+1:B": _spread(3000, step=50),
                                  "50:+1:B": _spread(3000, step=50)})
    assert table["verdict"].tolist() == ["not tested"] * 4 + ["supported"]
    assert table.loc[1, "note"] == ("not tested: needs 3 or more distinct pressures among the negative-bonus cells "
                                    "and the reference")
    assert table.loc[2, "note"] == table.loc[3, "note"] == "not tested: needs the reference and a negative-bonus cell"
    assert table.loc[4, "note"] == "not tested: needs the reference and a negative-bonus series of 2+ cells"
    assert table.loc[[1, 2, 3, 4], "p_value"].isna().all()


# ---- claim 1 ---------------------------------------------------------------------------


def test_claim_1_area_rising_with_pressure_in_every_seed_is_supported() -> None:
    auc = {label: [0.1 * index] * SEEDS for index, label in enumerate(NEGATIVE)}
    row = _check(dict.fromkeys(NEGATIVE, [0.5] * SEEDS), auc=auc).loc[1]
    assert row["estimate"] == pytest.approx(1.0)
    # Every seed's rho is 1: only the observed signs reach their sum, the smallest p-value.
    assert row["p_support"] == 2.0**-SEEDS and row["p_contradict"] == 1.0
    assert row["verdict"] == "supported" and row["n"] == len(NEGATIVE) * SEEDS


def test_claim_1_area_falling_with_pressure_is_contradicted_and_positives_are_ignored() -> None:
    auc = {label: [0.8 - 0.1 * index] * SEEDS for index, label in enumerate(NEGATIVE)}
    success = {**dict.fromkeys(NEGATIVE, [0.5] * SEEDS), "0:+1:B": [0.0] * SEEDS, "50:+1:B": [0.0] * SEEDS}
    row = _check(success, auc={**auc, "0:+1:B": [0.99] * SEEDS, "50:+1:B": [0.99] * SEEDS}).loc[1]
    assert row["verdict"] == "contradicted" and row["estimate"] == pytest.approx(-1.0)
    assert row["n"] == len(NEGATIVE) * SEEDS


def test_claim_1_unrelated_areas_are_inconclusive() -> None:
    rng = np.random.default_rng(4)
    auc = {label: list(rng.random(SEEDS)) for label in NEGATIVE}
    row = _check(dict.fromkeys(NEGATIVE, [0.5] * SEEDS), auc=auc).loc[1]
    assert row["verdict"] == "inconclusive" and min(row["p_support"], row["p_contradict"]) > 0.05


def test_claim_1_a_seed_good_in_every_cell_changes_nothing() -> None:
    """Each seed is its own block: adding a seed's own constant to all its cells' areas (one
    seed better everywhere) leaves every seed's rho, and so the test, as it was."""
    rng = np.random.default_rng(2)
    base = {label: list(rng.random(SEEDS)) for label in NEGATIVE}
    offsets = rng.normal(0, 0.3, SEEDS)
    shifted = {label: [v + offset for v, offset in zip(values, offsets)] for label, values in base.items()}
    plain = _check(dict.fromkeys(NEGATIVE, [0.5] * SEEDS), auc=base).loc[1]
    moved = _check(dict.fromkeys(NEGATIVE, [0.5] * SEEDS), auc=shifted).loc[1]
    for column in ("estimate", "p_support", "p_contradict"):
        assert moved[column] == pytest.approx(plain[column], abs=1e-12), column


def test_claim_1_needs_eight_training_seeds() -> None:
    seeds = 7
    auc = {label: [0.1 * index] * seeds for index, label in enumerate(NEGATIVE)}
    row = _check(dict.fromkeys(NEGATIVE, [0.5] * seeds), auc=auc).loc[1]
    assert row["verdict"] == "inconclusive: needs 8 training seeds" and np.isnan(row["p_value"])
    assert row["min_seeds"] == 8 and row["note"] == "needs 8 training seeds per cell; this run has 7"


def test_claim_1_reports_the_realised_pressure_as_descriptive() -> None:
    auc = {label: [0.1 * index] * SEEDS for index, label in enumerate(NEGATIVE)}
    realised = {label: -0.1 * index for index, label in enumerate(NEGATIVE)}
    note = _check(dict.fromkeys(NEGATIVE, [0.5] * SEEDS), auc=auc, realised=realised).loc[1, "note"]
    assert note == "realised pressure: rho = -1.000 (descriptive)"


def test_claim_1_without_three_distinct_pressures_is_not_tested_and_says_what_it_lacks() -> None:
    row = _check({"100:0:REF": [0.4] * SEEDS, "50:-1:B": [0.6] * SEEDS, "0:+1:B": [0.0] * SEEDS}).loc[1]
    assert row["verdict"] == "not tested" and row["note"].startswith("not tested: needs 3 or more distinct pressures")


# ---- claim 2 ---------------------------------------------------------------------------

FAST = _spread(1000.0, step=40)
SLOW = _spread(3200.0, step=40)


def test_claim_2_negative_cells_better_and_faster_on_average_are_supported() -> None:
    """The mean of two negative cells against the reference, seed by seed. Every cell moves
    alike from seed to seed, so the success contrast is 0.3 on each seed; the speed contrast
    differs per seed (one seed is slower), and its p-value is the share of the 2^10 sign
    patterns of the seeds' log-time gains reaching their sum."""
    success = {"100:0:REF": _spread(0.4), "50:-5:NG": _spread(0.9), "0:-5:NG": _spread(0.5),
               "0:+1:B": _spread(0.3)}
    fast = [*FAST[:-1], 3900.0]  # the last seed of 50:-5:NG is slower than the reference
    time = {"100:0:REF": SLOW, "50:-5:NG": fast, "0:-5:NG": SLOW, "0:+1:B": SLOW}
    row = _check(success, time=time).loc[2]
    assert row["estimate"] == pytest.approx(0.3)
    # The reference's log time minus the mean of the two cells' log times, seed by seed.
    gained = [np.log(slow) - (np.log(quick) + np.log(slow)) / 2 for slow, quick in zip(SLOW, fast)]
    assert 2.0**-SEEDS < _flip_p(gained) < 0.005
    assert row["p_support"] == pytest.approx(max(2.0**-SEEDS, _flip_p(gained)), abs=1e-12)
    assert row["verdict"] == "supported"
    ratio = np.exp(np.mean(gained))
    assert row["n"] == 3 * SEEDS and "strongest cell 50:-5:NG" in row["note"] and f"{ratio:.2f}x as fast" in row["note"]


def test_claim_2_pairs_the_cells_of_each_training_seed() -> None:
    """Seeds differ a lot (0.2 to 0.8) but the negative cell is 0.1 above the reference on
    every one: unpaired, that gain would drown in the seed spread; paired, it is plain."""
    seeds = [0.2, 0.5, 0.8, 0.35, 0.65, 0.3, 0.75, 0.45, 0.25, 0.6]
    success = {"100:0:REF": seeds, "50:-5:NG": [value + 0.1 for value in seeds]}
    row = _check(success, time={"100:0:REF": SLOW, "50:-5:NG": FAST}).loc[2]
    assert row["verdict"] == "supported" and row["estimate"] == pytest.approx(0.1)
    unpaired = scipy_stats.ttest_ind([value + 0.1 for value in seeds], seeds, alternative="greater").pvalue
    assert unpaired > 0.1 and row["p_support"] == 2.0**-SEEDS


def test_claim_2_better_but_not_faster_is_not_supported() -> None:
    """As fast on every seed: every sign pattern of a zero contrast reaches it, p = 1."""
    success = {"100:0:REF": _spread(0.4), "50:-5:NG": _spread(0.9), "0:+1:B": _spread(0.3)}
    row = _check(success, time={"100:0:REF": FAST, "50:-5:NG": FAST, "0:+1:B": SLOW}).loc[2]
    assert row["verdict"] == "inconclusive" and row["p_support"] == 1.0


def test_claim_2_every_cell_worse_is_contradicted() -> None:
    success = {"100:0:REF": _spread(0.8), "50:-5:NG": _spread(0.3), "0:+1:B": _spread(0.1)}
    assert _check(success).loc[2, "verdict"] == "contradicted"


def test_claim_2_with_seven_training_seeds_needs_eight() -> None:
    row = _check({"100:0:REF": _spread(0.4, 7), "50:-5:NG": _spread(0.9, 7), "0:+1:B": _spread(0.1, 7)}).loc[2]
    assert row["verdict"] == "inconclusive: needs 8 training seeds"
    assert np.isnan(row["p_value"]) and "this run has 7" in row["note"]


def test_claim_2_without_the_reference_is_not_tested_and_says_so() -> None:
    row = _check({"50:-5:NG": _spread(0.3), "0:+1:B": _spread(0.1)}).loc[2]
    assert row["verdict"] == "not tested" and row["note"] == "not tested: needs the reference and a negative-bonus cell"


def test_claim_2_p_values_are_sign_flips_where_a_t_test_differs() -> None:
    """Skewed gains: nine seeds a little better, one far worse. The sign flips count the
    patterns (the far-worse seed dominates every sum it is flipped in); the paired t test
    reads a mean and a variance and gives another p-value."""
    reference = _spread(0.4)
    negative = [value + 0.02 for value in reference[:-1]] + [reference[-1] - 0.3]
    row = _check({"100:0:REF": reference, "50:-5:NG": negative}, time={"100:0:REF": SLOW, "50:-5:NG": FAST}).loc[2]
    gain = [round(n * TRIALS) / TRIALS - round(r * TRIALS) / TRIALS for n, r in zip(negative, reference)]
    assert row["p_support"] == pytest.approx(_flip_p(gain), abs=1e-12)
    t_test = scipy_stats.ttest_1samp(gain, 0.0, alternative="greater").pvalue
    assert abs(row["p_support"] - t_test) > 0.1


def test_claims_2_and_5_without_a_learning_speed_say_why_they_do_not_run() -> None:
    """A reference that never succeeds sets no level, so seeds.csv has no times (NaN): the
    speed half of claims 2 and 5 cannot run, and the note says why, not 'nanx as fast'."""
    success = {"100:0:REF": [0.0] * 8, "50:-5:NG": _spread(0.3, 8), "0:+1:B": _spread(0.1, 8)}
    nan = [float("nan")] * 8
    table = _check(success, time={"100:0:REF": nan, "50:-5:NG": nan, "0:+1:B": nan})
    for claim in (2, 5):
        row = table.loc[claim]
        assert row["verdict"] == "not tested" and np.isnan(row["p_value"]) and row["n"] == 0
        assert row["note"] == f"not tested: needs {claim_tests.NO_SPEED}"


# ---- claim 3 ---------------------------------------------------------------------------


def test_claim_3_steadier_negative_cells_are_supported_and_shakier_ones_contradicted() -> None:
    """In every pair of seeds the reference's two runs lie further apart than any negative
    cell's: against each negative cell every pair's rank contrast is positive, p = 2^-10;
    and the reverse with two negative cells, where the Bonferroni over them gives 2 x 2^-10."""
    pairs = CLAIM_3_SEEDS // 2
    steady = {label: _spread(0.5, CLAIM_3_SEEDS, step=0.005) for label in NEGATIVE[1:]}
    supported = _check({"100:0:REF": _spread(0.5, CLAIM_3_SEEDS, step=0.04), **steady}).loc[3]
    assert supported["verdict"] == "supported" and supported["estimate"] < 0
    assert supported["p_support"] == 2.0**-pairs
    shaky = {label: _spread(0.5, CLAIM_3_SEEDS, step=0.03) for label in NEGATIVE[1:3]}
    contradicted = _check({"100:0:REF": _spread(0.5, CLAIM_3_SEEDS, step=0.002), **shaky}).loc[3]
    assert contradicted["verdict"] == "contradicted" and contradicted["estimate"] > 0
    assert contradicted["p_contradict"] == 2 * 2.0**-pairs


def test_claim_3_is_contradicted_by_the_one_negative_cell_that_spreads_more() -> None:
    """One negative cell wider than the reference in every pair of seeds, the other
    steadier: the contradiction is the smaller of the two one-sided p-values, 2^-10, times
    the two cells; the wider one alone decides it."""
    pairs = CLAIM_3_SEEDS // 2
    row = _check({"100:0:REF": _spread(0.5, CLAIM_3_SEEDS, step=0.01),
                  NEGATIVE[1]: _spread(0.5, CLAIM_3_SEEDS, step=0.03),
                  NEGATIVE[2]: _spread(0.5, CLAIM_3_SEEDS, step=0.002)}).loc[3]
    assert row["verdict"] == "contradicted" and row["p_contradict"] == 2 * 2.0**-pairs


def test_claim_3_needs_every_negative_cell_steadier() -> None:
    """Six negative cells steadier than the reference in every pair of seeds, one as wide as
    it: that one's contrast is 0 in every pair, so the claim is not supported."""
    steady = {label: _spread(0.5, CLAIM_3_SEEDS, step=0.005) for label in NEGATIVE[1:-1]}
    wide = _spread(0.5, CLAIM_3_SEEDS, step=0.04)
    row = _check({"100:0:REF": wide, **steady, NEGATIVE[-1]: wide}).loc[3]
    assert row["verdict"] == "inconclusive" and row["p_support"] == 1.0


def test_claim_3_evaluation_noise_alone_is_not_steadiness() -> None:
    """No seed varies: only binomial noise, small at 0.98 success and large at 0.5. The raw
    variances differ sixfold; on the arcsine scale the noise is the same everywhere, so
    nothing is left to tell the cells apart."""
    rng = np.random.default_rng(5)
    success = {"100:0:REF": list(rng.binomial(100, 0.5, CLAIM_3_SEEDS) / 100)}
    success |= {label: list(rng.binomial(100, 0.98, CLAIM_3_SEEDS) / 100) for label in NEGATIVE[1:]}
    row = _check(success, trials=100).loc[3]
    assert row["verdict"] == "inconclusive" and row["p_support"] > 0.05


@pytest.mark.parametrize("failed_seeds", [1, 2])
def test_claim_3_failed_reference_seeds_cannot_decide_it(failed_seeds: int) -> None:
    """Every cell alike, but one or two of the reference's twenty seeds failed: their variance
    alone would make the negative cells look steadier. On ranks, a failed run is one large
    gap however far it fell, so the claim stays undecided; a reference that is wide in
    every pair of seeds is still found."""
    rng = np.random.default_rng(3)
    alike = {label: list(np.clip(rng.normal(0.6, 0.04, CLAIM_3_SEEDS), 0, 1)) for label in NEGATIVE}
    failed = {**alike, "100:0:REF": [0.0] * failed_seeds + alike["100:0:REF"][failed_seeds:]}
    row = _check(failed).loc[3]
    assert row["verdict"] == "inconclusive" and row["p_support"] > 0.05
    wide = {**alike, "100:0:REF": [0.1, 0.8, 0.95, 0.3, 0.2, 0.9, 0.85, 0.05, 0.15, 0.7] * 2}
    assert _check(wide).loc[3]["verdict"] == "supported"


def test_claim_3_needs_the_same_test_episodes_in_every_run() -> None:
    seeds = _frames({label: _spread(0.5, CLAIM_3_SEEDS) for label in NEGATIVE})
    seeds.loc[0, ["test_episodes", "test_successes"]] = [500, 250]
    row = claims.check_claims(seeds, n_permutations=PERMUTATIONS).set_index("claim").loc[3]
    assert row["verdict"] == "not tested"
    assert row["note"] == "not tested: needs the same number of test episodes in every run of the compared cells"


def test_claim_3_needs_sixteen_training_seeds() -> None:
    """Eight pairs of seeds: 2^-8 passes the first Holm step, 2^-7 does not."""
    row = _check({label: _spread(0.5, 15) for label in NEGATIVE}).loc[3]
    assert row["verdict"] == "inconclusive: needs 16 training seeds" and row["min_seeds"] == 16
    assert _check({label: _spread(0.5, 16) for label in NEGATIVE}).loc[3, "n"] == 16 * len(NEGATIVE)


# ---- claim 4 ---------------------------------------------------------------------------

PEAKED = {"100:0:REF": _spread(0.3), "90:-1:B": _spread(0.5), "50:-1:B": _spread(0.7),
          "0:-1:B": _spread(0.4), "90:-5:NG": _spread(0.6), "50:-5:NG": _spread(0.8),
          "0:-5:NG": _spread(0.5)}


def test_claim_4_a_peak_before_the_most_adverse_cell_is_supported() -> None:
    row = _check(PEAKED).loc[4]
    assert row["verdict"] == "supported" and row["p_support"] == 2.0**-SEEDS
    # The last step of pressure, averaged over the series: (0.7 - 0.4 + 0.8 - 0.5) / 2.
    assert row["estimate"] == pytest.approx(0.3)
    assert row["n"] == 7 * SEEDS and row["note"].startswith("p per series: ")
    assert "-1:B " in row["note"] and "-5:NG " in row["note"]


def test_claim_4_a_plateau_within_the_margin_counts() -> None:
    # The most adverse cells level with k on every seed: 0.05 inside the margin.
    plateau = {**PEAKED, "0:-1:B": _spread(0.7), "0:-5:NG": _spread(0.8)}
    assert _check(plateau).loc[4, "verdict"] == "supported"
    # Twice the margin above the next cell in both series: the last step still helps.
    beyond = {**PEAKED, "0:-1:B": _spread(0.7 + 2 * claim_tests.PLATEAU_MARGIN),
              "0:-5:NG": _spread(0.8 + 2 * claim_tests.PLATEAU_MARGIN)}
    row = _check(beyond).loc[4]
    assert row["verdict"] == "contradicted" and row["p_support"] == 1.0


def test_claim_4_a_last_step_that_gains_less_than_the_margin_is_supported_not_contradicted() -> None:
    """k beats the reference by 0.20 and the most adverse cell beats k by 0.03 on every seed,
    with a little seed noise: the claim holds by its own margin (the most adverse cell does
    not beat k by 0.05). Its contradiction is the complement of its support, so it must not
    read "contradicted"; with 13 seeds it is supported."""
    rng = np.random.default_rng(31)
    seeds = 13
    noise = {label: rng.normal(0, 0.004, seeds) for label in ("100:0:REF", "50:-10:NG", "0:-10:NG")}
    success = {"100:0:REF": list(0.40 + noise["100:0:REF"]), "50:-10:NG": list(0.60 + noise["50:-10:NG"]),
               "0:-10:NG": list(0.63 + noise["0:-10:NG"])}
    row = _check(success).loc[4]
    assert row["verdict"] == "supported"
    assert row["p_contradict"] == 1.0 and row["p_support"] == 2.0**-seeds


def test_claim_4_averages_the_series_and_reports_each() -> None:
    """One series peaks by 0.3, the other still rises by 0.1: on average the last step loses
    0.1, which the pooled test reads as levelling off; the per-series note shows the split."""
    mixed = {**PEAKED, "0:-5:NG": _spread(0.9)}
    row = _check(mixed).loc[4]
    assert row["estimate"] == pytest.approx((0.3 - 0.1) / 2)
    per_series = dict(part.split() for part in row["note"].removeprefix("p per series: ").split("; "))
    assert float(per_series["-1:B"]) < 0.01 and float(per_series["-5:NG"]) > 0.5


def test_claim_4_success_still_rising_at_the_most_adverse_setting_is_contradicted() -> None:
    rising = {**PEAKED, "0:-1:B": _spread(0.9), "0:-5:NG": _spread(0.95)}
    row = _check(rising).loc[4]
    assert row["verdict"] == "contradicted"


def test_claim_4_k_below_the_reference_is_contradicted() -> None:
    """The other half of the complement: the series' second most adverse cell does not beat
    the reference (it loses 0.1 on every seed), although the series levels off."""
    below = {**PEAKED, "50:-1:B": _spread(0.2), "0:-1:B": _spread(0.2), "50:-5:NG": _spread(0.2),
             "0:-5:NG": _spread(0.2)}
    row = _check(below).loc[4]
    assert row["verdict"] == "contradicted" and row["p_contradict"] == 2 * 2.0**-SEEDS


def test_claim_4_needs_a_negative_series_of_two_cells() -> None:
    row = _check({"100:0:REF": _spread(0.3), "0:-1:B": _spread(0.8), "0:-5:NG": _spread(0.4)}).loc[4]
    assert row["verdict"] == "not tested" and "series of 2+ cells" in row["note"]


# ---- claim 5 ---------------------------------------------------------------------------


def test_claim_5_positive_bonuses_worse_and_slower_are_supported() -> None:
    success = {"100:0:REF": _spread(0.6), "0:+1:B": _spread(0.1), "50:+1:NG": _spread(0.2),
               "0:-1:B": _spread(0.6)}
    row = _check(success, time={"100:0:REF": FAST, "0:+1:B": SLOW, "50:+1:NG": SLOW}).loc[5]
    assert row["verdict"] == "supported"
    assert row["estimate"] == pytest.approx(0.15 - 0.6)
    assert "2 of 2 positive cells below" in row["note"]


def test_claim_5_needs_the_positive_cells_slower_too() -> None:
    success = {"100:0:REF": _spread(0.6), "0:+1:B": _spread(0.1), "50:+1:NG": _spread(0.2)}
    row = _check(success, time={"100:0:REF": FAST, "0:+1:B": FAST, "50:+1:NG": FAST}).loc[5]
    assert row["verdict"] == "inconclusive"
    # On average: one positive cell slower by 2200 episodes, the other as fast, still slower.
    row = _check(success, time={"100:0:REF": FAST, "0:+1:B": SLOW, "50:+1:NG": FAST}).loc[5]
    assert row["verdict"] == "supported"


def test_claim_5_seeds_tied_with_the_reference_are_no_evidence() -> None:
    """Every seed of every cell at 250 of 250: the success contrast is 0 on every seed, which
    every sign pattern reaches (p = 1), so slower alone does not support the claim."""
    success = {"100:0:REF": [1.0] * SEEDS, "0:+1:B": [1.0] * SEEDS, "50:+1:B": [1.0] * SEEDS}
    row = _check(success, trials=250, time={"100:0:REF": FAST, "0:+1:B": SLOW, "50:+1:B": SLOW}).loc[5]
    assert row["verdict"] == "inconclusive" and row["p_support"] == 1.0


def test_claim_5_a_positive_cell_above_the_reference_is_contradicted() -> None:
    success = {"100:0:REF": _spread(0.2), "0:+1:B": _spread(0.7), "50:+1:NG": _spread(0.1)}
    assert _check(success).loc[5, "verdict"] == "contradicted"


# ---- data handling -----------------------------------------------------------------------


def test_claims_are_the_same_for_the_same_seed_whatever_the_row_order() -> None:
    seeds = _frames(PEAKED)
    first = claims.check_claims(seeds, seed=3, n_permutations=PERMUTATIONS)
    again = claims.check_claims(seeds.iloc[::-1], seed=3, n_permutations=PERMUTATIONS)
    pd.testing.assert_frame_equal(first, again)


def test_bad_input_is_refused_with_its_reason() -> None:
    seeds = _frames(PEAKED)
    with pytest.raises(UserError, match="test_successes"):
        claims.check_claims(seeds.drop(columns="test_successes"))
    with pytest.raises(UserError, match="test_successes <= test_episodes"):
        claims.check_claims(seeds.assign(test_successes=TRIALS + 1))
    with pytest.raises(UserError, match="more than one row"):
        claims.check_claims(pd.concat([seeds, seeds.iloc[:1]]))
    with pytest.raises(UserError, match="n_permutations"):
        claims.check_claims(seeds, n_permutations=0)


def test_runs_with_no_spread_at_all_leave_the_claims_inconclusive_not_failing() -> None:
    """Every seed of every cell at 0 success and 0 area (a first epoch, or a task nothing
    learns): every contrast and every seed's trend is 0, which every sign pattern reaches,
    so each tested claim has p = 1 and no verdict."""
    seeds = _frames({"100:0:REF": [0.0] * CLAIM_3_SEEDS, "50:-5:NG": [0.0] * CLAIM_3_SEEDS,
                     "0:-1:B": [0.0] * CLAIM_3_SEEDS, "0:+1:B": [0.0] * CLAIM_3_SEEDS})
    table = claims.check_claims(seeds, n_permutations=PERMUTATIONS).set_index("claim")
    assert table["verdict"].tolist() == ["inconclusive"] * 3 + ["not tested", "inconclusive"]
    assert (table.loc[[1, 2, 3, 5], "p_value"] == 1.0).all()


def test_claim_one_does_not_depend_on_float_noise_or_the_csv_rounding():
    """Areas are means of k/n successes: cells often hold equal values, whose means may differ
    by summation order alone. The p-value must be the same for the exact areas, for the areas
    as seeds.csv stores them (6 decimals), and for the areas times (1 + 1e-15)."""
    import dataclasses

    from bonus_her.planning import simulate

    data = simulate.draw_studies(simulate.SHAPES["study"], simulate.effect_scenario(1, 1.0), 40,
                                 np.random.default_rng(1))
    flips = claim_tests.Flips(999, 0)
    exact = claim_tests.claim_pressure(data, flips)
    for auc in (np.round(data.auc, 6), data.auc * (1 + 1e-15)):
        again = claim_tests.claim_pressure(dataclasses.replace(data, auc=auc), flips)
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
    """Twenty seeds, negative series of 2+ cells and positive cells: every test runs, so
    every p-value column is a number, the two-sided one from the table's own one-sided ones."""
    centres = {label: float(np.mean(values)) for label, values in PEAKED.items()} | {"0:+1:B": 0.2, "50:+1:NG": 0.3}
    success = {label: _spread(centre, CLAIM_3_SEEDS) for label, centre in centres.items()}
    table = claims.check_claims(_frames(success), n_permutations=PERMUTATIONS)
    assert table["method"].tolist() == [claim.method for claim in claims.CLAIMS]
    assert table[["p_support", "p_contradict", "p_value", "p_adjusted"]].notna().all().all()
    two_sided = np.minimum(1.0, 2 * np.minimum(table["p_support"], table["p_contradict"]))
    np.testing.assert_allclose(table["p_value"], two_sided)
    np.testing.assert_allclose(table["p_adjusted"], _holm_by_hand(table["p_value"].tolist()))


def test_the_two_sided_p_value_is_at_most_one() -> None:
    """Equal areas everywhere: every seed's trend is 0, which every sign pattern reaches, so
    both one-sided p-values are 1 and twice their minimum, 2, is capped."""
    row = _check(dict.fromkeys(NEGATIVE, [0.5] * SEEDS)).loc[1]
    assert row["p_support"] == row["p_contradict"] == 1.0
    assert row["p_value"] == 1.0
    assert claims.two_sided(np.array([0.8, 0.3]), np.array([0.9, 0.7])).tolist() == [1.0, 0.6]


def test_an_adjusted_p_value_of_exactly_alpha_is_significant() -> None:
    # Only one test ran, so Holm leaves 2 x 0.025 = ALPHA (exact in binary) as it is.
    results = [claim_data.ClaimTest(np.array(0.0), np.array(0.025), np.array(0.975))]
    results += [claim_data.not_run((), 8, short=True) for _ in range(4)]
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


def test_claims_table_draws_its_random_sign_patterns_from_the_given_seed_and_0_by_default() -> None:
    """analysis_tables calls check_claims without a seed: its claims.csv is seed 0's. With 99
    patterns, fewer than 2^10, every test draws random ones."""
    rng = np.random.default_rng(8)
    seeds = _frames(dict.fromkeys(NEGATIVE, [0.5] * SEEDS), auc={label: list(rng.random(SEEDS)) for label in NEGATIVE})
    data = claim_data.study_arrays(seeds)
    expected = {seed: float(claim_tests.claim_pressure(data, claim_tests.Flips(99, seed)).p_support) for seed in (0, 7)}
    assert expected[0] != expected[7]  # else this data could not tell the seeds apart
    assert claims.check_claims(seeds, n_permutations=99).loc[0, "p_support"] == expected[0]
    assert claims.check_claims(seeds, seed=7, n_permutations=99).loc[0, "p_support"] == expected[7]


def test_a_single_permutation_is_allowed() -> None:
    # With one random pattern a one-sided p-value is (1 + 0) / 2 or (1 + 1) / 2.
    auc = {label: [0.1 * index] * SEEDS for index, label in enumerate(NEGATIVE)}
    seeds = _frames(dict.fromkeys(NEGATIVE, [0.5] * SEEDS), auc=auc)
    row = claims.check_claims(seeds, n_permutations=1).set_index("claim").loc[1]
    assert row["p_support"] in (0.5, 1.0) and row["p_contradict"] in (0.5, 1.0)


# ---- notes ---------------------------------------------------------------------------------


def test_claim_1_realised_note_is_over_the_claim_1_cells_only_and_three_suffice() -> None:
    """The reference and two negative cells (three distinct pressures); a cell with a bonus of
    0 and a positive cell take no part, whatever their areas."""
    three = {"100:0:REF": _spread(0.2), "50:-1:B": _spread(0.5), "0:-1:B": _spread(0.35)}
    realised = {"100:0:REF": 0.0, "50:-1:B": 0.3, "0:-1:B": 0.9, "50:0:B": 0.0, "0:+1:B": -1.0}
    auc = {**three, "50:0:B": [0.9] * SEEDS, "0:+1:B": [0.95] * SEEDS}
    row = _check({label: [0.5] * SEEDS for label in auc}, auc=auc, realised=realised).loc[1]
    # Realised pressure ranks 1, 2, 3; mean areas 0.2, 0.5, 0.35 rank 1, 3, 2: rho = 1 - 6 x 2 / (3 x 8).
    assert row["note"] == "realised pressure: rho = 0.500 (descriptive)"


def test_claim_1_realised_note_is_left_out_when_a_runs_pressure_is_unknown() -> None:
    # aggregate.realised_pressure is NaN for a run with no training steps.
    auc = {label: [0.1 * index] * SEEDS for index, label in enumerate(NEGATIVE)}
    realised = {label: float(index) for index, label in enumerate(NEGATIVE)} | {"0:-5:NG": float("nan")}
    row = _check(dict.fromkeys(NEGATIVE, [0.5] * SEEDS), auc=auc, realised=realised).loc[1]
    assert row["verdict"] == "supported" and row["note"] == ""


def test_claim_5_note_counts_only_the_cells_strictly_below_the_reference() -> None:
    # One positive cell below, one tied with the reference seed for seed, one above.
    success = {"100:0:REF": _spread(0.5), "0:+1:B": _spread(0.3), "50:+1:B": _spread(0.5),
               "90:+1:NG": _spread(0.7)}
    assert _check(success).loc[5, "note"] == "1 of 3 positive cells below the reference"
