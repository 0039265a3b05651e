"""The paper's figures, redrawn from the aggregated results as vector PDFs.

Each public ``plot_*`` function takes the aggregate step's data frames and one output path
and writes exactly one PDF. The PDFs are written atomically (a half-written figure never
replaces a good one) and are byte-identical on rerun, so Snakemake and readers of the
report can trust that an unchanged figure means unchanged data.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import matplotlib
import matplotlib.colors as mcolors
import matplotlib.patches as mpatches
import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter

from bonus_her.atomic import write_atomic
from bonus_her.cells import Cell, signed_bonus
from bonus_her.errors import UserError
from bonus_her.frames import require_columns
from bonus_her.figure_specs import FIGURES
from bonus_her.reward_check import Z_LIMIT

ONE_COLUMN_IN = 3.4
FULL_WIDTH_IN = 7.0
REFERENCE_COLOUR = "#d62728"
REFERENCE_GREY = "0.45"
# The two ends of the bonus palette, for the -1 and +1 steps of Fig. 1.
_PENALTY_COLOUR = "#5e3c99"
_BONUS_COLOUR = "#e66101"
_BONUS_PALETTE = "PuOr_r"
_PROBABILITY_CMAP = "viridis"
# viridis' last tenth is a pale yellow that vanishes on white; stop short of it.
_PROBABILITY_CMAP_RANGE = (0.0, 0.88)
_BARS_PER_ROW = 40
_CURVE_COLUMNS = 4

# Fixed fonts, no timestamps and a fixed hash salt make the PDF bytes a function of the data.
STYLE: dict[str, object] = {
    "pdf.fonttype": 42,
    "svg.hashsalt": "bonus-her",
    "font.family": "DejaVu Sans",
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "legend.fontsize": 7,
    "legend.title_fontsize": 7,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "axes.axisbelow": True,
    "grid.color": "0.9",
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.2,
    "savefig.bbox": "standard",
}
PDF_METADATA: dict[str, str | None] = {
    "Creator": "bonus-her",
    "Producer": "bonus-her (matplotlib pdf backend)",
    "CreationDate": None,
    "ModDate": None,
}

TABLE_COLUMNS = (
    "cell", "P", "B", "N", "test_reward_mean", "test_reward_std",
    "test_success_mean", "test_success_std", "train_reward", "train_success",
)
NEEDED_CURVE_COLUMNS = ("P", "B", "N", "train_seed", "episodes", "test_success_rate")
EXAMPLE_COLUMNS = ("step", "reward", "bonus_drawn", "reward_with_bonus")
PAPER_PANEL_SERIES = ("-1:B", "+1:B", "-5:NG", "-10:NG")



def _new_figure(width: float, height: float) -> Figure:
    """A figure outside pyplot: no GUI backend is ever touched (headless runs need no
    Agg switch) and nothing global keeps the figure alive after it is saved."""
    return Figure(figsize=(width, height), layout="constrained")


def _save(build: Callable[[], Figure], path: Path) -> Path:
    """Build and write the figure under STYLE; the style never leaks into the caller."""
    path = Path(path)
    with matplotlib.rc_context(STYLE):
        figure = build()
        write_atomic(path, lambda file: figure.savefig(file, format="pdf", metadata=PDF_METADATA), mode="wb")
    return path


def bonus_colours(bonuses: Iterable[int]) -> dict[int, tuple[float, float, float]]:
    """Diverging, colour-blind safe colours: the k-th bonus nearest zero on either side
    gets the same strength, so -1 and +1 look alike apart from their hue."""
    values = sorted({int(b) for b in bonuses})
    negatives = sorted((b for b in values if b < 0), reverse=True)
    positives = [b for b in values if b > 0]
    depth = max(len(negatives), len(positives), 1)
    # Two extra shades beside the (almost white) centre are skipped to keep points visible.
    palette = sns.color_palette(_BONUS_PALETTE, 2 * depth + 3)
    centre = depth + 1
    colours = {b: palette[centre - 1 - rank] for rank, b in enumerate(negatives, start=1)}
    colours |= {b: palette[centre + 1 + rank] for rank, b in enumerate(positives, start=1)}
    if 0 in values:
        colours[0] = mcolors.to_rgb(REFERENCE_GREY)
    return colours


def _cells(frame: pd.DataFrame) -> list[Cell]:
    return [Cell(int(p), int(b), str(n)) for p, b, n in zip(frame["P"], frame["B"], frame["N"])]


def _is_reference(frame: pd.DataFrame) -> pd.Series:
    return pd.Series([cell.is_reference for cell in _cells(frame)], index=frame.index, dtype=bool)


def _series_of(frame: pd.DataFrame) -> pd.Series:
    """The paper's series name 'B:N' of each row (with '+' on positive bonuses)."""
    return pd.Series([cell.series for cell in _cells(frame)], index=frame.index, dtype=object)


def _parse_series(series: str) -> str:
    """Normalise a user's series name ('1:B' -> '+1:B') by parsing it as a cell."""
    return Cell.parse(f"0:{series}").series


# Not mutated: drawing (marks, sizes, colours, placement), which mutants change by the hundred
# without changing a number. What each figure plots is pinned by test_figure_data; the data
# preparation around it (colours by bonus, series, seed bands, finite intervals) is mutated.
# pragma: no mutate start
def _bonus_legend(axes: Axes | Figure, colours: dict[int, tuple[float, float, float]], with_reference: bool,
                  marker: str = "o", **placement: object) -> None:
    """Legend of the bonus colours; marker matches what is drawn ('o' points, 's' bars)."""
    handles = [
        Line2D([], [], linestyle="none", marker=marker, markersize=4.5, markerfacecolor=colours[b],
               markeredgecolor="0.25", markeredgewidth=0.4, label=signed_bonus(b))
        for b in sorted(colours) if b != 0
    ]
    if with_reference:
        handles.append(_reference_handle("*" if marker == "o" else marker))
    options: dict[str, object] = {"loc": "best", "frameon": False, "handletextpad": 0.2,
                                  "borderaxespad": 0.2, "labelspacing": 0.25} | placement
    axes.legend(handles=handles, title="bonus B", **options)


def _reference_handle(marker: str) -> Line2D:
    return Line2D([], [], linestyle="none", marker=marker, markersize=8 if marker == "*" else 4.5,
                  markerfacecolor=REFERENCE_COLOUR,
                  markeredgecolor="black", markeredgewidth=0.5, label="HER ref.")


def _scatter_by_bonus(axes: Axes, table: pd.DataFrame, x: str, y: str) -> None:
    """One point per cell coloured by bonus; the reference is a large red star on top."""
    cells = table[~_is_reference(table)]
    colours = bonus_colours(cells["B"])
    axes.scatter(cells[x], cells[y], c=[colours[int(b)] for b in cells["B"]], s=16,
                 edgecolors="0.25", linewidths=0.4, zorder=2)
    reference = table[_is_reference(table)]
    axes.scatter(reference[x], reference[y], marker="*", s=90, color=REFERENCE_COLOUR,
                 edgecolors="black", linewidths=0.5, zorder=3)
    _bonus_legend(axes, colours, with_reference=not reference.empty)


def _step_rewards_figure(example: pd.DataFrame) -> Figure:
    steps = example["step"].to_numpy()
    panels = (
        ("reward", "original reward"),
        ("reward_with_bonus", "with +1 bonus where drawn"),
    )
    figure = _new_figure(FULL_WIDTH_IN, 2.3)
    axes_pair = figure.subplots(1, 2, sharey=True)
    low = min(example["reward"].min(), example["reward_with_bonus"].min())
    high = max(example["reward"].max(), example["reward_with_bonus"].max())
    for axes, (column, title) in zip(axes_pair, panels):
        values = example[column].to_numpy()
        colours = np.where(values < 0, _PENALTY_COLOUR, np.where(values > 0, _BONUS_COLOUR, "0.6"))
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
    require_columns(example, EXAMPLE_COLUMNS, "episode example")
    return _save(lambda: _step_rewards_figure(example), path)


def _test_scatter_figure(table: pd.DataFrame) -> Figure:
    figure = _new_figure(ONE_COLUMN_IN, 2.9)
    axes = figure.subplots()
    _scatter_by_bonus(axes, table, "test_reward_mean", "test_success_mean")
    axes.set_xlabel("test reward (mean over test seeds)")
    axes.set_ylabel("test success rate")
    return figure


def plot_test_scatter(table: pd.DataFrame, path: Path) -> Path:
    """Fig. 2: do cells that test with a higher reward also succeed more often?"""
    require_columns(table, TABLE_COLUMNS, "results table")
    return _save(lambda: _test_scatter_figure(table), path)


def _probability_panel(axes: Axes, table: pd.DataFrame, series: str, reference: pd.DataFrame) -> None:
    rows = table[_series_of(table) == series].sort_values("P")
    axes.set_title(f"[xx:{series}]")
    axes.set_xlim(-5, 105)
    if not reference.empty:
        axes.axhline(reference["test_success_mean"].iloc[0], color=REFERENCE_COLOUR, linestyle="--",
                     linewidth=1.0, label="HER reference")
    if rows.empty:
        axes.text(0.5, 0.5, "not run", transform=axes.transAxes, ha="center", va="center", color="0.4")
        return
    bonus = int(rows["B"].iloc[0])
    axes.errorbar(rows["P"], rows["test_success_mean"], yerr=rows["test_success_std"], marker="o",
                  markersize=3.5, capsize=2, linewidth=1.0, elinewidth=0.8,
                  color=bonus_colours([bonus])[bonus], label="test success, mean ± std over test seeds")


def _probability_figure(table: pd.DataFrame, series: Sequence[str]) -> Figure:
    if len(series) != 4:
        raise UserError(f"the probability figure has 4 panels; got {len(series)} series: {', '.join(series)}")
    figure = _new_figure(FULL_WIDTH_IN, 4.4)
    grid = figure.subplots(2, 2, sharex=True, sharey=True)
    reference = table[_is_reference(table)]
    for axes, name in zip(grid.flat, series):
        _probability_panel(axes, table, _parse_series(name), reference)
    for axes in grid[1]:
        axes.set_xlabel("P: % of steps without bonus")
    for axes in grid[:, 0]:
        axes.set_ylabel("test success rate")
    handles, labels = [], []
    for axes in grid.flat:
        for handle, label in zip(*axes.get_legend_handles_labels()):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    if handles:
        figure.legend(handles, labels, loc="outside lower center", ncols=len(handles), frameon=False)
    return figure


def plot_probability_panels(table: pd.DataFrame, path: Path, series: Sequence[str] = PAPER_PANEL_SERIES) -> Path:
    """Fig. 3: how test success moves with P inside four series, against plain HER."""
    require_columns(table, TABLE_COLUMNS, "results table")
    return _save(lambda: _probability_figure(table, tuple(series)), path)


def _line_through_origin(axes: Axes, x: float, y: float) -> None:
    """Dotted line from (0, 0) through (x, y), across the data's range but not beyond it:
    an unclipped line to the far end would stretch the axes far past every point."""
    axes.autoscale_view()
    x_limits = (min(axes.get_xlim()[0], 0.0), max(axes.get_xlim()[1], 0.0))
    y_limits = (min(axes.get_ylim()[0], 0.0), max(axes.get_ylim()[1], 0.0))
    far_x = x_limits[0] if x < 0 else x_limits[1]
    axes.plot([0, far_x], [0, far_x * y / x], linestyle=":", color=REFERENCE_COLOUR, linewidth=1.0, zorder=1)
    axes.set_xlim(x_limits)
    axes.set_ylim(y_limits)


def _train_scatter_figure(table: pd.DataFrame) -> Figure:
    figure = _new_figure(ONE_COLUMN_IN, 2.9)
    axes = figure.subplots()
    _scatter_by_bonus(axes, table, "train_reward", "train_success")
    reference = table[_is_reference(table)]
    if not reference.empty and reference["train_reward"].iloc[0] != 0:
        _line_through_origin(axes, reference["train_reward"].iloc[0], reference["train_success"].iloc[0])
    axes.set_xlabel("train reward (incl. bonuses)")
    axes.set_ylabel("train success rate")
    return figure


def plot_train_scatter(table: pd.DataFrame, path: Path) -> Path:
    """Fig. 4: training reward against training success; the dotted line through the
    reference shows which cells gain more success than reward relative to plain HER."""
    require_columns(table, TABLE_COLUMNS, "results table")
    return _save(lambda: _train_scatter_figure(table), path)


def _test_reward_bars_figure(table: pd.DataFrame) -> Figure:
    """Bars are split over rows of at most _BARS_PER_ROW, so labels keep their size
    whatever the number of cells; the figure grows taller instead."""
    rows = max(1, math.ceil(len(table) / _BARS_PER_ROW))
    per_row = max(1, math.ceil(len(table) / rows))
    figure = _new_figure(FULL_WIDTH_IN, 0.6 + 2.1 * rows)
    axes_list = figure.subplots(rows, 1, sharey=True, squeeze=False)[:, 0]
    cells = table[~_is_reference(table)]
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
    _bonus_legend(figure, {b: c for b, c in colours.items() if b in set(cells["B"].astype(int))},
                  with_reference=bool(_is_reference(table).any()), marker="s", loc="outside upper center",
                  ncols=len(colours) + 1)
    return figure


def plot_test_reward_bars(table: pd.DataFrame, path: Path) -> Path:
    """Fig. SI-1: every cell's test reward side by side, with the spread over test seeds."""
    require_columns(table, TABLE_COLUMNS, "results table")
    return _save(lambda: _test_reward_bars_figure(table), path)


# pragma: no mutate end


def _seed_band(curves: pd.DataFrame) -> pd.DataFrame:
    """Mean, min and max of the test success over training seeds at each episode count."""
    return (curves.groupby("episodes", sort=True)["test_success_rate"]
            .agg(["mean", "min", "max"]).reset_index())


# Not mutated: drawing (see above).
# pragma: no mutate start
def _draw_curve(axes: Axes, curves: pd.DataFrame, colour: object, linewidth: float, zorder: int,
                linestyle: str = "-") -> None:
    band = _seed_band(curves)
    axes.plot(band["episodes"], band["mean"], color=colour, linewidth=linewidth, zorder=zorder, linestyle=linestyle)
    if curves["train_seed"].nunique() > 1:
        axes.fill_between(band["episodes"], band["min"], band["max"], color=colour, alpha=0.2,
                          linewidth=0, zorder=zorder - 1)


def _thousands(value: float, _position: int) -> str:
    """'20k' rather than '20000', so tick labels of 96,000-episode runs fit a narrow panel."""
    return f"{value / 1000:g}k" if value else "0"


def _learning_curves_figure(curves: pd.DataFrame) -> Figure:
    names = _series_of(curves)
    reference = curves[_is_reference(curves)]
    series = [name for name in names.unique() if not name.endswith(":REF")]
    if not series:
        series = list(names.unique())
    columns = min(_CURVE_COLUMNS, max(1, len(series)))
    rows = math.ceil(len(series) / columns)
    figure = _new_figure(FULL_WIDTH_IN, 0.5 + 1.55 * rows)
    grid = figure.subplots(rows, columns, sharex=True, sharey=True, squeeze=False)
    full_cmap = matplotlib.colormaps[_PROBABILITY_CMAP]
    cmap = mcolors.ListedColormap(full_cmap(np.linspace(*_PROBABILITY_CMAP_RANGE, 256)))
    norm = mcolors.Normalize(vmin=0, vmax=100)
    for axes, name in zip(grid.flat, series):
        if not reference.empty:
            _draw_curve(axes, reference, REFERENCE_GREY, 1.4, zorder=2, linestyle="--")
        rows_of_series = curves[(names == name) & ~_is_reference(curves)]
        for probability, cell_curves in rows_of_series.groupby("P", sort=True):
            _draw_curve(axes, cell_curves, cmap(norm(probability)), 1.0, zorder=4)
        axes.set_title(f"[xx:{name}]")
        axes.set_ylim(-0.03, 1.03)
    for axes in grid.flat[len(series):]:
        axes.set_visible(False)
    grid[0, 0].xaxis.set_major_formatter(FuncFormatter(_thousands))
    for column in range(columns):
        # The lowest panel in use in each column carries the axis, also above an empty slot.
        lowest = grid[(len(series) - 1 - column) // columns, column]
        lowest.xaxis.set_tick_params(labelbottom=True)
        lowest.set_xlabel("training episodes")
    for axes in grid[:, 0]:
        axes.set_ylabel("test success")
    mappable = ScalarMappable(norm=norm, cmap=cmap)
    colourbar = figure.colorbar(mappable, ax=grid, location="right", shrink=0.6, aspect=25, pad=0.01)
    colourbar.set_label("P (% of steps without bonus)")
    if not reference.empty:
        figure.legend([Line2D([], [], color=REFERENCE_GREY, linewidth=1.4, linestyle="--")], ["HER reference"],
                      loc="outside lower center", frameon=False)
    return figure


def plot_learning_curves(curves: pd.DataFrame, path: Path) -> Path:
    """Learning speed, which the paper's title is about but its tables do not show."""
    require_columns(curves, NEEDED_CURVE_COLUMNS, "learning curves")
    if curves.empty:
        raise UserError("learning curves table has no rows; nothing to plot")
    return _save(lambda: _learning_curves_figure(curves), path)


# ---- extra figures: interval estimates and the bonus-rule check --------------------------

INTERVAL_COLUMNS = (
    "cell", "P", "B", "N", "train_seeds", "test_success_mean", "test_success_ci_low", "test_success_ci_high",
    "test_success_wilson_low", "test_success_wilson_high",
)
CHECK_COLUMNS = ("cell", "source", "stage", "expected_per_step", "measured_per_step", "rate_z", "flagged")
_INTERVAL_PANEL_COLUMNS = 3
_STAGE_MARKERS = {"NG": "o", "G": "^"}
_Z_SHOWN = 8.0  # |z| beyond this is drawn at the edge of the panel
_FLAG_COLOUR = REFERENCE_COLOUR


# pragma: no mutate end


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
    reference = table[_is_reference(table)]
    cells = table[~_is_reference(table)]
    names = _series_of(cells) if len(cells) else pd.Series(dtype=str)
    series = list(dict.fromkeys(names))
    seeds = int(table["train_seeds"].min())
    if not series:
        # Only the reference: one panel with its line and band, and a note.
        figure = _new_figure(ONE_COLUMN_IN, 1.6)
        axes = figure.subplots()
        _reference_band(axes, reference.iloc[0])
        axes.text(0.5, 0.5, "no bonus cells in this run", transform=axes.transAxes, ha="center", va="center",
                  color="0.4")
        axes.set_xlim(-0.02, 1.02)
        axes.set_yticks([])
        axes.set_xlabel("test success, mean over training seeds")
        return figure
    columns = min(_INTERVAL_PANEL_COLUMNS, max(1, len(series)))
    rows = max(1, math.ceil(len(series) / columns))
    counts = [int((names == name).sum()) for name in series]
    # Each row of panels is as tall as its longest series, so a bar has one height everywhere.
    row_slots = [max(counts[row * columns:(row + 1) * columns] + [1]) for row in range(rows)]
    figure = _new_figure(FULL_WIDTH_IN, 0.55 + sum(0.42 + 0.14 * slots for slots in row_slots))
    grid = figure.subplots(rows, columns, sharex=True, squeeze=False,
                           gridspec_kw={"height_ratios": [0.42 + 0.14 * slots for slots in row_slots]})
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
        axes.set_title(f"[xx:{name}]")
        axes.set_xlim(-0.02, 1.02)
    for axes in grid.flat[len(series):]:
        axes.set_visible(False)
    for column in range(columns):
        lowest = grid[(len(series) - 1 - column) // columns, column] if series else grid[0, column]
        lowest.xaxis.set_tick_params(labelbottom=True)
        lowest.set_xlabel("test success, mean over training seeds")
    for axes in grid[:, 0]:
        axes.set_ylabel("P (%)")
    handles = [
        mpatches.Patch(color="0.55", alpha=0.8, label=f"95% t interval over training seeds ({seeds})"),
        Line2D([], [], color="black", linewidth=2.4, label="95% Wilson: evaluation noise only"),
        Line2D([], [], color="black", linewidth=1.1, label="mean"),
    ]
    if not reference.empty:
        handles += [
            Line2D([], [], color=REFERENCE_COLOUR, linestyle="--", linewidth=1.0, label="HER reference"),
            mpatches.Patch(color=REFERENCE_COLOUR, alpha=0.14, label="its t interval"),
        ]
    figure.legend(handles=handles, loc="outside lower center", ncols=3, frameon=False)
    return figure


def plot_interval_estimates(table: pd.DataFrame, path: Path) -> Path:
    """Each cell's mean test success with its 95% t interval over training seeds (none below
    stats.MIN_SEEDS_INTERVAL seeds) and the Wilson interval of its pooled test episodes
    (evaluation noise only), one panel per series, against the HER reference."""
    require_columns(table, INTERVAL_COLUMNS, "results table")
    if table.empty:
        raise UserError("results table has no rows; nothing to plot")
    return _save(lambda: _interval_figure(table), path)


def _reward_check_figure(check: pd.DataFrame) -> Figure:
    rows = check[np.isfinite(check["measured_per_step"].to_numpy(dtype=float))]
    figure = _new_figure(FULL_WIDTH_IN, 2.9)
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
    require_columns(check, CHECK_COLUMNS, "reward check")
    if check.empty:
        raise UserError("reward check has no rows; nothing to plot")
    return _save(lambda: _reward_check_figure(check), path)


NEEDED_BENCHMARK_COLUMNS = ("epochs_trained", "seeds", "median", "low", "high", "published", "published_curve")


def plot_benchmark(benchmark: pd.DataFrame, path: Path) -> Path:
    """The learning benchmark: this run's median test success over training seeds with the
    range of its seeds, beside the published median it is compared with."""
    require_columns(benchmark, NEEDED_BENCHMARK_COLUMNS, "benchmark table")
    if benchmark.empty:
        raise UserError("benchmark table has no rows; nothing to plot")
    return _save(lambda: _benchmark_figure(benchmark), path)


def _benchmark_figure(benchmark: pd.DataFrame) -> Figure:
    figure = _new_figure(ONE_COLUMN_IN, 2.6)
    axes = figure.subplots()
    epochs = benchmark["epochs_trained"].to_numpy()
    seeds = int(benchmark["seeds"].max())
    axes.fill_between(epochs, benchmark["low"], benchmark["high"], color="#4c72b0", alpha=0.25, linewidth=0,
                      label=f"range over {seeds} seeds")
    axes.plot(epochs, benchmark["median"], color="#4c72b0", label="this trainer, median")
    published = benchmark.dropna(subset=["published"])
    axes.plot(published["epochs_trained"], published["published"], color="black", linestyle="--", marker="o",
              markersize=3, linewidth=1.0, label="published median")
    axes.set_title(str(benchmark["published_curve"].iloc[0]))
    axes.set_xlabel("epochs trained")
    axes.set_ylabel("test success rate")
    axes.set_ylim(-0.02, 1.02)
    axes.legend(loc="lower right", frameon=False)
    return figure


# Each FigureSpec names its builder: figure_specs is read by the Snakefile, which must not
# import matplotlib.
BUILDERS = {builder.__name__: builder for builder in (
    plot_learning_curves, plot_test_reward_bars, plot_probability_panels, plot_train_scatter, plot_test_scatter,
    plot_step_rewards, plot_interval_estimates, plot_reward_check, plot_benchmark,
)}


def draw_figures(inputs: dict[str, Path], outputs: dict[str, Path]) -> None:
    """Draw every figure the rule declares (outputs by stem, see bonus_her.figure_specs) from
    the tables it was given (inputs by name)."""
    frames: dict[str, pd.DataFrame] = {}
    by_stem = {spec.stem: spec for spec in FIGURES}
    for stem, path in outputs.items():
        spec = by_stem[stem]
        for name in spec.inputs:
            if name not in frames:
                frames[name] = pd.read_csv(inputs[name])
        BUILDERS[spec.builder](*(frames[name] for name in spec.inputs), Path(path))
# pragma: no mutate end
