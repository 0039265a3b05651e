"""Every CSV file the pipeline writes has the columns pinned in tests/output_columns.py.

The files are written by the real code, each to disk and read back with the csv module as a
user reads it: the aggregate and analysis steps on the irregular study of
tests/test_table_columns.py, the benchmark on its curves, and a real short training
(FetchReach physics) with Fig. 1's episode from its model. The pipeline's own files are
checked the same way on the tiny preset's run (slow).
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import pytest
from output_columns import PINNED_COLUMNS
from test_table_columns import make_study, write_files

from bonus_her.analysis.aggregate import aggregate_run
from bonus_her.analysis.benchmark import write_benchmark
from bonus_her.files.run_files import TrainOutputs
from bonus_her.report.analysis_tables import analyse
from bonus_her.study import layout
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.training.example import write_episode_example
from bonus_her.training.train import train_cell

REPO = Path(__file__).resolve().parents[1]
AGGREGATE_TABLES = ("curves", "evaluations", "seeds", "stage_rewards", "table", "timing", "provenance")
ANALYSES = ("comparison", "claims", "reward_check")
# One epoch of one cycle: the training writes every one of its files.
TRAINING = TrainConfig(env_id="FetchReach-v4", horizon=10, episodes=4, n_workers=2, rollouts_per_worker=1,
                       n_cycles=1, n_batches=1, batch_size=16, n_test_rollouts=1, hidden_units=16,
                       buffer_size=10 * 40)


def header(path: Path) -> tuple[str, ...]:
    with open(path, newline="") as file:
        return tuple(next(csv.reader(file)))


def write_every_csv(folder: Path) -> dict[str, Path]:
    """Every CSV file of a run, written by the functions the rules call; by its pinned name."""
    study = folder / "study"
    study.mkdir()
    tables = {name: folder / f"{name}.csv" for name in AGGREGATE_TABLES}
    aggregate_run(write_files(study, make_study()), tables)
    analyses = {name: folder / f"{name}.csv" for name in ANALYSES}
    analyse({name: tables[name] for name in ("table", "seeds", "stage_rewards")},
            {**analyses, **{f"{name}_tex": folder / f"{name}.tex" for name in ANALYSES},
             "findings_tex": folder / "findings.tex"}, TRAINING)
    benchmark = folder / "benchmark.csv"
    write_benchmark(tables["curves"], "her-pytorch/FetchPush-v1", benchmark)
    training = TrainOutputs.in_directory(folder / "cell")
    train_cell(Cell.parse("100:0:REF"), TRAINING, seed=0, outputs=training, log=io.StringIO())
    example = folder / "episode_example.csv"
    write_episode_example(training.model, 1001, example)
    return {**{f"{name}.csv": path for name, path in {**tables, **analyses}.items()},
            "benchmark.csv": benchmark, "episode_example.csv": example,
            layout.CURVE: training.curve, layout.TIMING: training.timing}


def test_every_csv_file_has_its_pinned_columns(tmp_path):
    written = write_every_csv(tmp_path)
    assert sorted(written) == sorted(PINNED_COLUMNS)
    wrong = {name: header(path) for name, path in written.items() if header(path) != PINNED_COLUMNS[name]}
    assert not wrong, "columns differ from tests/output_columns.py: " + "; ".join(
        f"{name} has {', '.join(columns)}" for name, columns in wrong.items())


def declared_csv_files() -> set[str]:
    """Every CSV file a rule of the workflow declares, by its path under results/<run>/."""
    text = "\n".join(path.read_text() for path in sorted((REPO / "workflow" / "rules").glob("*.smk")))
    named = set(re.findall(r'result\(\s*"([^"]+\.csv)"\s*\)', text))
    patterns = {getattr(layout, name) for name in re.findall(r"result\(\s*layout\.(\w+)\s*\)", text)}
    return named | {pattern for pattern in patterns if pattern.endswith(".csv")}


def test_every_csv_file_the_workflow_declares_is_pinned():
    declared = declared_csv_files()
    assert {"table.csv", "seeds.csv", layout.CURVE} <= declared  # the patterns above find the rules' outputs
    assert declared == set(PINNED_COLUMNS)


def pinned_name(relative: str) -> str:
    """The pinned name of a file of the results tree: per-cell files by their pattern."""
    match = re.fullmatch(r"cells/[^/]+/seed\d+/([^/]+)", relative)
    return f"cells/{{cell}}/seed{{seed}}/{match.group(1)}" if match else relative


@pytest.mark.slow
def test_the_pipelines_own_csv_files_have_their_pinned_columns(tiny_run):
    results = tiny_run / "results" / "tiny"
    found = {path.relative_to(results).as_posix(): path for path in results.rglob("*.csv")}
    assert "table.csv" in found
    unpinned = sorted(name for name in found if pinned_name(name) not in PINNED_COLUMNS)
    assert not unpinned
    wrong = {name: header(path) for name, path in found.items() if header(path) != PINNED_COLUMNS[pinned_name(name)]}
    assert not wrong
