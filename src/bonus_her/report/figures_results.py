"""The paper's result figures, redrawn from the results table: Fig. 1's example episode,
the test and train scatters, the probability panels and the test-reward bars (Figs. 1-4, SI-1)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.colors as mcolors
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from bonus_her.report.figure_specs import probability_panel_series
from bonus_her.report.figures_scatter import label_scatter, scatter_by_bonus
from bonus_her.report.figure_style import (
    BONUS_COLOUR,
    FULL_WIDTH_IN,
    ONE_COLUMN_IN,
    PENALTY_COLOUR,
    REFERENCE_COLOUR,
    REFERENCE_GREY,
    TABLE_COLUMNS,
    bonus_colours,
    bonus_legend,
    is_reference,
    new_figure,
    label_panel_grid,
    save_checked,
    series_of,
    series_title,
)

_PROBABILITY_CMAP = "viridis"
# viridis' last tenth is a pale yellow that vanishes on white; stop short of it.
_PROBABILITY_CMAP_RANGE = (0.0, 0.88)
_BARS_PER_ROW = 40
_BAR_WIDTH_IN = 0.17
EXAMPLE_COLUMNS = ("step", "reward", "bonus_drawn", "reward_with_bonus")


# Not mutated: drawing (marks, sizes, colours, placement; see figure_style).
# pragma: no mutate start
def _step_rewards_figure(example: pd.DataFrame) -> Figure:
    steps = example["step"].to_numpy()
    panels = (
        ("reward", "original reward"),
        ("reward_with_bonus", "with +1 bonus where drawn"),
    )
    figure = new_figure(FULL_WIDTH_IN, 2.3)
    axes_pair = figure.subplots(1, 2, sharey=True)
    low = min(example["reward"].min(), example["reward_with_bonus"].min())
    high = max(example["reward"].max(), example["reward_with_bonus"].max())
    for axes, (column, title) in zip(axes_pair, panels):
        values = example[column].to_numpy()
        colours = np.where(values < 0, PENALTY_COLOUR, np.where(values > 0, BONUS_COLOUR, "0.6"))
        axes.bar(steps, values, width=0.85, color=colours)
        axes.axhline(0, color="black", linewidth=0.6)
        if column == "reward_with_bonus":
            drawn = steps[example["bonus_drawn"].to_numpy() == 1]
            axes.plot(drawn, np.full(len(drawn), high + 0.2), linestyle="none", marker="v", markersize=2.5,
                      color="0.2", label="bonus drawn")
            axes.legend(loc="lower right", frameon=False)
        axes.set_title(f"{title}: return {values.sum():g}")
        axes.set_xlabel("step")
        axes.set_ylim(low - 0.3, high + 0.35)
        axes.set_xlim(steps.min() - 1, steps.max() + 1)
    axes_pair[0].set_ylabel("reward at step")
    return figure


def plot_step_rewards(example: pd.DataFrame, path: Path) -> Path:
    """Fig. 1: how a 50% +1 bonus turns the -1/0 rewards of one real episode around."""
    return save_checked(example, EXAMPLE_COLUMNS, "episode example", lambda: _step_rewards_figure(example), path,
                        refuse_empty=False)


def _test_scatter_figure(table: pd.DataFrame) -> Figure:
    figure = new_figure(ONE_COLUMN_IN, 2.9)
    axes = figure.subplots()
    scatter_by_bonus(axes, table, "test_reward_mean", "test_success_mean")
    label_scatter(axes, table, "test_reward_mean", "test_success_mean")
    axes.set_xlabel("test reward (mean over test seeds)")
    axes.set_ylabel("test success rate")
    return figure


def plot_test_scatter(table: pd.DataFrame, path: Path) -> Path:
    """Fig. 2: do cells that test with a higher reward also succeed more often?"""
    return save_checked(table, TABLE_COLUMNS, "results table", lambda: _test_scatter_figure(table), path, refuse_empty=False)


def _probability_panel(axes: Axes, table: pd.DataFrame, series: str, reference: pd.DataFrame,
                       colours: dict[int, tuple[float, float, float]]) -> None:
    rows = table[series_of(table) == series].sort_values("P")
    axes.set_title(series_title(series))
    axes.set_xlim(-5, 105)
    if not reference.empty:
        axes.axhline(reference["test_success_mean"].iloc[0], color=REFERENCE_COLOUR, linestyle="--",
                     linewidth=1.0, label="HER reference")
    bonus = int(rows["B"].iloc[0])
    axes.errorbar(rows["P"], rows["test_success_mean"], yerr=rows["test_success_std"], marker="o",
                  markersize=3.5, capsize=2, linewidth=1.0, elinewidth=0.8,
                  color=colours[bonus], label=PROBABILITY_LABEL)
    # The spread over test seeds is evaluation noise only; beside it, where there are
    # training seeds to give one, the interval over them, which the claims' tests work on.
    spread = rows[rows["train_seeds"] > 1] if "train_seeds" in rows else rows.iloc[:0]
    if not spread.empty:
        axes.vlines(spread["P"] + TRAINING_INTERVAL_OFFSET, spread["test_success_ci_low"],
                    spread["test_success_ci_high"], color="0.45", linewidth=1.6, label=TRAINING_INTERVAL_LABEL)
        if not reference.empty and reference["train_seeds"].iloc[0] > 1:
            axes.axhspan(reference["test_success_ci_low"].iloc[0], reference["test_success_ci_high"].iloc[0],
                         color=REFERENCE_COLOUR, alpha=0.08, linewidth=0, label=REFERENCE_INTERVAL_LABEL)


PROBABILITY_LABEL = "mean over training seeds, bar: ± std over test seeds"
TRAINING_INTERVAL_LABEL = "95% interval over training seeds"
REFERENCE_INTERVAL_LABEL = "HER reference: 95% interval over training seeds"
# Points along P are 10 or more apart: the training-seed bar sits just right of its point.
TRAINING_INTERVAL_OFFSET = 2.5


def _panel_columns(panels: int) -> int:
    return 1 if panels == 1 else 2 if panels <= 4 else 3 if panels <= 9 else 4


def _probability_figure(table: pd.DataFrame) -> Figure:
    series = probability_panel_series(series_of(table))
    reference = table[is_reference(table)]
    if not series:
        figure = new_figure(ONE_COLUMN_IN, 2.2)
        axes = figure.subplots()
        if not reference.empty:
            axes.axhline(reference["test_success_mean"].iloc[0], color=REFERENCE_COLOUR, linestyle="--",
                         linewidth=1.0)
        axes.text(0.5, 0.5, "no bonus cells in this run", transform=axes.transAxes, ha="center", va="center",
                  color="0.4")
        axes.set_xlabel("P: % of steps without bonus")
        axes.set_ylabel("test success rate")
        return figure
    columns = _panel_columns(len(series))
    rows = math.ceil(len(series) / columns)
    figure = new_figure(FULL_WIDTH_IN if columns > 1 else ONE_COLUMN_IN, 0.9 + 1.75 * rows)
    grid = figure.subplots(rows, columns, sharex=True, sharey=True, squeeze=False)
    # The run's colour of each bonus, as in every other figure (not each series' alone).
    colours = bonus_colours(table.loc[~is_reference(table), "B"])
    for axes, name in zip(grid.flat, series):
        _probability_panel(axes, table, name, reference, colours)
    label_panel_grid(grid, len(series), "P: % of steps without bonus", "test success rate")
    handles, labels = [], []
    for axes in grid.flat:
        for handle, label in zip(*axes.get_legend_handles_labels()):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    # Two entries a row at most: with the training-seed intervals there are four, too wide for one.
    figure.legend(handles, labels, loc="outside lower center", ncols=1 if columns == 1 else min(2, len(handles)),
                  frameon=False)
    return figure


def plot_probability_panels(table: pd.DataFrame, path: Path) -> Path:
    """Fig. 3: how test success moves with P inside each series, against plain HER: the
    paper's four series, or the run's own (figure_specs.probability_panel_series)."""
    return save_checked(table, TABLE_COLUMNS, "results table", lambda: _probability_figure(table), path, refuse_empty=False)


def _line_through_origin(axes: Axes, x: float, y: float) -> None:
    """Dotted line from (0, 0) through (x, y), across the data's range but not beyond it:
    an unclipped line to the far end would stretch the axes far past every point. The origin
    joins the data before the axes are scaled, so the margins are of the whole range and a
    point at its edge is not cut in half by the frame."""
    axes.update_datalim([(0.0, 0.0)])
    axes.autoscale_view()
    x_limits, y_limits = axes.get_xlim(), axes.get_ylim()
    far_x = x_limits[0] if x < 0 else x_limits[1]
    axes.plot([0, far_x], [0, far_x * y / x], linestyle=":", color=REFERENCE_COLOUR, linewidth=1.0, zorder=1)
    axes.set_xlim(x_limits)
    axes.set_ylim(y_limits)


def _train_scatter_figure(table: pd.DataFrame) -> Figure:
    figure = new_figure(ONE_COLUMN_IN, 2.9)
    axes = figure.subplots()
    scatter_by_bonus(axes, table, "train_reward", "train_success")
    reference = table[is_reference(table)]
    if not reference.empty and reference["train_reward"].iloc[0] != 0:
        _line_through_origin(axes, reference["train_reward"].iloc[0], reference["train_success"].iloc[0])
    label_scatter(axes, table, "train_reward", "train_success")
    axes.set_xlabel("train reward (incl. bonuses)")
    axes.set_ylabel("train success rate")
    return figure


def plot_train_scatter(table: pd.DataFrame, path: Path) -> Path:
    """Fig. 4: training reward against training success; the dotted line through the
    reference shows which cells gain more success than reward relative to plain HER."""
    return save_checked(table, TABLE_COLUMNS, "results table", lambda: _train_scatter_figure(table), path, refuse_empty=False)


def _test_reward_bars_figure(table: pd.DataFrame) -> Figure:
    """Bars are split over rows of at most _BARS_PER_ROW, so labels keep their size
    whatever the number of cells; the figure grows taller instead."""
    rows = max(1, math.ceil(len(table) / _BARS_PER_ROW))
    per_row = max(1, math.ceil(len(table) / rows))
    # As wide as its bars need, so that three cells are not three slabs across the page.
    width = min(FULL_WIDTH_IN, max(ONE_COLUMN_IN, 0.9 + _BAR_WIDTH_IN * per_row))
    figure = new_figure(width, 0.6 + 2.1 * rows)
    axes_list = figure.subplots(rows, 1, sharey=True, squeeze=False)[:, 0]
    cells = table[~is_reference(table)]
    colours = bonus_colours(cells["B"]) | {0: mcolors.to_rgb(REFERENCE_GREY)}
    for index, axes in enumerate(axes_list):
        chunk = table.iloc[index * per_row:(index + 1) * per_row]
        positions = np.arange(len(chunk))
        bar_colours = [REFERENCE_COLOUR if n == "REF" else colours[int(b)] for b, n in zip(chunk["B"], chunk["N"])]
        axes.bar(positions, chunk["test_reward_mean"], yerr=chunk["test_reward_std"], color=bar_colours,
                 edgecolor="0.25", linewidth=0.3, error_kw={"elinewidth": 0.6, "capsize": 1.5})
        axes.set_xticks(positions, chunk["cell"].astype(str), rotation=90, fontsize=6)
        axes.set_xlim(-0.7, per_row - 0.3)
        axes.set_ylabel("test reward")
        axes.grid(axis="x", visible=False)
    bonus_legend(figure, {b: c for b, c in colours.items() if b in set(cells["B"].astype(int))},
                  with_reference=bool(is_reference(table).any()), marker="s", loc="outside upper center",
                  ncols=len(colours) + 1)
    return figure


def plot_test_reward_bars(table: pd.DataFrame, path: Path) -> Path:
    """Fig. SI-1: every cell's test reward side by side, with the spread over test seeds."""
    return save_checked(table, TABLE_COLUMNS, "results table", lambda: _test_reward_bars_figure(table), path, refuse_empty=False)
# pragma: no mutate end
