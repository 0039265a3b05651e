"""The abstract's claims as tests: the shared verdict rule, and made-up runs that must come
out supported, contradicted or inconclusive."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from bonus_her import claims
from bonus_her.cells import Cell
from bonus_her.errors import UserError

N_BOOT = 400


def _run(success: dict[str, float], seeds: int = 1, tests: int = 5, noise: float = 0.01,
         seed_noise: dict[str, float] | None = None, auc: dict[str, float] | None = None,
         ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Table, evaluations and curves of a run whose cells test at the given success rates.

    seed_noise: per cell, the spread of training seeds around its rate; auc: the cell's area
    under the learning curve (default: its success rate)."""
    rng = np.random.default_rng(7)
    table, evaluations, curves = [], [], []
    for label, rate in success.items():
        cell = Cell.parse(label)
        columns = {"cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage}
        spread = (seed_noise or {}).get(label, 0.0)
        for train_seed in range(seeds):
            seed_rate = rate + spread * (train_seed - (seeds - 1) / 2)
            for test_seed in range(tests):
                value = float(np.clip(seed_rate + rng.normal(0, noise), 0, 1))
                evaluations.append({**columns, "train_seed": train_seed, "test_seed": 100 + test_seed,
                                    "test_reward": -60 * (1 - value), "test_success_rate": value})
            final = (auc or {}).get(label, rate)
            for epoch in range(1, 5):
                curves.append({**columns, "train_seed": train_seed, "epoch": epoch, "episodes": 200 * epoch,
                               "test_success_rate": final})
        table.append({**columns, "train_seeds": seeds, "test_success_mean": rate,
                      "auc_test_success": (auc or {}).get(label, rate)})
    return pd.DataFrame(table), pd.DataFrame(evaluations), pd.DataFrame(curves)


def _check(success: dict[str, float], **options: object) -> pd.DataFrame:
    table, evaluations, curves = _run(success, **options)
    return claims.check_claims(table, evaluations, curves, seed=0, n_boot=N_BOOT).set_index("claim")


# Pressure -B * (1 - P/100): 0 (REF), 0.1, 0.5, 1, 2.5, 5.
NEGATIVE = ("100:0:REF", "90:-1:B", "50:-1:B", "0:-1:B", "50:-5:NG", "0:-5:NG")


@pytest.mark.parametrize(
    ("claim", "direction", "expected"),
    [(+1, +1, "supported"), (+1, -1, "contradicted"), (-1, -1, "supported"), (-1, +1, "contradicted")],
)
def test_verdict_reads_the_interval_in_the_claimed_direction(claim: int, direction: int, expected: str) -> None:
    low, high = (0.1, 0.3) if direction > 0 else (-0.3, -0.1)
    assert claims.verdict(low, high, claim) == expected


def test_an_interval_touching_or_crossing_zero_is_inconclusive() -> None:
    assert claims.verdict(-0.1, 0.2, +1) == "inconclusive"
    assert claims.verdict(0.0, 0.2, +1) == "inconclusive"
    assert claims.verdict(-0.2, 0.0, -1) == "inconclusive"


def test_missing_data_or_interval_is_inconclusive() -> None:
    assert claims.verdict(0.1, 0.2, +1, enough_data=False) == "inconclusive"
    assert claims.verdict(math.nan, 0.2, +1) == "inconclusive"


def test_claim_1_adversity_that_tracks_the_learning_speed_is_supported() -> None:
    auc = dict(zip(NEGATIVE, (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)))
    row = _check(dict.fromkeys(NEGATIVE, 0.5), auc=auc).loc[1]
    assert row["verdict"] == "supported"
    assert row["estimate"] == pytest.approx(1.0)
    assert row["n"] == len(NEGATIVE) and row["n_unit"] == "cells"


def test_claim_1_learning_slower_under_more_pressure_is_contradicted() -> None:
    auc = dict(zip(NEGATIVE, (0.6, 0.5, 0.4, 0.3, 0.2, 0.1)))
    row = _check(dict.fromkeys(NEGATIVE, 0.5), auc=auc).loc[1]
    assert row["verdict"] == "contradicted" and row["estimate"] == pytest.approx(-1.0)


def test_claim_1_ignores_positive_bonus_cells_and_needs_three_cells() -> None:
    row = _check({"100:0:REF": 0.4, "0:-1:B": 0.6, "0:+1:B": 0.0, "50:+1:B": 0.1}).loc[1]
    assert row["n"] == 2 and row["verdict"] == "inconclusive"
    assert "3 or more" in row["note"]


def test_claim_1_uses_the_table_when_there_are_no_curves() -> None:
    table, evaluations, _ = _run(dict.fromkeys(NEGATIVE, 0.5), auc=dict(zip(NEGATIVE, (0.1, 0.2, 0.3, 0.4, 0.5, 0.6))))
    result = claims.check_claims(table, evaluations, None, n_boot=N_BOOT).set_index("claim")
    assert result.loc[1, "estimate"] == pytest.approx(1.0)


def test_claim_2_a_cell_well_above_the_reference_is_supported() -> None:
    result = _check({"100:0:REF": 0.4, "50:-5:NG": 0.8, "0:+1:B": 0.1})
    row = result.loc[2]
    assert row["verdict"] == "supported"
    assert row["estimate"] == pytest.approx(0.4, abs=0.02)
    assert row["ci_low"] <= row["estimate"] <= row["ci_high"]
    assert row["n"] == 15 and row["n_unit"] == "evaluations"
    assert "50:-5:NG" in row["note"] and "1 training seed" in row["note"]


def test_claim_2_every_cell_below_the_reference_is_contradicted() -> None:
    assert _check({"100:0:REF": 0.7, "50:-5:NG": 0.3, "0:+1:B": 0.1}).loc[2, "verdict"] == "contradicted"


def test_claim_2_without_the_reference_is_inconclusive() -> None:
    row = _check({"50:-5:NG": 0.3, "0:+1:B": 0.1}).loc[2]
    assert row["verdict"] == "inconclusive" and np.isnan(row["estimate"])


def test_claim_3_a_single_training_seed_is_inconclusive() -> None:
    row = _check(dict.fromkeys(NEGATIVE, 0.5), seeds=1).loc[3]
    assert row["verdict"] == "inconclusive"
    assert np.isnan(row["estimate"]) and "training seeds" in row["note"]


def test_claim_3_steadier_negative_cells_are_supported_and_steadier_reference_contradicted() -> None:
    steady = {label: 0.01 for label in NEGATIVE[1:]}
    supported = _check(dict.fromkeys(NEGATIVE, 0.5), seeds=4, noise=0.001,
                       seed_noise={"100:0:REF": 0.2, **steady}).loc[3]
    assert supported["verdict"] == "supported" and supported["estimate"] < 0
    assert supported["n"] == len(NEGATIVE)
    shaky = {label: 0.2 for label in NEGATIVE[1:]}
    contradicted = _check(dict.fromkeys(NEGATIVE, 0.5), seeds=4, noise=0.001,
                          seed_noise={"100:0:REF": 0.01, **shaky}).loc[3]
    assert contradicted["verdict"] == "contradicted" and contradicted["estimate"] > 0


def test_claim_4_a_peak_inside_each_series_is_supported() -> None:
    success = {"100:0:REF": 0.3, "90:-1:B": 0.5, "50:-1:B": 0.7, "0:-1:B": 0.4,
               "90:-5:NG": 0.6, "50:-5:NG": 0.8, "0:-5:NG": 0.5}
    row = _check(success).loc[4]
    assert row["verdict"] == "supported"
    # Series -1:B: 0.7 - max(0.4, 0.3) = 0.3; series -5:NG: 0.8 - max(0.5, 0.3) = 0.3.
    assert row["estimate"] == pytest.approx(0.3, abs=0.02)
    assert row["n"] == 7 and "2 of 2 series" in row["note"]


def test_claim_4_success_still_rising_at_the_most_adverse_setting_is_contradicted() -> None:
    success = {"100:0:REF": 0.3, "90:-1:B": 0.4, "50:-1:B": 0.5, "0:-1:B": 0.8}
    row = _check(success).loc[4]
    assert row["verdict"] == "contradicted"
    assert row["estimate"] == pytest.approx(0.5 - 0.8, abs=0.02)


def test_claim_4_needs_a_negative_series_of_two_cells() -> None:
    row = _check({"100:0:REF": 0.3, "0:-1:B": 0.8, "0:-5:NG": 0.4}).loc[4]
    assert row["verdict"] == "inconclusive" and row["n"] == 0


def test_claim_5_positive_bonuses_below_the_reference_are_supported() -> None:
    row = _check({"100:0:REF": 0.4, "0:+1:B": 0.0, "50:+1:NG": 0.1, "0:-1:B": 0.6}).loc[5]
    assert row["verdict"] == "supported"
    assert row["estimate"] == pytest.approx(0.05 - 0.4, abs=0.02)
    assert row["n"] == 15 and "2 of 2 cells below" in row["note"]


def test_claim_5_positive_bonuses_above_the_reference_are_contradicted() -> None:
    row = _check({"100:0:REF": 0.2, "0:+1:B": 0.6, "50:+1:NG": 0.5}).loc[5]
    assert row["verdict"] == "contradicted"


def test_claim_5_equal_to_the_reference_is_inconclusive() -> None:
    row = _check({"100:0:REF": 0.4, "0:+1:B": 0.4, "50:+1:NG": 0.4}, noise=0.05).loc[5]
    assert row["verdict"] == "inconclusive"


def test_claims_have_five_rows_with_the_documented_columns() -> None:
    table, evaluations, curves = _run(dict.fromkeys(NEGATIVE, 0.5))
    result = claims.check_claims(table, evaluations, curves, n_boot=N_BOOT)
    assert list(result.columns) == list(claims.CLAIM_COLUMNS)
    assert result["claim"].tolist() == [1, 2, 3, 4, 5]
    assert set(result["verdict"]) <= set(claims.VERDICTS)
    assert result["statement"].str.len().min() > 10 and result["test"].str.len().min() > 10


def test_claims_are_the_same_for_the_same_seed_whatever_the_row_order() -> None:
    success = {"100:0:REF": 0.4, "90:-1:B": 0.5, "50:-1:B": 0.7, "0:-1:B": 0.4, "0:+1:B": 0.1}
    table, evaluations, curves = _run(success, seeds=2)
    first = claims.check_claims(table, evaluations, curves, seed=3, n_boot=N_BOOT)
    again = claims.check_claims(table, evaluations.iloc[::-1], curves, seed=3, n_boot=N_BOOT)
    pd.testing.assert_frame_equal(first, again)
    other = claims.check_claims(table, evaluations, curves, seed=4, n_boot=N_BOOT)
    pd.testing.assert_series_equal(first["estimate"], other["estimate"])
    assert not first[["ci_low", "ci_high"]].equals(other[["ci_low", "ci_high"]])


def test_missing_evaluation_columns_are_named() -> None:
    table, evaluations, curves = _run(dict.fromkeys(NEGATIVE, 0.5))
    with pytest.raises(UserError, match="test_success_rate"):
        claims.check_claims(table, evaluations.drop(columns="test_success_rate"), curves)
