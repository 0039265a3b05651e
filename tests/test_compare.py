"""The run beside the paper: the run's cells matched to the paper's, statuses found from the data, differences."""

from __future__ import annotations

import csv
from importlib import resources
from pathlib import Path

import numpy as np
import output_columns
import pandas as pd
import pytest

from bonus_her.analysis import compare
from bonus_her.common.errors import UserError
from bonus_her.common.frames import write_csv
from bonus_her.study.cells import Cell, signed_bonus


def _grid_cells() -> list[Cell]:
    text = resources.files("bonus_her").joinpath("data/paper_grid.csv").read_text()
    return [Cell(int(p), int(row["bonus"]), row["stage"])
            for row in csv.DictReader(text.splitlines()) for p in row["probabilities"].split()]


def _table(cells: list[Cell], offset: float = 0.0, **protocol: object) -> pd.DataFrame:
    """A run table whose metrics are the paper's plus offset (made up where the paper has none),
    trained as the paper was unless protocol says otherwise."""
    paper = compare.load_paper_results().set_index("cell")
    rows = []
    for index, cell in enumerate(cells, start=1):
        known = cell.label in paper.index
        rows.append({
            "id": index, "cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage,
            **compare.PAPER_PROTOCOL, **protocol,
            "test_reward_mean": (paper.loc[cell.label, "test_reward"] if known else -40.0) + offset,
            "test_success_mean": (paper.loc[cell.label, "test_success_rate"] if known else 0.5) + offset,
            "train_reward": (paper.loc[cell.label, "train_reward"] if known else -90.0) + offset,
            "train_success": (paper.loc[cell.label, "train_success_rate"] if known else 0.2) + offset,
        })
    return pd.DataFrame(rows)


def _seeds(table: pd.DataFrame, count: int = 1, spread: float = 0.0) -> pd.DataFrame:
    """Per-seed results whose mean over seeds is the table's, spaced by `spread`."""
    rows = []
    for _, row in table.iterrows():
        for seed in range(count):
            shift = spread * (seed - (count - 1) / 2)
            rows.append({"cell": row["cell"], "train_seed": seed,
                         **{column: row[table_column] + shift for table_column, _, column in compare.METRICS.values()}})
    return pd.DataFrame(rows)


def _compare(table: pd.DataFrame, paper: pd.DataFrame | None = None, **seeds: float) -> pd.DataFrame:
    return compare.build_comparison(table, _seeds(table, **seeds), paper)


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
    comparison = _compare(_table(_grid_cells()), compare.load_paper_results())
    assert len(comparison) == 76
    assert tuple(comparison.columns) == output_columns.COMPARISON
    assert comparison["status"].value_counts().to_dict() == {"reported": 70, "suspicious": 5, "not reported": 1}
    missing = comparison[comparison["status"] == "not reported"]
    assert missing["cell"].tolist() == ["90:-1:B"] and missing["paper_id"].isna().all()
    assert sorted(comparison.loc[comparison["status"] == "suspicious", "paper_id"]) == [4, 5, 6, 17, 18]
    # Paper order, with the unreported cell in its place inside its series.
    cells = comparison["cell"].tolist()
    assert cells.index("90:-1:B") == cells.index("80:-1:B") + 1
    assert cells[:2] == ["0:-15:NG", "10:-15:NG"] and cells[-1] == "90:+10:G"


def test_differences_are_reproduced_minus_paper() -> None:
    comparison = _compare(_table(_grid_cells(), offset=0.25), compare.load_paper_results())
    reported = comparison[comparison["status"] != "not reported"]
    for metric in compare.METRICS:
        assert np.allclose(reported[f"{metric}_difference"], 0.25)
        assert np.allclose(reported[f"{metric}_reproduced"] - reported[f"{metric}_paper"], 0.25)
    row = comparison.set_index("cell").loc["0:+1:NG"]
    assert row["train_reward_paper"] == 0.0 and row["train_reward_reproduced"] == pytest.approx(0.25)
    assert comparison.loc[comparison["cell"] == "90:-1:B", "test_success_difference"].isna().all()


def test_a_partial_run_compares_the_cells_it_trained_and_counts_the_rest() -> None:
    cells = [Cell.parse(label) for label in ("0:+1:B", "90:-1:B", "100:0:REF", "50:-15:NG")]
    table = _table(cells)
    comparison = _compare(table)
    status = comparison.set_index("cell")["status"]
    assert sorted(status.index) == sorted(cell.label for cell in cells)
    assert status["0:+1:B"] == "reported" and status["90:-1:B"] == "not reported"
    assert status["50:-15:NG"] == "suspicious"
    untrained = compare.untrained_paper_cells(table)
    assert len(untrained) == 75 - 3 and "70:-15:NG" in untrained and "0:+1:B" not in untrained
    assert untrained[:2] == ["0:-15:NG", "10:-15:NG"]  # the paper's order


def test_labels_are_matched_in_any_spelling() -> None:
    table = _table([Cell.parse("0:+1:B")])
    table["cell"] = ["0:1:B"]
    comparison = _compare(table)
    assert comparison.set_index("cell").loc["0:+1:B", "status"] == "reported"
    assert len(comparison) == 1 and len(compare.untrained_paper_cells(table)) == 74


def test_the_comparison_is_the_same_twice() -> None:
    table = _table(_grid_cells(), offset=0.1)
    pd.testing.assert_frame_equal(_compare(table), _compare(table))


def test_a_cell_twice_in_the_run_is_refused() -> None:
    # Two spellings of one cell are one cell twice; the message's first words say which input is at fault.
    table = _table([Cell.parse("0:+1:B")] * 2)
    table["cell"] = ["0:+1:B", "0:1:B"]
    with pytest.raises(UserError, match=r"^results table has more than one row for cell\(s\) 0:\+1:B$"):
        _compare(table)


def test_a_cell_twice_in_the_paper_is_refused() -> None:
    paper = compare.load_paper_results()
    paper.loc[paper["cell"] == "10:+1:B", "cell"] = "0:1:B"
    with pytest.raises(UserError, match=r"^paper results has more than one row for cell\(s\) 0:\+1:B$"):
        _compare(_table([Cell.parse("0:+1:B")]), paper)


def test_a_papers_labels_are_matched_in_any_spelling() -> None:
    paper = compare.load_paper_results()
    paper["cell"] = [f"{p}:{b}:{n}" for p, b, n in zip(paper["probability"], paper["bonus"], paper["stage"])]
    assert "0:1:B" in set(paper["cell"])  # the unsigned spelling, so the test means something
    table = _table([Cell.parse("0:+1:B")])
    comparison = _compare(table, paper)
    assert len(comparison) == 1 and len(compare.untrained_paper_cells(table, paper)) == 74
    assert comparison.set_index("cell").loc["0:+1:B", "status"] == "reported"


def test_a_missing_metric_column_is_named() -> None:
    with pytest.raises(UserError, match="train_success"):
        table = _table(_grid_cells())
        compare.build_comparison(table.drop(columns="train_success"), _seeds(table))


def test_a_run_of_another_env_horizon_or_budget_is_not_comparable() -> None:
    table = _table(_grid_cells(), offset=0.1, env="FetchReach-v4", horizon=50, episodes=120)
    comparison = _compare(table)
    reported = comparison[comparison["status"] == "reported"]
    assert (reported["basis"] == "not comparable").all()
    for metric in compare.METRICS:
        assert reported[f"{metric}_difference"].isna().all() and reported[f"{metric}_reproduced"].notna().all()
    assert compare.protocol_differences(table) == [
        "env FetchReach-v4 (paper: FetchSlide-v4)", "horizon 50 (paper: 60)", "episodes 120 (paper: 96000)"]
    assert compare.protocol_differences(_table(_grid_cells(), horizon=50)) == ["horizon 50 (paper: 60)"]


def test_with_fewer_than_five_seeds_the_differences_are_descriptive() -> None:
    comparison = _compare(_table(_grid_cells(), offset=0.1), count=4, spread=0.02)
    reported = comparison[comparison["status"] == "reported"]
    assert (reported["basis"] == "descriptive").all() and (reported["train_seeds"] == 4).all()
    assert reported["test_success_pi_low"].isna().all() and reported["test_success_paper_in_pi"].isna().all()
    assert np.allclose(reported["test_success_difference"], 0.1)


def test_with_five_seeds_a_prediction_interval_decides_whether_the_paper_fits() -> None:
    # Seeds 0.02 apart around paper + 0.03: sd 0.0316, interval +- 2.776 x 0.0316 x sqrt(1.2) = +- 0.096.
    near = _compare(_table(_grid_cells(), offset=0.03), count=5, spread=0.02)
    reported = near[near["status"] == "reported"]
    assert (reported["basis"] == "prediction interval").all()
    half = 2.7764451 * np.std([-0.04, -0.02, 0, 0.02, 0.04], ddof=1) * np.sqrt(1.2)
    np.testing.assert_allclose(reported["test_success_pi_high"] - reported["test_success_reproduced"], half, rtol=1e-6)
    assert reported["test_success_paper_in_pi"].all()
    far = _compare(_table(_grid_cells(), offset=0.2), count=5, spread=0.02)
    assert not far.loc[far["status"] == "reported", "test_success_paper_in_pi"].any()
    assert far.loc[far["status"] == "not reported", "test_success_paper_in_pi"].isna().all()


@pytest.mark.parametrize(("what", "column"), [
    ("results table", "test_reward_mean"),
    ("results table", "horizon"),
    ("per-seed results", "train_seed"),
    ("paper results", "train_reward"),
])
def test_a_missing_column_is_named_with_the_input_that_lacks_it(what: str, column: str) -> None:
    # Three inputs meet here; the message's first words say which file to look at.
    table = _table([Cell.parse("0:+1:B")])
    seeds, paper = _seeds(table), compare.load_paper_results()
    inputs = {"results table": table, "per-seed results": seeds, "paper results": paper}
    inputs[what] = inputs[what].drop(columns=column)
    with pytest.raises(UserError, match=rf"^{what} lacks column\(s\) {column};"):
        compare.build_comparison(inputs["results table"], inputs["per-seed results"], inputs["paper results"])


def test_suspicious_rows_name_the_paper_results_when_a_key_column_is_missing() -> None:
    paper = pd.DataFrame({"test_reward": [-30.0], "test_success_rate": [0.5]})
    with pytest.raises(UserError, match=r"^paper results lacks column\(s\) train_success_rate;"):
        compare.suspicious_rows(paper)


def test_a_run_mixing_settings_lists_each_value_once() -> None:
    table = _table([Cell.parse(label) for label in ("0:+1:B", "10:+1:B", "30:+1:B")])
    table["horizon"] = [50, 100, 50]
    [phrase] = compare.protocol_differences(table)
    assert phrase.startswith("horizon ") and phrase.endswith(" (paper: 60)")
    values = phrase.removeprefix("horizon ").removesuffix(" (paper: 60)").split(", ")
    assert sorted(values) == ["100", "50"]


def test_a_row_the_paper_lacks_has_no_basis() -> None:
    # With five seeds every cell of the run has an interval; a row the paper lacks still gets no basis.
    cells = [Cell.parse(label) for label in ("0:+1:B", "90:-1:B")]
    comparison = _compare(_table(cells), count=5, spread=0.02).set_index("cell")
    assert comparison.loc["0:+1:B", "basis"] == "prediction interval"
    assert comparison.loc["90:-1:B", "basis"] == ""
    assert len(comparison) == 2


def test_each_row_carries_the_p_b_n_of_its_cell() -> None:
    comparison = _compare(_table([Cell.parse(label) for label in ("0:+1:B", "90:-1:B", "50:-5:NG", "100:0:REF",
                                                                  "30:+1:G")]))
    for label, p, b, n in zip(comparison["cell"], comparison["P"], comparison["B"], comparison["N"]):
        text_p, text_b, text_n = label.split(":")
        assert (p, b, n) == (int(text_p), int(text_b), text_n)
    assert set(comparison["N"]) == {"NG", "G", "B", "REF"}


def test_the_csv_form_shows_ids_seed_counts_and_verdicts_as_such(tmp_path: Path) -> None:
    # comparison.csv goes through write_csv, whose float format would print an id as 4.000000.
    cells = [Cell.parse(label) for label in ("50:-15:NG", "90:-1:B")]
    write_csv(_compare(_table(cells), count=5, spread=0.02), tmp_path / "comparison.csv")
    with (tmp_path / "comparison.csv").open() as handle:
        rows = {row["cell"]: row for row in csv.DictReader(handle)}
    paper_ids = {f"{row['probability']}:{signed_bonus(int(row['bonus']))}:{row['stage']}": row["id"]
                 for row in csv.DictReader(resources.files("bonus_her").joinpath("data/paper_results.csv")
                                           .read_text().splitlines())}
    assert rows["50:-15:NG"]["paper_id"] == paper_ids["50:-15:NG"] == "4"
    assert rows["50:-15:NG"]["train_seeds"] == "5" and rows["50:-15:NG"]["test_success_paper_in_pi"] == "True"
    assert rows["90:-1:B"]["paper_id"] == "" and rows["90:-1:B"]["test_success_paper_in_pi"] == ""
    assert set(rows) == {"50:-15:NG", "90:-1:B"}


def test_a_paper_value_equal_to_every_seeds_lies_inside_the_zero_width_interval() -> None:
    # Five identical seeds (all succeed, say) give an interval of one point; the paper's equal value is in
    # it. The values are exact in binary, so mean and interval ends are exactly these numbers.
    values = {"test_reward": -32.5, "test_success_rate": 1.0, "train_reward": -600.25, "train_success_rate": 0.75}
    paper = pd.DataFrame([{"id": 1, "cell": "0:+1:B", **values}])
    table = pd.DataFrame([{"cell": "0:+1:B", **compare.PAPER_PROTOCOL,
                           **{run: values[theirs] for run, theirs, _ in compare.METRICS.values()}}])
    [row] = _compare(table, paper, count=5).to_dict("records")
    assert row["basis"] == "prediction interval"
    for metric in compare.METRICS:
        assert row[f"{metric}_pi_low"] == row[f"{metric}_pi_high"] == row[f"{metric}_paper"]
        assert row[f"{metric}_paper_in_pi"] is True
