"""The report's Results text from the run: claims' verdicts or why not tested, each bonus cell
against the reference seed by seed, and the per-seed table."""

from __future__ import annotations

import numpy as np
import pandas as pd

from bonus_her.report import findings

NOT_TESTED = "needs 8 training seeds per cell; this run has 4"


def _claims(rows: list[dict]) -> pd.DataFrame:
    base = {"estimate": np.nan, "p_value": np.nan, "p_adjusted": np.nan, "look": 1, "note": ""}
    return pd.DataFrame([{**base, **row} for row in rows])


def _seeds(success: dict[str, list[float]]) -> pd.DataFrame:
    return pd.DataFrame([{"cell": cell, "train_seed": seed, "test_success": value}
                         for cell, values in success.items() for seed, value in enumerate(values)])


def _table(cells: list[str]) -> pd.DataFrame:
    return pd.DataFrame({"id": range(1, len(cells) + 1), "cell": cells})


def test_claims_give_their_verdict_or_why_they_were_not_tested():
    claims = _claims([
        {"claim": 1, "verdict": "inconclusive: needs 8 training seeds", "note": NOT_TESTED},
        {"claim": 2, "verdict": "contradicted", "estimate": -0.4123, "p_value": 0.0041, "p_adjusted": 0.0123},
        {"claim": 3, "verdict": "inconclusive: needs 16 training seeds", "note": "needs 16 training seeds per cell"},
        {"claim": 4, "verdict": "inconclusive: needs 8 training seeds", "note": NOT_TESTED},
        {"claim": 5, "verdict": "supported", "estimate": 0.25, "p_value": 0.0002, "p_adjusted": 0.0008, "look": 2},
    ])
    assert findings.claim_sentences(claims) == [
        "Claim 2 is contradicted at look 1 (estimate $-$0.412, $p$ = 0.0041, Holm-adjusted 0.012).",
        "Claim 5 is supported at look 2 (estimate +0.250, $p$ = 2.0e-04, Holm-adjusted 8.0e-04).",
        f"Claims 1 and 4 are not tested ({NOT_TESTED}).",
        "Claim 3 is not tested (needs 16 training seeds per cell).",
    ]


def test_each_bonus_cell_against_the_reference_seed_by_seed():
    seeds = _seeds({"0:-10:NG": [0.1, 0.6, 0.2], "100:0:REF": [0.9, 0.5, 0.3], "50:+1:B": [0.1, np.nan, 0.1]})
    compared = findings.versus_reference(seeds)
    assert compared["cell"].tolist() == ["0:-10:NG", "50:+1:B"]
    row = compared.iloc[0]
    assert (row["seeds"], row["beat"]) == (3, 1)
    assert np.isclose(row["mean_difference"], (-0.8 + 0.1 - 0.1) / 3) and np.isclose(row["low"], -0.8)
    assert np.isclose(row["high"], 0.1)
    assert compared.iloc[1]["seeds"] == 2 and compared.iloc[1]["beat"] == 0
    assert findings.cell_sentence(row) == ("0:-10:NG beat the reference on 1 of 3 training seeds; its final test "
                                           "success differs from the reference's by $-$0.267 on average, from "
                                           "$-$0.800 to +0.100.")
    assert findings.versus_reference(_seeds({"0:-10:NG": [0.1]})).empty


def test_the_per_seed_table_numbers_cells_as_the_results_table_and_turns_for_many_seeds():
    seeds = _seeds({"0:-10:NG": [0.092, 0.086], "100:0:REF": [0.908, 0.534]})
    text = findings.per_seed_table(seeds, _table(["0:-10:NG", "100:0:REF"]))
    assert "1: 0:-10:NG & 0.092 & 0.086 \\\\" in text and "2: 100:0:REF & 0.908 & 0.534 \\\\" in text
    many = _seeds({"0:-10:NG": list(np.linspace(0, 1, 16)), "100:0:REF": [0.5] * 16})
    turned = findings.per_seed_table(many, _table(["0:-10:NG", "100:0:REF"]))
    assert "training seed \\textbackslash{} cell & 1: 0:-10:NG & 2: 100:0:REF \\\\" in turned
    assert "15 & 1.000 & 0.500 \\\\" in turned


def test_the_findings_say_so_without_a_reference():
    text = findings.render_findings(_claims([{"claim": 5, "verdict": "not tested", "note": "the run has no "
                                              "positive-bonus cell"}]), _seeds({"0:-10:NG": [0.1]}),
                                    _table(["0:-10:NG"]))
    assert "Claim 5 is not tested (the run has no positive-bonus cell)." in text
    assert "This run has no reference cell (100:0:REF) to compare the bonus cells with." in text
