"""The reproduction report: its run macros and its reproducible PDF build (latexmk).

The LaTeX parts (tables) come from bonus_her.report.latex; this module puts them, the figures and
paper/report.tex in a build directory and compiles them. The same inputs give the same PDF
bytes: dates come from SOURCE_DATE_EPOCH, the report drops the trailer ID, and latexmk's
own rc files are ignored (-norc) so a user's settings cannot change the build.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path

import pandas as pd

from bonus_her.analysis.aggregate import speed_undefined
from bonus_her.analysis.stats import MIN_SEEDS_INTERVAL
from bonus_her.common.atomic import write_bytes_atomic
from bonus_her.common.errors import UserError
from bonus_her.report import latex
from bonus_her.report.figure_specs import probability_panel_series
from bonus_her.report.latex import tex_escape
from bonus_her.study.cells import signed_bonus

LATEXMK_TIMEOUT_S = 600
LOG_TAIL_LINES = 30
# Fixed dates in the PDF: pdfTeX reads these instead of the clock.
REPRODUCIBLE_ENV = {"SOURCE_DATE_EPOCH": "0", "FORCE_SOURCE_DATE": "1"}


class LatexError(RuntimeError):
    """latexmk failed; the message carries the end of the LaTeX log."""


# The report's description of each task: its name, what the robot must do, and what must lie
# within the goal's distance threshold (5 cm in every Fetch task) for a step to succeed.
TASK_TEXT = {
    "FetchPickAndPlace-v4": ("FetchPickAndPlace", "a robot arm must grasp a block and carry it to a goal, possibly in "
                             "the air", "the block"),
    "FetchPush-v4": ("FetchPush", "a robot arm must push a block across a table to a goal", "the block"),
    "FetchReach-v4": ("FetchReach", "a robot arm must move its gripper to a goal in the air", "the gripper"),
    "FetchSlide-v4": ("FetchSlide", "a robot arm must hit a puck so that it slides across a table to a goal out of "
                      "the arm's reach", "the puck"),
}
GOAL_THRESHOLD_CM = 5


def _seeds_text(seeds: Sequence[int]) -> str:
    """A count with its list: '2 (seeds 0, 1)', '1 (seed 0)'."""
    return f"{len(seeds)} (seed{'s' if len(seeds) != 1 else ''} {', '.join(map(str, seeds))})"


def interval_caption(train_seeds: int) -> str:
    """The interval figure's caption (TeX), naming only what is drawn: below
    MIN_SEEDS_INTERVAL training seeds no t interval is."""
    bars = (r"Coloured bars: 95\% $t$ intervals over the training seeds, the unit of replication. "
            if train_seeds >= MIN_SEEDS_INTERVAL else
            rf"No $t$ interval over training seeds is drawn: it needs {MIN_SEEDS_INTERVAL} seeds, and this run has "
            rf"{train_seeds}. ")
    return (r"Mean test success of each cell over its training seeds, one panel per series, against the HER "
            r"reference (dashed line). " + bars + r"Black lines: 95\% Wilson intervals of all the cell's test "
            r"episodes pooled, which show evaluation noise only: they say nothing about how a cell would do with "
            r"another training seed.")


def speed_note(table: pd.DataFrame) -> str:
    """Why this run has no learning speed, for the report's text ('' when it has one)."""
    reference = table[table["N"].astype(str) == "REF"]
    level = float(reference["test_success_mean"].mean()) if len(reference) else float("nan")
    reason = speed_undefined(level)
    return (f"This run measures no learning speed: {reason}. So table.csv and seeds.csv leave their "
            "episodes_to_* and reached_* columns empty, and claims 2 and 5 are not tested." if reason else "")


def run_macros(run: str, env_id: str, train_episodes: int, train_seeds: Sequence[int], test_seeds: Sequence[int],
               test_episodes: int, series: Sequence[Mapping[str, object]], horizon: int,
               agent: Mapping[str, int], speed: str = "") -> str:
    """run.tex: what was run, as macros for the report's text (the task's name and success
    criterion, the agent's REPORTED_AGENT_SETTINGS, the series of Fig. 3, the interval
    figure's caption, and `speed`, why no learning speed was measured, if so), included, so
    the text describes this run."""
    task, goal, target = TASK_TEXT[env_id]
    names = [f"{signed_bonus(int(entry['bonus']))}:{entry['stage']}" for entry in series]
    panels = probability_panel_series(names)
    values = {
        "RunName": run,
        "EnvId": env_id,
        "TaskName": task,
        "TaskGoal": goal,
        "SuccessTarget": target,
        "GoalThreshold": f"{GOAL_THRESHOLD_CM} cm",
        "Horizon": str(horizon),
        "TrainEpisodes": f"{train_episodes:,}",
        "TrainSeeds": _seeds_text(train_seeds),
        "TestSeeds": _seeds_text(test_seeds),
        "TestEpisodes": f"{test_episodes:,}",
        "CellCount": str(sum(len(entry["probabilities"]) for entry in series)),
        "SeriesList": "; ".join(names),
        "HiddenLayers": str(agent["hidden_layers"]),
        "HiddenUnits": f"{agent['hidden_units']:,}",
        "ReplayK": str(agent["replay_k"]),
        "Workers": str(agent["n_workers"]),
        "WorkersText": f"{agent['n_workers']} rollout worker" + ("s" if agent["n_workers"] != 1 else ""),
        "SpeedNote": speed,
    }
    # Already TeX: built here from escaped parts.
    tex = {
        "ProbabilitySeries": ", ".join(rf"\cell{{P:{tex_escape(name)}}}" for name in panels) or "(none: no bonus cells)",
        "IntervalCaption": interval_caption(len(train_seeds)),
    }
    return ("".join(f"\\newcommand{{\\{name}}}{{{tex_escape(value)}}}\n" for name, value in values.items())
            + "".join(f"\\newcommand{{\\{name}}}{{{value}}}\n" for name, value in tex.items()))


def _log_tail(build_dir: Path, job: str, fallback: str) -> str:
    """The log's error lines and its end: where LaTeX says what went wrong."""
    log = build_dir / f"{job}.log"
    lines = log.read_text(errors="replace").splitlines() if log.exists() else fallback.splitlines()
    errors = [line for line in lines if line.startswith("!") or re.match(r"^\S+:\d+: ", line)][:5]
    return "\n".join([*errors, "...", *lines[-LOG_TAIL_LINES:]])


def build_pdf(report_tex: Path, build_dir: Path, out_pdf: Path) -> Path:
    """Compile report_tex inside build_dir (which holds its inputs) into out_pdf.

    The same inputs give the same PDF bytes: dates come from SOURCE_DATE_EPOCH and the
    report itself drops the trailer ID. latexmk's own rc files are ignored (-norc) so a
    user's settings cannot change the build.
    """
    report_tex, build_dir, out_pdf = Path(report_tex), Path(build_dir), Path(out_pdf)
    if not report_tex.is_file():
        raise UserError(f"report source {report_tex} does not exist")
    if not build_dir.is_dir():
        raise UserError(f"build directory {build_dir} does not exist")
    shutil.copyfile(report_tex, build_dir / report_tex.name)
    command = ["latexmk", "-norc", "-pdf", "-interaction=nonstopmode", "-halt-on-error",
               "-file-line-error", report_tex.name]
    try:
        result = subprocess.run(command, cwd=build_dir, env=os.environ | REPRODUCIBLE_ENV,
                                capture_output=True, text=True, timeout=LATEXMK_TIMEOUT_S)
    except FileNotFoundError as error:
        raise LatexError("latexmk is not installed; install latexmk and TeX Live (pdflatex) to build the report") from error
    except subprocess.TimeoutExpired as error:
        raise LatexError(f"latexmk ran over {LATEXMK_TIMEOUT_S} s on {build_dir / report_tex.name}") from error
    built = build_dir / f"{report_tex.stem}.pdf"
    if result.returncode != 0 or not built.is_file():
        tail = _log_tail(build_dir, report_tex.stem, result.stdout + result.stderr)
        raise LatexError(f"LaTeX failed on {build_dir / report_tex.name} (latexmk exit {result.returncode}):\n{tail}")
    write_bytes_atomic(out_pdf, built.read_bytes())
    return out_pdf


def build_report(report_tex: Path, parts: Sequence[Path], figures: Sequence[Path], build_dir: Path,
                 out_pdf: Path) -> Path:
    """A fresh build directory with the LaTeX parts and the figures, then the PDF."""
    build_dir = Path(build_dir)
    if build_dir.exists():
        shutil.rmtree(build_dir)
    (build_dir / "figures").mkdir(parents=True)
    for path in parts:
        shutil.copy(path, build_dir)
    for path in figures:
        shutil.copy(path, build_dir / "figures")
    return build_pdf(Path(report_tex), build_dir, Path(out_pdf))


def write_tables(inputs: Mapping[str, Path], outputs: Mapping[str, Path], settings) -> None:
    """The report's LaTeX parts from the run's table and provenance (inputs by name) and the
    study's settings (run, env_id, train_episodes, train_seeds, test_seeds, test_episodes,
    series, horizon, agent): table.tex, experiments.tex, run.tex and provenance.tex."""
    table = pd.read_csv(inputs["table"])
    latex.write_tex(latex.render_results_table(table), Path(outputs["table"]))
    latex.write_tex(latex.render_experiments_table(settings.series), Path(outputs["experiments"]))
    latex.write_tex(run_macros(settings.run, settings.env_id, settings.train_episodes, settings.train_seeds,
                               settings.test_seeds, settings.test_episodes, settings.series, settings.horizon,
                               settings.agent, speed=speed_note(table)),
                    Path(outputs["run"]))
    latex.write_tex(latex.render_provenance_table(pd.read_csv(inputs["provenance"])), Path(outputs["provenance"]))
