"""This run's results beside the paper's Table SI-1, cell by cell.

The comparison has one row per cell the run trained, matched to the paper's row of that
cell by its label; a cell the paper does not report keeps its row, marked so. The paper's
cells that the run did not train are counted (untrained_paper_cells), not listed: a study of
three cells is not 74 rows of "not reproduced". Paper rows whose test numbers look copied
(docs/SEMANTICS.md section 7) are found from the data itself: rows that share the same test
reward, test success and train success (over the whole paper table, whether or not the run
trained their cells).

A difference is printed only where it means something (the `basis` column):

* **not comparable**: the run trained another env, episode length or budget than the
  paper's (FetchSlide-v4, T = 60, 96,000 episodes); no differences are given.
* **prediction interval**: with MIN_SEEDS_SHAPE or more training seeds, a 95% prediction
  interval for one new training seed of this run, and whether the paper's value (itself
  one training seed) lies inside it.
* **descriptive**: fewer seeds; the difference is printed, with no claim about it.
"""

from __future__ import annotations

import io
from importlib import resources

import numpy as np
import pandas as pd

from bonus_her.analysis import stats
from bonus_her.common.errors import UserError
from bonus_her.common.frames import require_columns
from bonus_her.study.cells import Cell

PAPER_COLUMNS = (
    "id", "probability", "bonus", "stage", "test_reward", "test_success_rate", "train_reward", "train_success_rate",
)
# metric name -> (column in the run's table.csv, column in the paper's csv, column in seeds.csv)
METRICS: dict[str, tuple[str, str, str]] = {
    "test_reward": ("test_reward_mean", "test_reward", "test_reward"),
    "test_success": ("test_success_mean", "test_success_rate", "test_success"),
    "train_reward": ("train_reward", "train_reward", "train_reward"),
    "train_success": ("train_success", "train_success_rate", "train_success"),
}
# The paper's protocol (docs/SEMANTICS.md section 2): a run is comparable only if it trained the same.
PAPER_PROTOCOL = {"env": "FetchSlide-v4", "horizon": 60, "episodes": 96_000}
# The paper's columns whose shared values mark a row as suspicious (its rows 4-6, 17, 18).
DUPLICATE_KEY = ("test_reward", "test_success_rate", "train_success_rate")
# Paper values have 3 decimals; compare them rounded well below that.
_KEY_DECIMALS = 6

REPORTED = "reported"
NOT_REPORTED = "not reported"
SUSPICIOUS = "suspicious"
STATUSES = (REPORTED, SUSPICIOUS, NOT_REPORTED)
NOT_COMPARABLE = "not comparable"
PREDICTION = "prediction interval"
DESCRIPTIVE = "descriptive"
METRIC_PARTS = ("paper", "reproduced", "difference", "pi_low", "pi_high", "paper_in_pi")

COMPARISON_COLUMNS = (
    "cell", "P", "B", "N", "paper_id", "status", "paper_suspicious", "basis", "train_seeds",
    *(f"{metric}_{part}" for metric in METRICS for part in METRIC_PARTS),
)



def load_paper_results() -> pd.DataFrame:
    """The paper's Table SI-1 (package data), with a 'cell' label column such as '0:+1:B'."""
    text = resources.files("bonus_her").joinpath("data/paper_results.csv").read_text()
    paper = pd.read_csv(io.StringIO(text))
    require_columns(paper, PAPER_COLUMNS, "paper results")
    paper.insert(1, "cell", [
        Cell(int(p), int(b), str(n)).label
        for p, b, n in zip(paper["probability"], paper["bonus"], paper["stage"])
    ])
    return paper


def suspicious_rows(paper: pd.DataFrame) -> pd.Series:
    """True for paper rows that share (test reward, test success, train success) with another
    row: distinct cells with identical numbers are most likely a copying slip."""
    require_columns(paper, DUPLICATE_KEY, "paper results")
    key = paper[list(DUPLICATE_KEY)].astype(float).round(_KEY_DECIMALS)
    return key.duplicated(keep=False)


def _normalised_labels(labels: pd.Series, what: str, unique: bool = True) -> pd.Series:
    """Labels in the one canonical spelling ('0:1:B' and '0:+1:B' are the same cell)."""
    canonical = labels.astype(str).map(lambda label: Cell.parse(label).label)
    duplicated = canonical[canonical.duplicated()]
    if unique and len(duplicated):
        raise UserError(f"{what} has more than one row for cell(s) {', '.join(sorted(set(duplicated)))}")
    return canonical


def _order(cells: pd.Series, paper_cells: pd.Series) -> list[int]:
    """Row order: the paper's series order (its ids), P ascending inside a series; series the
    paper lacks follow, in the order they first appear in the run."""
    series_rank: dict[str, int] = {}
    for label in [*paper_cells, *cells]:
        series_rank.setdefault(Cell.parse(label).series, len(series_rank))
    keys = [(series_rank[Cell.parse(label).series], Cell.parse(label).probability, position)
            for position, label in enumerate(cells)]
    return [position for *_, position in sorted(keys)]


def protocol_differences(table: pd.DataFrame) -> list[str]:
    """How the run's training differs from the paper's, one phrase per setting ('' if not)."""
    require_columns(table, list(PAPER_PROTOCOL), "results table")
    differences = []
    for name, theirs in PAPER_PROTOCOL.items():
        ours = sorted(set(table[name].tolist()), key=str)
        if ours != [theirs]:
            differences.append(f"{name} {', '.join(map(str, ours))} (paper: {theirs})")
    return differences


def prediction_columns(seeds: pd.DataFrame, cells: pd.Series) -> pd.DataFrame:
    """Per cell and metric, the 95% prediction interval for one new training seed
    (stats.prediction_interval; NaN below MIN_SEEDS_SHAPE seeds), and the seed count."""
    require_columns(seeds, ["cell", "train_seed", *(column for *_, column in METRICS.values())], "per-seed results")
    labels = _normalised_labels(seeds["cell"], "per-seed results", unique=False)
    rows = []
    for cell in cells:
        runs = seeds[(labels == cell).to_numpy()]
        row = {"cell": cell, "train_seeds": len(runs)}
        for metric, (*_, column) in METRICS.items():
            low, high = stats.prediction_interval(runs[column].to_numpy(float))
            row[f"{metric}_pi_low"], row[f"{metric}_pi_high"] = float(low), float(high)
        rows.append(row)
    return pd.DataFrame(rows)


def untrained_paper_cells(table: pd.DataFrame, paper: pd.DataFrame | None = None) -> list[str]:
    """The paper's cells (its labels, in its order) that this run did not train."""
    paper = load_paper_results() if paper is None else paper
    require_columns(table, ["cell"], "results table")
    trained = set(_normalised_labels(table["cell"], "results table"))
    ordered = paper.sort_values("id") if "id" in paper.columns else paper
    return [label for label in _normalised_labels(ordered["cell"], "paper results") if label not in trained]


def build_comparison(table: pd.DataFrame, seeds: pd.DataFrame, paper: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per cell of the run, with both sides' metrics, their difference (reproduced -
    paper) and, with enough seeds, a prediction interval for one new seed; see
    COMPARISON_COLUMNS and the module docstring for `basis`.

    status: 'reported' (both sides have the cell), 'suspicious' (both have it, but the
    paper's row duplicates another row's numbers), 'not reported' (the paper has no row, e.g.
    90:-1:B).
    """
    paper = load_paper_results() if paper is None else paper.copy()
    require_columns(table, ["cell", *(run for run, *_ in METRICS.values())], "results table")
    require_columns(paper, ["cell", "id", *(theirs for _, theirs, _ in METRICS.values())], "paper results")
    comparable = not protocol_differences(table)
    ours = table.copy()
    ours["cell"] = _normalised_labels(ours["cell"], "results table").to_numpy()
    paper["cell"] = _normalised_labels(paper["cell"], "paper results").to_numpy()
    paper["paper_suspicious"] = suspicious_rows(paper).to_numpy()

    left = pd.DataFrame({"cell": ours["cell"]})
    for metric, (run_column, *_) in METRICS.items():
        left[f"{metric}_reproduced"] = ours[run_column].astype(float).to_numpy()
    left = left.merge(prediction_columns(seeds, left["cell"]), on="cell", how="left")
    right = pd.DataFrame({"cell": paper["cell"], "paper_id": paper["id"], "paper_suspicious": paper["paper_suspicious"]})
    for metric, (_, paper_column, _) in METRICS.items():
        right[f"{metric}_paper"] = paper[paper_column].astype(float).to_numpy()
    merged = left.merge(right, on="cell", how="left", indicator=True, sort=False)

    in_paper = merged["_merge"] == "both"
    suspicious = merged["paper_suspicious"].astype("boolean").fillna(False).astype(bool)
    merged["paper_suspicious"] = suspicious
    merged["status"] = np.select([~in_paper, suspicious], [NOT_REPORTED, SUSPICIOUS], default=REPORTED)
    parsed = [Cell.parse(label) for label in merged["cell"]]
    merged["P"] = [cell.probability for cell in parsed]
    merged["B"] = [cell.bonus for cell in parsed]
    merged["N"] = [cell.stage for cell in parsed]
    merged["paper_id"] = merged["paper_id"].astype("Int64")
    merged["train_seeds"] = merged["train_seeds"].astype("Int64")
    with_interval = merged["test_success_pi_low"].notna()
    merged["basis"] = np.select([~in_paper, np.full(len(merged), not comparable), with_interval],
                                ["", NOT_COMPARABLE, PREDICTION], default=DESCRIPTIVE)
    shown = (merged["basis"] != NOT_COMPARABLE).to_numpy()
    for metric in METRICS:
        difference = merged[f"{metric}_reproduced"] - merged[f"{metric}_paper"]
        merged[f"{metric}_difference"] = difference.where(shown)
        inside = (merged[f"{metric}_pi_low"] <= merged[f"{metric}_paper"]) & (
            merged[f"{metric}_paper"] <= merged[f"{metric}_pi_high"])
        merged[f"{metric}_paper_in_pi"] = inside.astype("boolean").where(
            (merged["basis"] == PREDICTION) & merged[f"{metric}_paper"].notna())
    merged = merged.iloc[_order(merged["cell"], paper.sort_values("id")["cell"])]
    return merged[list(COMPARISON_COLUMNS)].reset_index(drop=True)
