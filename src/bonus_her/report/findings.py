"""The report's Results text, generated from the run: what each claim's test decided (or why
it did not), how each bonus cell did against the reference seed by seed, and every training
seed's final test success in one table."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from bonus_her.common.frames import require_columns
from bonus_her.report.latex import tex_escape
from bonus_her.study.cells import REFERENCE

CLAIM_COLUMNS = ("claim", "estimate", "p_value", "p_adjusted", "look", "verdict", "note")
SEED_COLUMNS = ("cell", "train_seed", "test_success")
TABLE_ID_COLUMNS = ("id", "cell")
# A per-seed table wider than this many columns of numbers is printed the other way round.
MAX_TABLE_COLUMNS = 8


def _signed(value: float) -> str:
    """A difference as the text prints it: 3 decimals, a typeset minus or a plus."""
    rounded = round(float(value), 3) + 0.0
    return f"$-${abs(rounded):.3f}" if rounded < 0 else f"+{rounded:.3f}"


def _p(value: float) -> str:
    return f"{value:.2g}" if value >= 0.001 else f"{value:.1e}"


def _decided(row: pd.Series) -> bool:
    return str(row["verdict"]) in ("supported", "contradicted", "inconclusive") and not pd.isna(row["p_value"])


def _numbered(claims: list[int]) -> str:
    names = [str(claim) for claim in claims]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def claim_sentences(claims: pd.DataFrame) -> list[str]:
    """Each tested claim's verdict with its estimate and p-values; the untested ones, grouped
    by their reason (the claims table's note, else its verdict), with that reason."""
    sentences, untested = [], {}
    for _, row in claims.iterrows():
        if _decided(row):
            sentences.append(f"Claim {int(row['claim'])} is {row['verdict']} at look {int(row['look'])} "
                             f"(estimate {_signed(row['estimate'])}, $p$ = {_p(row['p_value'])}, "
                             f"Holm-adjusted {_p(row['p_adjusted'])}).")
        else:
            reason = row["note"] if isinstance(row["note"], str) and row["note"] else str(row["verdict"])
            untested.setdefault(reason, []).append(int(row["claim"]))
    for reason, numbers in untested.items():
        subject = f"Claim {numbers[0]} is" if len(numbers) == 1 else f"Claims {_numbered(numbers)} are"
        sentences.append(f"{subject} not tested ({tex_escape(reason)}).")
    return sentences


def versus_reference(seeds: pd.DataFrame) -> pd.DataFrame:
    """Per bonus cell (in the run's order), over the training seeds it shares with the
    reference: how many it beat the reference on (higher final test success), and the
    differences cell minus reference (mean, smallest, largest). Empty without a reference."""
    require_columns(seeds, SEED_COLUMNS, "seeds")
    success = seeds.pivot(index="train_seed", columns="cell", values="test_success")
    columns = ["cell", "seeds", "beat", "mean_difference", "low", "high"]
    if REFERENCE.label not in success:
        return pd.DataFrame(columns=columns)
    rows = []
    for cell in dict.fromkeys(seeds["cell"]):
        if cell == REFERENCE.label:
            continue
        difference = (success[cell] - success[REFERENCE.label]).dropna().to_numpy(float)
        if len(difference):
            rows.append({"cell": cell, "seeds": len(difference), "beat": int(np.sum(difference > 0)),
                         "mean_difference": float(difference.mean()), "low": float(difference.min()),
                         "high": float(difference.max())})
    return pd.DataFrame(rows, columns=columns)


def cell_sentence(row: pd.Series) -> str:
    seeds = int(row["seeds"])
    of = f"{int(row['beat'])} of {seeds} training seed{'s' if seeds != 1 else ''}"
    spread = (f"by {_signed(row['mean_difference'])}" if seeds == 1 else
              f"by {_signed(row['mean_difference'])} on average, from {_signed(row['low'])} to {_signed(row['high'])}")
    return f"{tex_escape(row['cell'])} beat the reference on {of}; its final test success differs from the reference's {spread}."


def per_seed_table(seeds: pd.DataFrame, table: pd.DataFrame) -> str:
    """A longtable of every (cell, training seed)'s final test success; cells numbered as in
    the results table. Cells run down the page, seeds across, unless the seeds outnumber both
    MAX_TABLE_COLUMNS and the cells: then the other way round."""
    require_columns(table, TABLE_ID_COLUMNS, "results table")
    ids = dict(zip(table["cell"], table["id"]))
    success = seeds.pivot(index="cell", columns="train_seed", values="test_success")
    success = success.loc[list(dict.fromkeys(seeds["cell"]))]
    names = [f"{int(ids[cell])}: {tex_escape(cell)}" if cell in ids else tex_escape(cell) for cell in success.index]
    seeds_across = success.shape[1] <= max(MAX_TABLE_COLUMNS, success.shape[0])
    frame = success if seeds_across else success.T
    row_names = names if seeds_across else [str(seed) for seed in success.columns]
    column_names = [str(seed) for seed in success.columns] if seeds_across else names
    corner = "cell \\textbackslash{} training seed" if seeds_across else "training seed \\textbackslash{} cell"
    header = " & ".join([corner, *column_names]) + r" \\"
    lines = [r"\begingroup\small\setlength{\tabcolsep}{4pt}",
             rf"\begin{{longtable}}{{@{{}}l{'r' * frame.shape[1]}@{{}}}}",
             r"\caption{Final test success of every training seed (pooled over its test seeds), the unit the "
             r"claims' tests and the intervals over training seeds work on.}\label{tab:seeds}\\",
             r"\toprule", header, r"\midrule", r"\endfirsthead", r"\toprule", header, r"\midrule", r"\endhead",
             r"\bottomrule", r"\endlastfoot"]
    for name, values in zip(row_names, frame.to_numpy(float)):
        numbers = ["--" if math.isnan(value) else f"{value:.3f}" for value in values]
        lines.append(" & ".join([name, *numbers]) + r" \\")
    lines += [r"\end{longtable}", r"\endgroup"]
    return "\n".join(lines) + "\n"


def render_findings(claims: pd.DataFrame, seeds: pd.DataFrame, table: pd.DataFrame) -> str:
    """The Results section's opening, as LaTeX: the claims, the cells against the reference,
    the per-seed table."""
    require_columns(claims, CLAIM_COLUMNS, "claims")
    claim_text = " ".join(claim_sentences(claims))
    compared = versus_reference(seeds)
    if compared.empty:
        cells_text = "This run has no reference cell (100:0:REF) to compare the bonus cells with."
    else:
        cells_text = "Against the reference, seed by seed: " + " ".join(
            cell_sentence(row) for _, row in compared.iterrows())
    return (r"\paragraph{What this run found.} " + claim_text + "\n\n" + cells_text
            + r" Table~\ref{tab:seeds} gives every training seed's final test success." + "\n\n"
            + per_seed_table(seeds, table))
