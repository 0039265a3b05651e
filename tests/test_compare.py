"""The run beside the paper: outer join on cells, statuses found from the data, differences."""

from __future__ import annotations

import csv
from importlib import resources

import numpy as np
import pandas as pd
import pytest

from bonus_her import compare
from bonus_her.cells import Cell
from bonus_her.errors import UserError


def _grid_cells() -> list[Cell]:
    text = resources.files("bonus_her").joinpath("data/paper_grid.csv").read_text()
    return [Cell(int(p), int(row["bonus"]), row["stage"])
            for row in csv.DictReader(text.splitlines()) for p in row["probabilities"].split()]


def _table(cells: list[Cell], offset: float = 0.0) -> pd.DataFrame:
    """A run table whose metrics are the paper's plus offset (made up where the paper has none)."""
    paper = compare.load_paper_results().set_index("cell")
    rows = []
    for index, cell in enumerate(cells, start=1):
        known = cell.label in paper.index
        rows.append({
            "id": index, "cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage,
            "test_reward_mean": (paper.loc[cell.label, "test_reward"] if known else -40.0) + offset,
            "test_success_mean": (paper.loc[cell.label, "test_success_rate"] if known else 0.5) + offset,
            "train_reward": (paper.loc[cell.label, "train_reward"] if known else -90.0) + offset,
            "train_success": (paper.loc[cell.label, "train_success_rate"] if known else 0.2) + offset,
        })
    return pd.DataFrame(rows)


def test_paper_results_load_with_cell_labels() -> None:
    paper = compare.load_paper_results()
    assert len(paper) == 75
    assert paper["cell"].is_unique
    assert {"0:+1:B", "50:-5:NG", "100:0:REF", "0:+10:G"} <= set(paper["cell"])
    assert "90:-1:B" not in set(paper["cell"])


def test_the_five_suspicious_rows_are_found_from_the_numbers() -> None:
    paper = compare.load_paper_results()
    assert sorted(paper.loc[compare.suspicious_rows(paper), "id"]) == [4, 5, 6, 17, 18]


def test_rows_sharing_only_part_of_the_key_are_not_suspicious() -> None:
    paper = pd.DataFrame({
        "test_reward": [-30.0, -30.0, -30.0, -31.0],
        "test_success_rate": [0.5, 0.5, 0.5, 0.5],
        "train_success_rate": [0.2, 0.2, 0.3, 0.2],
    })
    assert compare.suspicious_rows(paper).tolist() == [True, True, False, False]


def test_full_grid_comparison_statuses() -> None:
    comparison = compare.build_comparison(_table(_grid_cells()), compare.load_paper_results())
    assert len(comparison) == 76
    assert list(comparison.columns) == list(compare.COMPARISON_COLUMNS)
    assert comparison["status"].value_counts().to_dict() == {"reported": 70, "suspicious": 5, "not reported": 1}
    missing = comparison[comparison["status"] == "not reported"]
    assert missing["cell"].tolist() == ["90:-1:B"] and missing["paper_id"].isna().all()
    assert sorted(comparison.loc[comparison["status"] == "suspicious", "paper_id"]) == [4, 5, 6, 17, 18]
    # Paper order, with the unreported cell in its place inside its series.
    cells = comparison["cell"].tolist()
    assert cells.index("90:-1:B") == cells.index("80:-1:B") + 1
    assert cells[:2] == ["0:-15:NG", "10:-15:NG"] and cells[-1] == "90:+10:G"


def test_differences_are_reproduced_minus_paper() -> None:
    comparison = compare.build_comparison(_table(_grid_cells(), offset=0.25), compare.load_paper_results())
    reported = comparison[comparison["status"] != "not reported"]
    for metric in compare.METRICS:
        assert np.allclose(reported[f"{metric}_difference"], 0.25)
        assert np.allclose(reported[f"{metric}_reproduced"] - reported[f"{metric}_paper"], 0.25)
    row = comparison.set_index("cell").loc["0:+1:NG"]
    assert row["train_reward_paper"] == 0.0 and row["train_reward_reproduced"] == pytest.approx(0.25)
    assert comparison.loc[comparison["cell"] == "90:-1:B", "test_success_difference"].isna().all()


def test_a_partial_run_leaves_the_other_paper_cells_not_reproduced() -> None:
    cells = [Cell.parse(label) for label in ("0:+1:B", "90:-1:B", "100:0:REF", "50:-15:NG")]
    comparison = compare.build_comparison(_table(cells))
    status = comparison.set_index("cell")["status"]
    assert status["0:+1:B"] == "reported" and status["90:-1:B"] == "not reported"
    assert status["50:-15:NG"] == "suspicious"
    assert (status == "not reproduced").sum() == 75 - 3
    # A suspicious paper row that the run lacks keeps its flag beside the status.
    row = comparison.set_index("cell").loc["70:-15:NG"]
    assert row["status"] == "not reproduced" and bool(row["paper_suspicious"])
    assert np.isnan(row["test_reward_reproduced"]) and np.isnan(row["test_reward_difference"])


def test_labels_are_matched_in_any_spelling() -> None:
    table = _table([Cell.parse("0:+1:B")])
    table["cell"] = ["0:1:B"]
    comparison = compare.build_comparison(table)
    assert comparison.set_index("cell").loc["0:+1:B", "status"] == "reported"
    assert len(comparison) == 75


def test_the_comparison_is_the_same_twice() -> None:
    table = _table(_grid_cells(), offset=0.1)
    pd.testing.assert_frame_equal(compare.build_comparison(table), compare.build_comparison(table))


def test_a_cell_twice_in_the_run_is_refused() -> None:
    table = _table([Cell.parse("0:+1:B")] * 2)
    with pytest.raises(UserError, match=r"0:\+1:B"):
        compare.build_comparison(table)


def test_a_missing_metric_column_is_named() -> None:
    with pytest.raises(UserError, match="train_success"):
        compare.build_comparison(_table(_grid_cells()).drop(columns="train_success"))
