"""LaTeX parts of the reproduction report, and the report's reproducible PDF build.

The tables are rendered from jinja2 templates whose delimiters are ``((* *))``,
``((( )))`` and ``((= =))``, so LaTeX's own braces need no escaping in them. Numbers are
formatted here, in Python, where the "best value in bold" rule can be tested.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
from collections.abc import Iterable, Mapping, Sequence
from functools import cache
from pathlib import Path

import jinja2
import pandas as pd

from bonus_her.atomic import write_bytes_atomic, write_text_atomic
from bonus_her.errors import UserError

DECIMALS = 3
MISSING = "--"
LATEXMK_TIMEOUT_S = 600
LOG_TAIL_LINES = 30
# Fixed dates in the PDF: pdfTeX reads these instead of the clock.
REPRODUCIBLE_ENV = {"SOURCE_DATE_EPOCH": "0", "FORCE_SOURCE_DATE": "1"}

RESULT_COLUMNS = (
    "id", "P", "B", "N", "test_reward_mean", "test_reward_std", "test_success_mean",
    "test_success_std", "train_reward", "train_success",
)
# Result columns whose highest value is bolded; higher reward and success are better.
BEST_IS_HIGHEST = ("test_reward_mean", "test_success_mean", "train_reward", "train_success")
RESULTS_HEADER = ("Id", "$P$", "$B$", "$N$", "Test reward", "Test success", "Train reward", "Train success")

_SPECIALS = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
    "<": r"\textless{}", ">": r"\textgreater{}",
}
_SPECIALS_PATTERN = re.compile("|".join(re.escape(char) for char in _SPECIALS))


class LatexError(RuntimeError):
    """latexmk failed; the message carries the end of the LaTeX log."""


def tex_escape(text: object) -> str:
    """Make data text (a run name, a stage) safe to typeset as ordinary text."""
    return _SPECIALS_PATTERN.sub(lambda match: _SPECIALS[match.group()], str(text))


@cache
def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("bonus_her", "templates"),
        block_start_string="((*", block_end_string="*))",
        variable_start_string="(((", variable_end_string=")))",
        comment_start_string="((=", comment_end_string="=))",
        trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
        undefined=jinja2.StrictUndefined, autoescape=False,
    )


def _render(template: str, **context: object) -> str:
    return _environment().get_template(template).render(**context)


def signed(bonus: int) -> str:
    """Bonuses read as offsets, so a positive one carries its '+' as in the paper."""
    return f"+{bonus}" if bonus > 0 else str(bonus)


def _tex_minus(text: str) -> str:
    """A typeset minus sign: a bare '-' in text mode prints as a short hyphen."""
    return text.replace("-", "$-$")


def _rounded(value: float) -> float:
    """The value as printed; adding 0.0 turns -0.0 into 0.0 so it never prints '-0.000'."""
    return round(float(value), DECIMALS) + 0.0


def _number(value: float, bold: bool = False) -> str:
    if pd.isna(value):
        return MISSING
    text = _tex_minus(f"{_rounded(value):.{DECIMALS}f}")
    return rf"\textbf{{{text}}}" if bold else text


def _best_mask(values: pd.Series) -> pd.Series:
    """Rows holding the column's best value as printed: ties at 3 decimals all count."""
    printed = values.astype(float).map(lambda value: math.nan if pd.isna(value) else _rounded(value))
    if printed.isna().all():
        return pd.Series(False, index=values.index)
    return printed == printed.max()


def _require(table: pd.DataFrame, columns: Iterable[str]) -> None:
    missing = [column for column in columns if column not in table.columns]
    if missing:
        raise UserError(f"results table lacks column(s) {', '.join(missing)}; it has {', '.join(map(str, table.columns))}")


def _results_row(row: Mapping[str, object], bold: Mapping[str, bool]) -> list[str]:
    def spread(mean: str, std: str) -> str:
        std_text = _number(row[std])
        mean_text = _number(row[mean], bold[mean])
        return mean_text if std_text == MISSING else rf"{mean_text} $\pm$ {std_text}"

    return [
        str(int(row["id"])), str(int(row["P"])), _tex_minus(signed(int(row["B"]))), tex_escape(row["N"]),
        spread("test_reward_mean", "test_reward_std"),
        spread("test_success_mean", "test_success_std"),
        _number(row["train_reward"], bold["train_reward"]),
        _number(row["train_success"], bold["train_success"]),
    ]


def render_results_table(table: pd.DataFrame) -> str:
    """Table SI-1 as a longtable, one row per cell in the table's order."""
    _require(table, RESULT_COLUMNS)
    if table.empty:
        raise UserError("results table has no rows; there is nothing to tabulate")
    masks = {column: _best_mask(table[column]) for column in BEST_IS_HIGHEST}
    rows = [
        _results_row(row, {column: bool(masks[column].loc[index]) for column in BEST_IS_HIGHEST})
        for index, row in table.iterrows()
    ]
    return _render("results_table.tex.j2", header=" & ".join(RESULTS_HEADER) + r" \\", rows=rows)


def _experiment_row(series: Mapping[str, object]) -> dict[str, object]:
    try:
        bonus, stage, probabilities = int(series["bonus"]), str(series["stage"]), list(series["probabilities"])
    except (KeyError, TypeError, ValueError) as error:
        raise UserError(f"grid series {dict(series)!r} needs an integer bonus, a stage and a probability list") from error
    if not probabilities:
        raise UserError(f"grid series {signed(bonus)}:{stage} has no probabilities")
    return {
        "bonus": _tex_minus(signed(bonus)),
        "stage": "HER reference" if stage == "REF" else tex_escape(stage),
        "probabilities": ", ".join(str(int(p)) for p in probabilities),
        "count": len(probabilities),
    }


def render_experiments_table(grid: Sequence[Mapping[str, object]]) -> str:
    """Table 1: which P values each (B, N) series runs, in the grid's order."""
    if not grid:
        raise UserError("the experiment grid is empty; there is nothing to tabulate")
    rows = [_experiment_row(series) for series in grid]
    return _render("experiments_table.tex.j2", rows=rows, total=sum(row["count"] for row in rows))


def write_tex(text: str, path: Path) -> Path:
    """Write a LaTeX part atomically, so the PDF build never reads half a table."""
    path = Path(path)
    write_text_atomic(path, text)
    return path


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
