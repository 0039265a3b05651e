"""LaTeX parts of the reproduction report: its tables, rendered from the run's CSV files.

The tables are rendered from jinja2 templates whose delimiters are ``((* *))``,
``((( )))`` and ``((= =))``, so LaTeX's own braces need no escaping in them. Numbers are
formatted here, in Python, where the "best value in bold" rule can be tested.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path

import jinja2
import pandas as pd

from bonus_her.analysis.aggregate import NO_CHECKOUT
from bonus_her.analysis.claim_data import ALPHA
from bonus_her.analysis.stats import MIN_SEEDS_SHAPE
from bonus_her.common.atomic import write_text_atomic
from bonus_her.common.errors import UserError
from bonus_her.common.frames import require_columns
from bonus_her.study.cells import signed_bonus

DECIMALS = 3
MISSING = "--"

RESULT_COLUMNS = (
    "id", "P", "B", "N", "test_reward_mean", "test_reward_std", "test_success_mean",
    "test_success_std", "train_reward", "train_success",
)
# Result columns whose highest value is bolded: those where higher is better for the reader.
# Not the train reward: it counts the bonuses, so a positive bonus inflates it.
BEST_IS_HIGHEST = ("test_reward_mean", "test_success_mean", "train_success")
RESULTS_HEADER = ("Id", "$P$", "$B$", "$N$", "Test reward", "Test success", "Train reward", "Train success")

_SPECIALS = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
    "<": r"\textless{}", ">": r"\textgreater{}",
}
_SPECIALS_PATTERN = re.compile("|".join(re.escape(char) for char in _SPECIALS))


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


def _tex_minus(text: str) -> str:
    """A typeset minus sign: a bare '-' in text mode prints as a short hyphen."""
    return text.replace("-", "$-$")


def _rounded(value: float, decimals: int = DECIMALS) -> float:
    """The value as printed; adding 0.0 turns -0.0 into 0.0 so it never prints '-0.000'."""
    return round(float(value), decimals) + 0.0


def _number(value: object, decimals: int = DECIMALS, plus: bool = False, bold: bool = False) -> str:
    """The one number format of the tables: fixed decimals, a typeset minus, '+' on request
    (differences), '--' if missing, infinities as a signed infinity sign, bold on request."""
    if value is None or pd.isna(value):
        return MISSING
    number = float(value)
    if math.isinf(number):
        return "$-\\infty$" if number < 0 else ("$+\\infty$" if plus else "$\\infty$")
    number = _rounded(number, decimals)
    text = _tex_minus(f"{number:+.{decimals}f}" if plus and number != 0 else f"{number:.{decimals}f}")
    return rf"\textbf{{{text}}}" if bold else text


def _best_mask(values: pd.Series) -> pd.Series:
    """Rows holding the column's best value as printed: ties at 3 decimals all count."""
    printed = values.astype(float).map(lambda value: math.nan if pd.isna(value) else _rounded(value))
    if printed.isna().all():
        return pd.Series(False, index=values.index)
    return printed == printed.max()



def _results_row(row: Mapping[str, object], bold: Mapping[str, bool]) -> list[str]:
    def spread(mean: str, std: str) -> str:
        std_text = _number(row[std])
        mean_text = _number(row[mean], bold=bold[mean])
        return mean_text if std_text == MISSING else rf"{mean_text} $\pm$ {std_text}"

    return [
        str(int(row["id"])), str(int(row["P"])), _tex_minus(signed_bonus(int(row["B"]))), tex_escape(row["N"]),
        spread("test_reward_mean", "test_reward_std"),
        spread("test_success_mean", "test_success_std"),
        _number(row["train_reward"]),
        _number(row["train_success"], bold=bold["train_success"]),
    ]


def render_results_table(table: pd.DataFrame) -> str:
    """Table SI-1 as a longtable, one row per cell in the table's order."""
    require_columns(table, RESULT_COLUMNS, "results table")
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
        raise UserError(f"grid series {signed_bonus(bonus)}:{stage} has no probabilities")
    return {
        "bonus": _tex_minus(signed_bonus(bonus)),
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


# ---- comparison with the paper, claims, reward check -------------------------------------

COMPARISON_METRICS = (
    ("test_reward", "Test reward", 2),
    ("test_success", "Test success", 3),
    ("train_reward", "Train reward", 2),
    ("train_success", "Train success", 3),
)
# Status of a comparison row -> its mark after the cell name, and the legend text.
STATUS_MARKS = {
    "suspicious": ("*", "the paper's row repeats the test numbers and train success of another row"),
    "not reported": (r"\dagger", "the paper reports no result for this cell"),
}
# The mark on a difference whose paper value lies outside this run's prediction interval.
OUTSIDE_MARK = r"\circ"
CLAIM_TABLE_COLUMNS = ("claim", "statement", "test", "estimate", "p_value", "p_adjusted", "look", "alpha", "n", "n_unit",
                       "verdict")
REWARD_CHECK_COLUMNS = (
    "cell", "source", "goal", "stage", "steps", "expected_per_step", "measured_per_step", "expected_bonus_rate",
    "bonus_rate", "expected_bonus_steps", "bonus_steps", "rate_z", "flagged",
)
_ROW_SOURCES = {("rollout", "original"): "rollout", ("replay", "original"): "replay, goal kept",
                ("replay", "relabelled"): "replay, relabelled"}



def _cell_name(label: object) -> str:
    return rf"\texttt{{{tex_escape(label)}}}"


def _comparison_marks(row: Mapping[str, object]) -> str:
    marks = [STATUS_MARKS[str(row["status"])][0]] if str(row["status"]) in STATUS_MARKS else []
    if bool(row.get("paper_suspicious", False)) and str(row["status"]) != "suspicious":
        marks.insert(0, STATUS_MARKS["suspicious"][0])
    return f"$^{{{''.join(marks)}}}$" if marks else ""


def _comparison_basis(comparison: pd.DataFrame, protocol_differences: Sequence[str]) -> str:
    """One sentence for the caption: on what basis the differences are (or are not) shown."""
    basis = comparison["basis"].astype(str)
    seeds = comparison["train_seeds"].dropna()
    if (basis == "not comparable").any():
        reasons = tex_escape("; ".join(protocol_differences))
        return (r"This run is \emph{not comparable} with the paper (" + reasons + "): its numbers are shown beside "
                r"the paper's, but no differences.")
    if (basis == "prediction interval").any():
        return (rf"$\Delta$ is marked $^{{{OUTSIDE_MARK}}}$ where the paper's value (one training seed) lies "
                rf"outside this run's 95\% prediction interval for one new training seed "
                rf"({int(seeds.min())} seeds).")
    return (rf"The differences are \emph{{descriptive}}: with fewer than {MIN_SEEDS_SHAPE} training seeds this "
            r"run gives no interval for one new seed, so a difference alone says nothing about agreement.")


def _difference(row: Mapping[str, object], metric: str, decimals: int) -> str:
    text = _number(row[f"{metric}_difference"], decimals, plus=True)
    outside = row.get(f"{metric}_paper_in_pi")
    return f"{text}$^{{{OUTSIDE_MARK}}}$" if outside is not None and not pd.isna(outside) and not bool(outside) else text


def render_comparison_table(comparison: pd.DataFrame, protocol_differences: Sequence[str] = (),
                            untrained: int = 0, run_ids: Mapping[str, int] | None = None) -> str:
    """This run beside the paper's Table SI-1: one longtable row per comparison row (in its
    order: the cells this run trained), paper value, reproduced value and their difference
    for each metric, with marks for suspicious and not reported rows and for paper values
    outside this run's prediction interval, explained under the table with the basis of the
    differences (protocol_differences: how the run's training differs from the paper's, if it
    does) and, in one line, the number of the paper's cells this run did not train. With
    `run_ids` (cell -> its id in this run's results table), a row is numbered as in that table
    and the paper's number follows the cell's name; otherwise it is numbered as in the paper."""
    needed = ["cell", "paper_id", "status", "basis", "train_seeds"] + [
        f"{metric}_{part}" for metric, _, _ in COMPARISON_METRICS for part in ("paper", "reproduced", "difference")
    ]
    require_columns(comparison, needed, "comparison")
    if comparison.empty:
        raise UserError("comparison has no rows; there is nothing to tabulate")
    rows = []
    for _, row in comparison.iterrows():
        paper_id = MISSING if pd.isna(row["paper_id"]) else str(int(row["paper_id"]))
        if run_ids is None:
            cells = [paper_id, _cell_name(row["cell"]) + _comparison_marks(row)]
        else:
            paper = "" if paper_id == MISSING else rf" {{\scriptsize(paper {paper_id})}}"
            cells = [str(int(run_ids[row["cell"]])), _cell_name(row["cell"]) + _comparison_marks(row) + paper]
        for metric, _, decimals in COMPARISON_METRICS:
            cells += [_number(row[f"{metric}_paper"], decimals), _number(row[f"{metric}_reproduced"], decimals),
                      _difference(row, metric, decimals)]
        rows.append(cells)
    statuses = comparison["status"].astype(str)
    counts = {status: int((statuses == status).sum()) for status in ("reported", *STATUS_MARKS)}
    if "paper_suspicious" in comparison.columns:
        counts["suspicious"] = int(comparison["paper_suspicious"].astype(bool).sum())
    legend = "; ".join(f"$^{{{mark}}}$ {text} ({counts[status]})" for status, (mark, text) in STATUS_MARKS.items())
    legend += f". {untrained_line(untrained)}" if untrained else ""
    groups = " & ".join(rf"\multicolumn{{3}}{{c}}{{{title}}}" for _, title, _ in COMPARISON_METRICS)
    rules = "".join(rf"\cmidrule(lr){{{3 * i + 3}-{3 * i + 5}}}" for i in range(len(COMPARISON_METRICS)))
    parts = " & ".join([r"paper & ours & $\Delta$"] * len(COMPARISON_METRICS))
    header = "\n".join([rf" & & {groups} \\", rules, rf"Id & Cell & {parts} \\"])
    columns = 2 + 3 * len(COMPARISON_METRICS)
    numbering = ("Id: the cell's number in this run, as in every other table; the paper's number in its Table "
                 "SI-1 follows the cell's name." if run_ids is not None else "Id: the cell's number in the paper's "
                 "Table SI-1.")
    return _render("comparison_table.tex.j2", spec="@{}rl" + "rrr" * len(COMPARISON_METRICS) + "@{}",
                   header=header, columns=columns, rows=rows, legend=legend, numbering=numbering,
                   basis=_comparison_basis(comparison, protocol_differences))


def untrained_line(count: int) -> str:
    """The one line that stands for the paper's cells a run did not train."""
    return f"The paper's {count} other {'cell' if count == 1 else 'cells'} {'was' if count == 1 else 'were'} not trained by this run"


def _p_value(value: object) -> str:
    if value is None or pd.isna(value):
        return MISSING
    return "$<$0.001" if float(value) < 0.001 else f"{float(value):.3f}"


def render_claims_table(claims: pd.DataFrame) -> str:
    """The five claims: statement, test, estimate, p-value and Holm-adjusted p-value, n and
    verdict (with its note, when there is one), one longtable row per claim; long text wraps."""
    require_columns(claims, CLAIM_TABLE_COLUMNS, "claims")
    if claims.empty:
        raise UserError("claims table has no rows; there is nothing to tabulate")
    rows = []
    for _, row in claims.iterrows():
        note = str(row.get("note", "") or "") if not pd.isna(row.get("note", "")) else ""
        verdict = rf"\textbf{{{tex_escape(row['verdict'])}}}"
        if note:
            verdict += rf"\newline{{\footnotesize {tex_escape(note)}}}"
        rows.append([
            str(int(row["claim"])), tex_escape(row["statement"]), tex_escape(row["test"]),
            _number(row["estimate"], DECIMALS),
            rf"{_p_value(row['p_value'])}\newline {_p_value(row['p_adjusted'])}",
            # A test that did not run used no runs: "--", not "0 training runs".
            rf"{int(row['n'])}\newline {tex_escape(row['n_unit'])}" if int(row["n"]) else MISSING, verdict,
        ])
    return _render("claims_table.tex.j2", rows=rows, looks=_looks_sentence(claims))


def _looks_sentence(claims: pd.DataFrame) -> str:
    """What a sequential design's looks mean for the table; empty for a study of one look."""
    if claims["look"].max() == 1 and (claims["alpha"] == ALPHA).all():
        return ""
    level = ", ".join(f"{alpha:g}" for alpha in sorted(set(claims["alpha"])))
    return (rf" Sequential design: training seeds come in blocks and the claims are tested after each block "
            rf"(a look) at that look's own level ({tex_escape(level)} here), a claim decided at one look keeping "
            rf"its verdict; this run is at look {int(claims['look'].max())}, and each verdict's look is in its "
            rf"note. The looks' levels sum to 0.05 at most, so with no claim true the chance of any false verdict "
            rf"over all looks is at most 0.05.")


def render_reward_check_table(check: pd.DataFrame) -> str:
    """The bonus-rule check: one longtable row per row of the check (rollout steps, and
    replayed transitions with their goal kept or relabelled, per stage), expected against
    measured reward per step and bonus rate, the bonus count against the one the rule
    fixes, the rate's z score and the flag."""
    require_columns(check, REWARD_CHECK_COLUMNS, "reward check")
    if check.empty:
        raise UserError("reward check has no rows; there is nothing to tabulate")
    rows = []
    for _, row in check.iterrows():
        expected_count = row["expected_bonus_steps"]
        count = str(int(row["bonus_steps"]))
        if not pd.isna(expected_count):
            count += f" / {int(expected_count)}"
        rows.append([
            _cell_name(row["cell"]), _ROW_SOURCES.get((str(row["source"]), str(row["goal"])), tex_escape(row["source"])),
            tex_escape(row["stage"]), str(int(row["steps"])),
            _number(row["expected_per_step"], 4), _number(row["measured_per_step"], 4),
            _number(row["expected_bonus_rate"], 3), _number(row["bonus_rate"], 4), count,
            _number(row["rate_z"], 2, plus=True), r"\textbf{yes}" if bool(row["flagged"]) else "",
        ])
    flagged_count = int(check["flagged"].astype(bool).sum())
    return _render("reward_check_table.tex.j2", rows=rows, flagged=flagged_count, total=len(check))


PROVENANCE_HEADER = ("Trainings", "Code (git commit)", "Host", "CPU", "Threads", "Device")


def _short_commit(commit: str) -> str:
    return commit if commit == NO_CHECKOUT else commit[:12]


_CODE_PART = re.compile(r"from episode (\d+): (.+?)( \(modified\))?")


def _code_parts_cell(parts: str) -> str:
    """provenance.csv's code_parts ("from episode 0: <commit>; from episode 4000: <commit>
    (modified)") as short commits: the first alone, each later one with the episode it took over
    from, its commit named only where it differs from the part before (a training resumed on
    the same code is "resumed at episode N", which keeps the table within the page)."""
    shown, previous = [], None
    for index, part in enumerate(parts.split("; ")):
        match = _CODE_PART.fullmatch(part)
        if match is None:
            return parts
        commit = f"{_short_commit(match[2])}{match[3] or ''}"
        if index == 0:
            shown.append(commit)
        elif commit == previous:
            shown.append(f"resumed at episode {match[1]}")
        else:
            shown.append(f"from episode {match[1]} {commit}")
        previous = commit
    return ", ".join(shown)


def _ragged(width: float) -> str:
    """A column that wraps its text, ragged right, at this fraction of the line width."""
    return rf">{{\raggedright\arraybackslash}}p{{{width:.2f}\linewidth}}"


def render_provenance_table(provenance: pd.DataFrame) -> str:
    """Where the trainings ran: one row per distinct (commit, host, CPU, threads, device),
    with the number of trainings. Not deterministic across machines, so kept out of every
    table the tests compare byte for byte."""
    require_columns(provenance, ("git_commit", "git_dirty", "hostname", "cpu", "torch_threads", "device_name"),
                    "provenance")
    frame = provenance.fillna({"git_commit": NO_CHECKOUT, "git_dirty": False})
    code = [f"{_short_commit(str(commit))}{' (modified)' if str(dirty) == 'True' else ''}"
            for commit, dirty in zip(frame["git_commit"], frame["git_dirty"])]
    if "code_parts" in frame:
        code = [_code_parts_cell(parts) if isinstance(parts, str) else start
                for parts, start in zip(frame["code_parts"], code)]
    keys = pd.DataFrame({"code": code, "host": frame["hostname"].astype(str), "cpu": frame["cpu"].astype(str),
                         "threads": frame["torch_threads"].astype(str),
                         # A CPU training's device is the CPU already named: say so instead of repeating it.
                         "device": ["CPU" if device == cpu else device
                                    for device, cpu in zip(frame["device_name"].astype(str), frame["cpu"].astype(str))]})
    grouped = keys.value_counts(sort=False).reset_index(name="count")
    rows = [[str(int(row["count"])), *(tex_escape(row[name]) for name in ("code", "host", "cpu", "threads", "device"))]
            for _, row in grouped.iterrows()]
    body = "\n".join(" & ".join(row) + r" \\" for row in rows)
    # Wrapping columns whose widths, with the others' natural widths, stay within \linewidth.
    return (r"\begin{tabular}{@{}r" + _ragged(0.36) + "l" + _ragged(0.16) + "r" + _ragged(0.10) + "@{}}\n" r"\toprule" "\n"
            + " & ".join(PROVENANCE_HEADER) + r" \\" "\n" r"\midrule" "\n" + body + "\n" r"\bottomrule" "\n"
            r"\end{tabular}" "\n")
