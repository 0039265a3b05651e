"""The report's LaTeX: tables from small made-up results, and a reproducible PDF build."""

from __future__ import annotations

import csv
import re
import shutil
import subprocess
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bonus_her.common.errors import UserError
from bonus_her.report import latex
from bonus_her.report import pdf as report
from bonus_her.report.figure_specs import FIGURES
from bonus_her.study.cells import Cell, signed_bonus

REPORT_TEX = Path(__file__).resolve().parents[1] / "paper" / "report.tex"
needs_latexmk = pytest.mark.skipif(shutil.which("latexmk") is None, reason="latexmk is not installed")


def _results(*rows: dict[str, float]) -> pd.DataFrame:
    """Rows keyed by cell label plus the four result means; stds are fixed."""
    records = []
    for index, row in enumerate(rows, start=1):
        cell = Cell.parse(row["cell"])
        records.append({
            "id": index, "cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage,
            "test_reward_std": 0.5, "test_success_std": 0.01, "extra": "ignored", **row,
        })
    return pd.DataFrame(records)


def _body_rows(text: str) -> list[list[str]]:
    body = text.split(r"\endlastfoot", 1)[1].split(r"\end{longtable}", 1)[0]
    return [line.removesuffix(r" \\").split(" & ") for line in body.strip().splitlines()]


TWO_CELLS = (
    {"cell": "0:+1:B", "test_reward_mean": -30.0, "test_success_mean": 0.7,
     "train_reward": -200.0, "train_success": 0.1},
    {"cell": "50:-5:NG", "test_reward_mean": -40.0, "test_success_mean": 0.5,
     "train_reward": -100.0, "train_success": 0.2},
)


def test_results_table_has_one_row_per_cell_and_signed_bonuses() -> None:
    rows = _body_rows(latex.render_results_table(_results(*TWO_CELLS)))
    assert len(rows) == 2
    assert rows[0][:4] == ["1", "0", "+1", "B"]
    assert rows[1][:4] == ["2", "50", "$-$5", "NG"]


def test_results_table_bolds_the_best_of_each_column_only() -> None:
    text = latex.render_results_table(_results(*TWO_CELLS))
    assert text.count(r"\textbf{") == 3
    first, second = _body_rows(text)
    assert first[4] == r"\textbf{$-$30.000} $\pm$ 0.500"
    assert first[5] == r"\textbf{0.700} $\pm$ 0.010"
    assert second[7] == r"\textbf{0.200}"
    # The train reward counts the bonuses: its highest value is never "best".
    assert second[6] == r"$-$100.000"
    assert "textbf" not in first[6] + first[7] + second[4] + second[5]


def test_values_equal_as_printed_are_all_bold() -> None:
    tied = ({**TWO_CELLS[0], "test_success_mean": 0.6001}, {**TWO_CELLS[1], "test_success_mean": 0.6004})
    rows = _body_rows(latex.render_results_table(_results(*tied)))
    assert [row[5] for row in rows] == [r"\textbf{0.600} $\pm$ 0.010"] * 2


def test_missing_values_print_as_dashes_and_are_never_bold() -> None:
    table = _results({**TWO_CELLS[0], "train_success": np.nan}, {**TWO_CELLS[1], "train_success": np.nan})
    rows = _body_rows(latex.render_results_table(table))
    assert [row[7] for row in rows] == ["--", "--"]


def test_negative_zero_prints_as_zero() -> None:
    table = _results({**TWO_CELLS[0], "train_reward": -0.0001}, TWO_CELLS[1])
    assert _body_rows(latex.render_results_table(table))[0][6] == "0.000"


def test_results_table_names_missing_columns() -> None:
    with pytest.raises(UserError, match="train_success"):
        latex.render_results_table(_results(*TWO_CELLS).drop(columns="train_success"))


def _paper_grid() -> list[dict[str, object]]:
    text = resources.files("bonus_her").joinpath("data/paper_grid.csv").read_text()
    return [
        {"bonus": int(row["bonus"]), "stage": row["stage"], "probabilities": [int(p) for p in row["probabilities"].split()]}
        for row in csv.DictReader(text.splitlines())
    ]


def test_experiments_table_lists_every_series_of_the_paper_grid() -> None:
    grid = _paper_grid()
    lines = latex.render_experiments_table(grid).splitlines()
    for series in grid:
        bonus = signed_bonus(int(series["bonus"])).replace("-", "$-$")
        stage = "HER reference" if series["stage"] == "REF" else series["stage"]
        probabilities = ", ".join(map(str, series["probabilities"]))
        expected = f"{bonus} & {stage} & {probabilities} & {len(series['probabilities'])} \\\\"
        assert expected in lines
    assert r"\multicolumn{3}{@{}l}{Total} & 76 \\" in lines


def test_experiments_table_refuses_an_empty_series() -> None:
    with pytest.raises(UserError, match=r"\+1:B"):
        latex.render_experiments_table([{"bonus": 1, "stage": "B", "probabilities": []}])


def test_tex_escape_makes_data_text_safe() -> None:
    assert latex.tex_escape("run_1 & 50% #2 {x}") == r"run\_1 \& 50\% \#2 \{x\}"


def test_write_tex_replaces_the_file_whole(tmp_path: Path) -> None:
    path = latex.write_tex("old", tmp_path / "part.tex")
    latex.write_tex("new\n", path)
    assert path.read_text() == "new\n"
    assert [p.name for p in tmp_path.iterdir()] == ["part.tex"]


def _build_dir(root: Path, figure_pdf: bytes) -> Path:
    """A complete set of report inputs, made small: the same tiny PDF stands in for each figure."""
    root.mkdir()
    (root / "figures").mkdir()
    for spec in FIGURES:
        (root / "figures" / spec.name).write_bytes(figure_pdf)
    latex.write_tex(latex.render_results_table(_results(*TWO_CELLS)), root / "table.tex")
    latex.write_tex(latex.render_experiments_table(_paper_grid()[:2]), root / "experiments.tex")
    (root / "run.tex").write_text("\\newcommand{\\RunName}{tiny}\n\\newcommand{\\CellCount}{2}\n")
    (root / "comparison.tex").write_text("Side by side with the paper.\n")
    return root


@pytest.fixture(scope="module")
def figure_pdf(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    from bonus_her.report.figures_results import plot_step_rewards

    steps = np.arange(1, 5)
    example = pd.DataFrame({"step": steps, "reward": -1, "bonus_drawn": 1, "reward_with_bonus": 0})
    return plot_step_rewards(example, tmp_path_factory.mktemp("fig") / "tiny.pdf").read_bytes()


@needs_latexmk
def test_build_pdf_gives_the_same_bytes_in_another_directory(tmp_path: Path, figure_pdf: bytes) -> None:
    first = report.build_pdf(REPORT_TEX, _build_dir(tmp_path / "one", figure_pdf), tmp_path / "out" / "a.pdf")
    second = report.build_pdf(REPORT_TEX, _build_dir(tmp_path / "other", figure_pdf), tmp_path / "out" / "b.pdf")
    assert first.read_bytes().startswith(b"%PDF")
    assert first.read_bytes() == second.read_bytes()
    log = (tmp_path / "one" / "report.log").read_text(errors="replace")
    assert "comparison.tex" in log and "claims.tex" not in log


@needs_latexmk
def test_build_pdf_reports_the_latex_error(tmp_path: Path) -> None:
    broken = tmp_path / "report.tex"
    broken.write_text("\\documentclass{article}\n\\begin{document}\n\\nosuchmacro\n\\end{document}\n")
    (tmp_path / "build").mkdir()
    with pytest.raises(report.LatexError, match="Undefined control sequence"):
        report.build_pdf(broken, tmp_path / "build", tmp_path / "report.pdf")
    assert not (tmp_path / "report.pdf").exists()


# ---- comparison, claims and reward-check tables -----------------------------------------


def _longtable_rows(text: str) -> list[list[str]]:
    """Body rows of a longtable part, split into cells (spacing lines dropped)."""
    body = text.split(r"\endlastfoot", 1)[1].split(r"\end{longtable}", 1)[0]
    lines = [line for line in body.strip().splitlines() if line.strip() != r"\addlinespace"]
    return [line.removesuffix(r" \\").split(" & ") for line in lines]


def _comparison(seeds: int = 1, spread: float = 0.0, **protocol: object) -> pd.DataFrame:
    from bonus_her.analysis.compare import METRICS, PAPER_PROTOCOL, build_comparison, load_paper_results

    paper = load_paper_results()
    table = pd.DataFrame({
        "cell": ["0:+1:B", "90:-1:B", "50:-15:NG"], "test_reward_mean": [-59.0, -30.0, -35.0],
        "test_success_mean": [0.01, 0.7, 0.6], "train_reward": [1.0, -100.0, -440.0],
        "train_success": [0.01, 0.2, 0.18], **{**PAPER_PROTOCOL, **protocol},
    })
    per_seed = pd.DataFrame([
        {"cell": row["cell"], "train_seed": seed,
         **{column: row[table_column] + spread * (seed - (seeds - 1) / 2) for table_column, _, column in METRICS.values()}}
        for _, row in table.iterrows() for seed in range(seeds)
    ])
    return build_comparison(table, per_seed, paper[paper["cell"].isin(["0:+1:B", "50:-15:NG", "70:-15:NG", "0:+1:NG"])])


def test_comparison_table_has_one_row_per_comparison_row_with_marks() -> None:
    comparison = _comparison()
    rendered = latex.render_comparison_table(comparison, untrained=2)
    rows = _longtable_rows(rendered)
    assert len(comparison) == len(rows) == 3  # the cells this run trained; the paper's others are counted
    assert "The paper's 2 other cells were not trained by this run" in rendered
    assert "The paper's 1 other cell was not trained" in latex.render_comparison_table(comparison, untrained=1)
    assert "not trained" not in latex.render_comparison_table(comparison)
    assert all(len(row) == 14 for row in rows)
    by_cell = {row[1].split("}")[0].removeprefix(r"\texttt{"): row for row in rows}
    assert by_cell["0:+1:B"][:5] == ["44", r"\texttt{0:+1:B}", "$-$59.84", "$-$59.00", "+0.84"]
    assert by_cell["90:-1:B"][0] == "--" and by_cell["90:-1:B"][1].endswith(r"$^{\dagger}$")
    assert by_cell["90:-1:B"][2] == "--" and by_cell["90:-1:B"][4] == "--"
    assert by_cell["50:-15:NG"][1].endswith("$^{*}$")
    assert "70:-15:NG" not in by_cell and "0:+1:NG" not in by_cell


def test_comparison_rows_can_be_numbered_as_the_runs_other_tables() -> None:
    rows = _longtable_rows(latex.render_comparison_table(_comparison(), run_ids={"0:+1:B": 1, "90:-1:B": 2,
                                                                                 "50:-15:NG": 3}))
    by_cell = {row[1].split("}")[0].removeprefix(r"\texttt{"): row for row in rows}
    assert by_cell["0:+1:B"][:2] == ["1", r"\texttt{0:+1:B} {\scriptsize(paper 44)}"]
    assert by_cell["90:-1:B"][0] == "2" and "paper" not in by_cell["90:-1:B"][1]


def test_comparison_table_explains_its_marks_and_has_no_sectioning() -> None:
    text = latex.render_comparison_table(_comparison(), untrained=4)
    assert r"\caption{" in text and "not trained by this run" in text and "no result" in text
    assert r"\emph{descriptive}" in text and "final weights" in text
    assert r"\section" not in text and r"\subsection" not in text
    assert latex.render_comparison_table(_comparison(), untrained=4) == text


def test_comparison_table_of_another_protocol_prints_no_differences() -> None:
    from bonus_her.analysis.compare import protocol_differences

    comparison = _comparison(env="FetchReach-v4", horizon=50, episodes=120)
    differences = protocol_differences(pd.DataFrame({"env": ["FetchReach-v4"], "horizon": [50], "episodes": [120]}))
    text = latex.render_comparison_table(comparison, differences)
    rows = {row[1].split("}")[0].removeprefix(r"\texttt{"): row for row in _longtable_rows(text)}
    assert rows["0:+1:B"][2:5] == ["$-$59.84", "$-$59.00", "--"]
    assert r"\emph{not comparable}" in text and "env FetchReach-v4 (paper: FetchSlide-v4)" in text


def test_comparison_table_marks_paper_values_outside_the_prediction_interval() -> None:
    text = latex.render_comparison_table(_comparison(seeds=5, spread=0.01))
    rows = {row[1].split("}")[0].removeprefix(r"\texttt{"): row for row in _longtable_rows(text)}
    # 0:+1:B, seeds 0.01 apart: ours -59.00 +- 0.05 against the paper's -59.84 (outside, marked);
    # success 0.010 +- 0.05 against the paper's 0.003 (inside).
    assert rows["0:+1:B"][4] == "+0.84$^{\\circ}$" and rows["0:+1:B"][7] == "+0.007"
    assert "prediction interval for one new training seed (5 seeds)" in text


def _claims() -> pd.DataFrame:
    return pd.DataFrame({
        "claim": [1, 2], "statement": ["Pressure & speed rise 50% together", "Best_cell wins"],
        "test": ["rho > 0 over #cells", "max - ref ~ 0"], "estimate": [0.5, np.nan],
        "p_value": [0.0004, np.nan], "p_adjusted": [0.0123, np.nan], "look": [1, 1], "alpha": [0.05, 0.05], "n": [40, 0],
        "n_unit": ["training runs", "training runs"],
        "verdict": ["supported", "inconclusive: needs 2 training seeds"], "note": ["", "needs the reference_cell"],
    })


def test_the_claims_caption_explains_looks_only_for_a_sequential_design() -> None:
    assert "Sequential design" not in latex.render_claims_table(_claims())
    text = latex.render_claims_table(_claims().assign(look=[1, 2], alpha=[0.01, 0.015]))
    assert ("tested after each block (a look) at that look's own level (0.01, 0.015 here), a claim decided at one "
            "look keeping its verdict; this run is at look 2") in " ".join(text.split())
    # Look 1 of a design, at its own level, says so too.
    assert "this run is at look 1" in " ".join(latex.render_claims_table(_claims().assign(alpha=0.01)).split())


def test_claims_table_has_one_row_per_claim_and_escapes_text() -> None:
    text = latex.render_claims_table(_claims())
    rows = _longtable_rows(text)
    assert len(rows) == 2 and all(len(row) == 7 for row in rows)
    first, second = rows
    assert first[1] == r"Pressure \& speed rise 50\% together"
    assert first[2] == r"rho \textgreater{} 0 over \#cells"
    assert first[3] == "0.500" and first[4] == r"$<$0.001\newline 0.012" and first[5] == r"40\newline training runs"
    assert first[6] == r"\textbf{supported}"
    assert second[1] == r"Best\_cell wins" and second[3] == "--" and second[4] == r"--\newline --"
    assert second[5] == "--"  # a test that did not run used no runs: not "0 training runs"
    assert second[6] == r"\textbf{inconclusive: needs 2 training seeds}\newline{\footnotesize needs the reference\_cell}"
    assert r"p{" in text and r"\section" not in text and "Holm" in text


def _reward_rows() -> pd.DataFrame:
    return pd.DataFrame({
        "cell": ["50:-1:B", "50:-1:B", "odd_cell"], "source": ["rollout", "replay", "replay"],
        "goal": ["original", "relabelled", "original"], "stage": ["NG", "G", "G"], "steps": [1000, 200, 0],
        "expected_per_step": [-1.5, 0.0, 0.0], "measured_per_step": [-1.4981, -0.5, np.nan],
        "expected_bonus_rate": [0.5, 0.0, 0.0], "bonus_rate": [0.4981, 0.5, np.nan],
        "expected_bonus_steps": [np.nan, 0.0, np.nan], "bonus_steps": [498, 100, 0],
        "rate_z": [-0.12, np.inf, np.nan], "flagged": [False, True, False],
    })


def test_reward_check_table_has_one_row_per_check_row() -> None:
    text = latex.render_reward_check_table(_reward_rows())
    rows = _longtable_rows(text)
    assert len(rows) == 3 and all(len(row) == 11 for row in rows)
    assert rows[0] == [r"\texttt{50:-1:B}", "rollout", "NG", "1000", "$-$1.5000", "$-$1.4981", "0.500", "0.4981",
                       "498", "$-$0.12", ""]
    assert rows[1][1] == "replay, relabelled" and rows[1][8] == "100 / 0"
    assert rows[1][9] == r"$+\infty$" and rows[1][10] == r"\textbf{yes}"
    assert rows[2][0] == r"\texttt{odd\_cell}" and rows[2][1] == "replay, goal kept" and rows[2][5] == "--"
    assert "1 of 3 rows flagged" in text


def test_new_tables_refuse_empty_or_incomplete_input() -> None:
    with pytest.raises(UserError, match="no rows"):
        latex.render_claims_table(_claims().iloc[:0])
    with pytest.raises(UserError, match="verdict"):
        latex.render_claims_table(_claims().drop(columns="verdict"))
    with pytest.raises(UserError, match="rate_z"):
        latex.render_reward_check_table(_reward_rows().drop(columns="rate_z"))
    with pytest.raises(UserError, match="status"):
        latex.render_comparison_table(_comparison().drop(columns="status"))


@needs_latexmk
def test_report_builds_with_comparison_claims_and_reward_check(tmp_path: Path, figure_pdf: bytes) -> None:
    root = _build_dir(tmp_path / "build", figure_pdf)
    latex.write_tex(latex.render_comparison_table(_comparison()), root / "comparison.tex")
    latex.write_tex(latex.render_claims_table(_claims()), root / "claims.tex")
    latex.write_tex(latex.render_reward_check_table(_reward_rows()), root / "reward_check.tex")
    pdf = report.build_pdf(REPORT_TEX, root, tmp_path / "report.pdf")
    assert pdf.read_bytes().startswith(b"%PDF")
    log = (root / "report.log").read_text(errors="replace")
    assert "claims.tex" in log and "reward_check.tex" in log
    assert "Overfull \\hbox" not in log.split("comparison.tex", 1)[1].split("reward_check.tex", 1)[0]


def test_every_supported_task_has_its_report_text() -> None:
    from bonus_her.study.tasks import SUPPORTED_ENV_IDS

    assert set(report.TASK_TEXT) == set(SUPPORTED_ENV_IDS)


@needs_latexmk
@pytest.mark.skipif(shutil.which("pdftotext") is None, reason="needs pdftotext (poppler-utils)")
def test_the_report_describes_the_task_the_run_trained(tmp_path: Path, figure_pdf: bytes) -> None:
    """A FetchReach run's PDF speaks of FetchReach and its gripper, never of FetchSlide's puck
    except where it names the source study's task."""
    root = _build_dir(tmp_path / "build", figure_pdf)
    agent = {"hidden_layers": 2, "hidden_units": 64, "replay_k": 4, "n_workers": 1}
    macros = report.run_macros("quick", "FetchReach-v4", 120, [0, 1], [1001], 50,
                               [{"bonus": 0, "stage": "REF", "probabilities": [100]}], horizon=50, agent=agent)
    (root / "run.tex").write_text(macros)
    pdf = report.build_pdf(REPORT_TEX, root, tmp_path / "report.pdf")
    text = " ".join(subprocess.run(["pdftotext", str(pdf), "-"], capture_output=True, text=True, check=True).stdout.split())
    assert "FetchReach (FetchReach-v4, episodes of T = 50 steps) a robot arm must move its gripper" in text
    assert "the gripper within 5 cm of the goal" in text
    assert "2 hidden layers of 64 units (Baselines: 3 of 256)" in text and "1 rollout worker whose" in text
    assert "puck" not in text
    assert "Vargas" in text and "Effects of sparse rewards of different magnitudes" in text
    # Counts under count labels, with their lists (was "Training seeds per cell 0, 1").
    assert "Training seeds per cell 2 (seeds 0, 1)" in text and "Test seeds per cell 1 (seed 1001)" in text


QUICK_SERIES = [{"bonus": b, "stage": n, "probabilities": [0, 50]} for b, n in ((-10, "NG"), (-5, "NG"), (-1, "B"), (1, "B"))]
AGENT = {"hidden_layers": 3, "hidden_units": 256, "replay_k": 4, "n_workers": 2}


def _macros(**options: object) -> dict[str, str]:
    arguments = {"run": "r", "env_id": "FetchReach-v4", "train_episodes": 120, "train_seeds": [0, 1],
                 "test_seeds": [1001, 1002], "test_episodes": 50, "series": QUICK_SERIES, "horizon": 50,
                 "agent": AGENT} | options
    text = report.run_macros(**arguments)
    return dict(re.findall(r"^\\newcommand\{\\(\w+)\}\{(.*)\}$", text, flags=re.MULTILINE))


def test_the_report_names_fig3s_series_the_papers_or_the_runs_own() -> None:
    assert _macros()["ProbabilitySeries"] == r"\cell{P:-1:B}, \cell{P:+1:B}, \cell{P:-5:NG}, \cell{P:-10:NG}"
    own = [{"bonus": -3, "stage": "NG", "probabilities": [30]}, {"bonus": 2, "stage": "G", "probabilities": [30]},
           {"bonus": 0, "stage": "REF", "probabilities": [100]}]
    assert _macros(series=own)["ProbabilitySeries"] == r"\cell{P:-3:NG}, \cell{P:+2:G}"


def test_the_interval_caption_names_only_what_is_drawn() -> None:
    two, three = _macros()["IntervalCaption"], _macros(train_seeds=[0, 1, 2])["IntervalCaption"]
    assert "No $t$ interval over training seeds is drawn: it needs 3 seeds, and this run has 2" in two
    assert "Coloured bars" not in two and "Coloured bars: 95\\% $t$ intervals" in three


def test_the_report_says_why_a_run_has_no_learning_speed() -> None:
    table = pd.DataFrame({"N": ["NG", "REF"], "test_success_mean": [0.2, 0.0]})
    note = report.speed_note(table)
    assert note.startswith("This run measures no learning speed: the reference's final test success is 0.000")
    assert "episodes_to_* and reached_* columns empty" in note
    assert report.speed_note(table.assign(test_success_mean=[0.2, 0.6])) == ""
    assert "no reference cell" in report.speed_note(table.iloc[:1])
    assert _macros(speed=note)["SpeedNote"] == latex.tex_escape(note)


def test_provenance_names_the_device_once() -> None:
    provenance = pd.DataFrame({
        "git_commit": ["a" * 40, "a" * 40, "a" * 40], "git_dirty": [False, False, True],
        "hostname": ["node1", "node1", "node2"], "cpu": ["Xeon 8480", "Xeon 8480", "EPYC 9654"],
        "torch_threads": [1, 1, 1], "device_name": ["Xeon 8480", "Xeon 8480", "NVIDIA H100"],
    })
    rows = [line.split(" & ") for line in latex.render_provenance_table(provenance).splitlines() if line.endswith(r"\\")][1:]
    assert [row[0] for row in rows] == ["2", "1"]
    assert rows[0][-1] == r"CPU \\" and rows[1][-1] == r"NVIDIA H100 \\"
    assert rows[1][1] == "aaaaaaaaaaaa (modified)"


def test_provenance_names_every_code_version_of_a_resumed_training() -> None:
    """A training resumed under other code shows each commit, with the episode it took over from."""
    provenance = pd.DataFrame({
        "git_commit": ["a" * 40, "a" * 40], "git_dirty": [False, False],
        "hostname": ["node1", "node1"], "cpu": ["Xeon", "Xeon"], "torch_threads": [1, 1], "device_name": ["Xeon", "Xeon"],
        "code_parts": [f"from episode 0: {'a' * 40}",
                       f"from episode 0: {'a' * 40}; from episode 4000: {'b' * 40} (modified)"],
    })
    rows = [line.split(" & ") for line in latex.render_provenance_table(provenance).splitlines() if line.endswith(r"\\")][1:]
    assert [(row[0], row[1]) for row in rows] == [
        ("1", "aaaaaaaaaaaa"), ("1", "aaaaaaaaaaaa, from episode 4000 bbbbbbbbbbbb (modified)")]


def test_a_training_resumed_on_the_same_code_names_its_commit_once() -> None:
    commit = "c9060f9010242f534b56148acbae71327e93661e"
    parts = f"from episode 0: {commit}; from episode 5440: {commit}; from episode 6000: {'b' * 40}"
    assert latex._code_parts_cell(parts) == "c9060f901024, resumed at episode 5440, from episode 6000 bbbbbbbbbbbb"
