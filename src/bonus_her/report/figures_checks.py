"""The figures the paper has not: the interval estimate of every cell, and the check of the
bonus rule (measured against expected bonus per step)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.patches as mpatches
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from bonus_her.analysis.reward_check import Z_LIMIT
from bonus_her.report.figure_style import (
    FULL_WIDTH_IN,
    ONE_COLUMN_IN,
    REFERENCE_COLOUR,
    bonus_colours,
    is_reference,
    new_figure,
    label_panel_grid,
    save_checked,
    series_of,
    series_title,
)

INTERVAL_COLUMNS = (
    "cell", "P", "B", "N", "train_seeds", "test_success_mean", "test_success_ci_low", "test_success_ci_high",
    "test_success_wilson_low", "test_success_wilson_high",
)
CHECK_COLUMNS = ("cell", "source", "stage", "expected_per_step", "measured_per_step", "rate_z", "flagged")
_INTERVAL_PANEL_COLUMNS = 3
_STAGE_MARKERS = {"NG": "o", "G": "^"}
_Z_SHOWN = 8.0  # |z| beyond this is drawn at the edge of the panel
_FLAG_COLOUR = REFERENCE_COLOUR
# Short enough for a panel a third of the page wide: a longer one ran into the next panel's.
# The caption says it is the mean over training seeds.
INTERVAL_X_LABEL = "mean test success"


def _finite(rows: pd.DataFrame, low: str, high: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lows, highs = rows[low].to_numpy(dtype=float), rows[high].to_numpy(dtype=float)
    return lows, highs, np.isfinite(lows) & np.isfinite(highs)


# Not mutated: drawing (see above), and the figures rule's file I/O.
# pragma: no mutate start
def _interval_panel(axes: Axes, rows: pd.DataFrame, colour: tuple[float, float, float], slots: int) -> None:
    rows = rows.sort_values("P")
    positions = np.arange(len(rows))
    low, high, has_ci = _finite(rows, "test_success_ci_low", "test_success_ci_high")
    axes.barh(positions[has_ci], (high - low)[has_ci], left=low[has_ci], height=0.62, color=colour, alpha=0.8,
              edgecolor="none", zorder=3)
    wilson_low, wilson_high, has_wilson = _finite(rows, "test_success_wilson_low", "test_success_wilson_high")
    axes.hlines(positions[has_wilson], wilson_low[has_wilson], wilson_high[has_wilson], color="black",
                linewidth=2.4, zorder=4)
    axes.vlines(rows["test_success_mean"], positions - 0.31, positions + 0.31, color="black", linewidth=1.1, zorder=5)
    axes.set_yticks(positions, [str(int(p)) for p in rows["P"]])
    axes.set_ylim(slots - 0.5, -0.5)
    axes.grid(axis="y", visible=False)
    axes.tick_params(axis="y", length=0)


def _reference_band(axes: Axes, ref: pd.Series) -> None:
    if np.isfinite(ref["test_success_ci_low"]) and np.isfinite(ref["test_success_ci_high"]):
        axes.axvspan(ref["test_success_ci_low"], ref["test_success_ci_high"], color=REFERENCE_COLOUR,
                     alpha=0.14, linewidth=0, zorder=1)
    axes.axvline(ref["test_success_mean"], color=REFERENCE_COLOUR, linestyle="--", linewidth=1.0, zorder=2)


def _interval_figure(table: pd.DataFrame) -> Figure:
    reference = table[is_reference(table)]
    cells = table[~is_reference(table)]
    names = series_of(cells) if len(cells) else pd.Series(dtype=str)
    series = list(dict.fromkeys(names))
    seeds = int(table["train_seeds"].min())
    if not series:
        # Only the reference: one panel with its line and band, and a note.
        figure = new_figure(ONE_COLUMN_IN, 1.6)
        axes = figure.subplots()
        _reference_band(axes, reference.iloc[0])
        axes.text(0.5, 0.5, "no bonus cells in this run", transform=axes.transAxes, ha="center", va="center",
                  color="0.4")
        axes.set_xlim(-0.02, 1.02)
        axes.set_yticks([])
        axes.set_xlabel(INTERVAL_X_LABEL)
        return figure
    columns = min(_INTERVAL_PANEL_COLUMNS, max(1, len(series)))
    rows = max(1, math.ceil(len(series) / columns))
    counts = [int((names == name).sum()) for name in series]
    # Each row of panels is as tall as its longest series, so a bar has one height everywhere.
    row_slots = [max(counts[row * columns:(row + 1) * columns] + [1]) for row in range(rows)]
    heights = [0.75 + 0.16 * slots for slots in row_slots]
    figure = new_figure(FULL_WIDTH_IN, 0.8 + sum(heights))
    grid = figure.subplots(rows, columns, sharex=True, squeeze=False, gridspec_kw={"height_ratios": heights})
    colours = bonus_colours(cells["B"]) if not cells.empty else {}
    for position, (axes, name) in enumerate(zip(grid.flat, series)):
        slots = row_slots[position // columns]
        if not reference.empty:
            _reference_band(axes, reference.iloc[0])
        members = cells[names == name]
        if members.empty:
            axes.set_yticks([])
            axes.set_ylim(slots - 0.5, -0.5)
        else:
            _interval_panel(axes, members, colours[int(members["B"].iloc[0])], slots)
        axes.set_title(series_title(name))
        axes.set_xlim(-0.02, 1.02)
    for axes in grid.flat[:len(series)]:
        # Every panel keeps its tick labels: a panel above an empty slot is far from any axis.
        axes.xaxis.set_tick_params(labelbottom=True)
    label_panel_grid(grid, len(series), INTERVAL_X_LABEL, "P (%)")
    # The legend names only what is drawn: no t interval below the seeds it needs.
    handles = []
    if np.isfinite(cells["test_success_ci_low"].to_numpy(dtype=float)).any():
        handles.append(mpatches.Patch(color="0.55", alpha=0.8, label=f"95% t interval over training seeds ({seeds})"))
    handles += [
        Line2D([], [], color="black", linewidth=2.4, label="95% Wilson: evaluation noise only"),
        Line2D([], [], color="black", linewidth=1.1, label="mean"),
    ]
    if not reference.empty:
        handles.append(Line2D([], [], color=REFERENCE_COLOUR, linestyle="--", linewidth=1.0, label="HER reference"))
        if np.isfinite(reference[["test_success_ci_low", "test_success_ci_high"]].to_numpy(dtype=float)).all():
            handles.append(mpatches.Patch(color=REFERENCE_COLOUR, alpha=0.14, label="its t interval"))
    figure.legend(handles=handles, loc="outside lower center", ncols=3, frameon=False)
    return figure


def plot_interval_estimates(table: pd.DataFrame, path: Path) -> Path:
    """Each cell's mean test success with its 95% t interval over training seeds (none below
    stats.MIN_SEEDS_INTERVAL seeds) and the Wilson interval of its pooled test episodes
    (evaluation noise only), one panel per series, against the HER reference."""
    return save_checked(table, INTERVAL_COLUMNS, "results table", lambda: _interval_figure(table), path)


def _reward_check_figure(check: pd.DataFrame) -> Figure:
    rows = check[np.isfinite(check["measured_per_step"].to_numpy(dtype=float))]
    figure = new_figure(FULL_WIDTH_IN, 2.9)
    left, right = figure.subplots(1, 2)
    expected = rows["expected_per_step"].to_numpy(dtype=float)
    measured = rows["measured_per_step"].to_numpy(dtype=float)
    z = np.clip(np.nan_to_num(rows["rate_z"].to_numpy(dtype=float), nan=0.0), -_Z_SHOWN, _Z_SHOWN)
    flagged = rows["flagged"].to_numpy(dtype=bool)
    bonuses = rows["B"].astype(int) if "B" in rows.columns else pd.Series(0, index=rows.index)
    colours = bonus_colours(bonuses) if len(rows) else {}
    if len(rows):
        span = (min(expected.min(), measured.min()), max(expected.max(), measured.max()))
        pad = 0.05 * max(span[1] - span[0], 1.0)
        line = np.array([span[0] - pad, span[1] + pad])
        left.plot(line, line, color="0.5", linewidth=0.8, linestyle=":", zorder=1, label="measured = expected")
        left.set_xlim(*line)
        left.set_ylim(*line)
    right.axhspan(-Z_LIMIT, Z_LIMIT, color="0.93", linewidth=0, zorder=0)
    for bound in (-Z_LIMIT, Z_LIMIT):
        right.axhline(bound, color="0.45", linestyle="--", linewidth=0.8, zorder=1)
    stages = rows["stage"].astype(str).to_numpy()
    replayed = rows["source"].astype(str).to_numpy() == "replay"
    for stage, marker in _STAGE_MARKERS.items():
        for hollow in (False, True):
            chosen = (stages == stage) & (replayed == hollow)
            if not chosen.any():
                continue
            colour = [colours[int(b)] for b in bonuses[chosen]]
            # Replayed transitions hollow, so they stay visible on top of the rollout points.
            style = ({"facecolors": "none", "edgecolors": colour, "linewidths": 0.9} if hollow
                     else {"c": colour, "edgecolors": "0.25", "linewidths": 0.4})
            for axes, y in ((left, measured), (right, z)):
                axes.scatter(expected[chosen], y[chosen], marker=marker, s=18, zorder=3, **style)
    for axes, y in ((left, measured), (right, z)):
        axes.scatter(expected[flagged], y[flagged], marker="o", s=70, facecolors="none", edgecolors=_FLAG_COLOUR,
                     linewidths=1.2, zorder=4)
    labels = rows["cell"].astype(str).to_numpy()
    for x, y, label in list(zip(expected[flagged], z[flagged], labels[flagged]))[:12]:
        right.annotate(label, (x, y), xytext=(4, 3), textcoords="offset points", fontsize=6, color=_FLAG_COLOUR)
    left.set_xlabel("expected reward per step")
    left.set_ylabel("measured reward per step")
    left.set_title("training reward per step, by cell and stage")
    right.set_xlabel("expected reward per step")
    right.set_ylabel("bonus-rate deviation (standard errors)")
    right.set_title(f"z score; |z| > {_Z_SHOWN:g} drawn at the edge")
    right.set_ylim(-_Z_SHOWN - 0.8, _Z_SHOWN + 0.8)
    handles = [
        Line2D([], [], linestyle="none", marker=marker, markersize=4.5, markerfacecolor="0.8",
               markeredgecolor="0.25", markeredgewidth=0.4, label=f"stage {stage}")
        for stage, marker in _STAGE_MARKERS.items()
    ]
    handles += [
        Line2D([], [], linestyle="none", marker="o", markersize=4.5, markerfacecolor="none",
               markeredgecolor="0.25", markeredgewidth=0.9, label="replayed (hollow)"),
        Line2D([], [], linestyle="none", marker="o", markersize=7, markerfacecolor="none",
               markeredgecolor=_FLAG_COLOUR, markeredgewidth=1.2, label=f"flagged ({int(flagged.sum())})"),
        Line2D([], [], color="0.5", linewidth=0.8, linestyle=":", label="measured = expected"),
        mpatches.Patch(color="0.93", label=f"|z| <= {Z_LIMIT:g}"),
    ]
    figure.legend(handles=handles, loc="outside lower center", ncols=len(handles), frameon=False)
    return figure


def plot_reward_check(check: pd.DataFrame, path: Path) -> Path:
    """Measured against expected training reward per step, one point per row of the check
    (rollout filled, replayed transitions hollow), with the bonus rate's deviation in
    standard errors beside it; flagged rows are ringed in red."""
    return save_checked(check, CHECK_COLUMNS, "reward check", lambda: _reward_check_figure(check), path)
# pragma: no mutate end
