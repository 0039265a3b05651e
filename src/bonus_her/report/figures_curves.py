"""Learning curves over training: every cell's seed band and median, and the learning
benchmark beside its published curve."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import matplotlib.colors as mcolors
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter

from bonus_her.report.figure_style import (
    FULL_WIDTH_IN,
    ONE_COLUMN_IN,
    REFERENCE_GREY,
    is_reference,
    new_figure,
    label_panel_grid,
    save_checked,
    series_of,
    series_title,
)
from bonus_her.report.figures_results import _PROBABILITY_CMAP, _PROBABILITY_CMAP_RANGE

_CURVE_COLUMNS = 4
NEEDED_CURVE_COLUMNS = ("P", "B", "N", "train_seed", "episodes", "test_success_rate")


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
    """'20k' rather than '20000', so tick labels of 96,000-episode runs fit a narrow panel;
    below a thousand the number itself ('75', not '0.075k')."""
    return f"{value / 1000:g}k" if abs(value) >= 1000 else f"{value:g}"


def _learning_curves_figure(curves: pd.DataFrame) -> Figure:
    names = series_of(curves)
    reference = curves[is_reference(curves)]
    series = [name for name in names.unique() if not name.endswith(":REF")]
    if not series:
        series = list(names.unique())
    columns = min(_CURVE_COLUMNS, max(1, len(series)))
    rows = math.ceil(len(series) / columns)
    figure = new_figure(FULL_WIDTH_IN, 0.5 + 1.55 * rows)
    grid = figure.subplots(rows, columns, sharex=True, sharey=True, squeeze=False)
    full_cmap = matplotlib.colormaps[_PROBABILITY_CMAP]
    cmap = mcolors.ListedColormap(full_cmap(np.linspace(*_PROBABILITY_CMAP_RANGE, 256)))
    norm = mcolors.Normalize(vmin=0, vmax=100)
    for axes, name in zip(grid.flat, series):
        if not reference.empty:
            _draw_curve(axes, reference, REFERENCE_GREY, 1.4, zorder=2, linestyle="--")
        rows_of_series = curves[(names == name) & ~is_reference(curves)]
        for probability, cell_curves in rows_of_series.groupby("P", sort=True):
            _draw_curve(axes, cell_curves, cmap(norm(probability)), 1.0, zorder=4)
        axes.set_title(series_title(name))
        axes.set_ylim(-0.03, 1.03)
    grid[0, 0].xaxis.set_major_formatter(FuncFormatter(_thousands))
    label_panel_grid(grid, len(series), "training episodes", "test success")
    # One legend entry per P drawn: a colour bar cannot say which of two close colours is P = 50.
    probabilities = sorted({int(p) for p in curves.loc[~is_reference(curves), "P"]})
    handles = [Line2D([], [], color=cmap(norm(p)), linewidth=1.0) for p in probabilities]
    labels = [f"P = {p}" for p in probabilities]
    if not reference.empty:
        handles.append(Line2D([], [], color=REFERENCE_GREY, linewidth=1.4, linestyle="--"))
        labels.append("HER reference")
    figure.legend(handles, labels, loc="outside lower center", frameon=False, ncols=min(len(handles), 6),
                  title="P: % of steps without bonus" if probabilities else None)
    return figure


def plot_learning_curves(curves: pd.DataFrame, path: Path) -> Path:
    """Learning speed, which the paper's title is about but its tables do not show."""
    return save_checked(curves, NEEDED_CURVE_COLUMNS, "learning curves", lambda: _learning_curves_figure(curves), path)


NEEDED_BENCHMARK_COLUMNS = ("epochs_trained", "seeds", "median", "low", "high", "published", "published_curve")


def plot_benchmark(benchmark: pd.DataFrame, path: Path) -> Path:
    """The learning benchmark: this run's median test success over training seeds with the
    range of its seeds, beside the published median it is compared with."""
    return save_checked(benchmark, NEEDED_BENCHMARK_COLUMNS, "benchmark table", lambda: _benchmark_figure(benchmark),
                        path)


def _benchmark_figure(benchmark: pd.DataFrame) -> Figure:
    figure = new_figure(ONE_COLUMN_IN, 2.6)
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
# pragma: no mutate end
