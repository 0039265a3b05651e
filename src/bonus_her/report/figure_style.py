"""What every figure shares: sizes, colours, the fixed style that makes a PDF's bytes a
function of its data, the atomic save, and the legend helpers (the scatters' own are in
figures_scatter).

Each public ``plot_*`` function (in figures_results, figures_curves, figures_checks) takes
the aggregate step's data frames and one output path and writes exactly one PDF, atomically
(a half-written figure never replaces a good one) and byte-identical on rerun, so Snakemake
and readers of the report can trust that an unchanged figure means unchanged data.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

import matplotlib
import matplotlib.colors as mcolors
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.markers import MarkerStyle

from bonus_her.common.atomic import write_atomic
from bonus_her.common.errors import UserError
from bonus_her.common.frames import require_columns
from bonus_her.study.cells import Cell, signed_bonus

ONE_COLUMN_IN = 3.4
FULL_WIDTH_IN = 7.0
REFERENCE_COLOUR = "#d62728"
REFERENCE_GREY = "0.45"
# The two ends of the bonus palette, for the -1 and +1 steps of Fig. 1.
PENALTY_COLOUR = "#5e3c99"
BONUS_COLOUR = "#e66101"
_BONUS_PALETTE = "PuOr_r"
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


def new_figure(width: float, height: float) -> Figure:
    """A figure outside pyplot: no GUI backend is ever touched (headless runs need no
    Agg switch) and nothing global keeps the figure alive after it is saved."""
    return Figure(figsize=(width, height), layout="constrained")


def save_figure(build: Callable[[], Figure], path: Path) -> Path:
    """Build and write the figure under STYLE; the style never leaks into the caller."""
    path = Path(path)
    with matplotlib.rc_context(STYLE):
        figure = build()
        write_atomic(path, lambda file: figure.savefig(file, format="pdf", metadata=PDF_METADATA), mode="wb")
    return path


# Markers by a bonus's rank from zero on its side: -1 and +1 share one, -5 and +5 the next.
BONUS_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "h")
# Cells are labelled with their P where a figure has this few, so that points can be told apart.
LABELLED_CELLS_MAX = 20
SCATTER_MARGIN = 0.1  # of the data's range, on each side


def save_checked(frame: pd.DataFrame, columns: Iterable[str], what: str, build: Callable[[], Figure], path: Path,
                 refuse_empty: bool = True) -> Path:
    """A figure's plot function: its input checked (the columns it needs; rows, unless an empty
    input has a figure of its own), then the figure built and saved."""
    require_columns(frame, tuple(columns), what)
    if refuse_empty and frame.empty:
        raise UserError(f"{what} has no rows; nothing to plot")
    return save_figure(build, path)


def label_panel_grid(grid, panels: int, x_label: str, y_label: str) -> None:
    """A grid whose first `panels` panels are in use: the other slots hidden, the lowest panel
    in use of each column carrying the x axis (its tick labels too, also above an empty slot),
    the first column the y label."""
    columns = grid.shape[1]
    for axes in grid.flat[panels:]:
        axes.set_visible(False)
    for column in range(columns):
        lowest = grid[(panels - 1 - column) // columns, column]
        lowest.xaxis.set_tick_params(labelbottom=True)
        lowest.set_xlabel(x_label)
    for axes in grid[:, 0]:
        axes.set_ylabel(y_label)


def _ranks(bonuses: Iterable[int]) -> dict[int, tuple[int, int]]:
    """Each nonzero bonus's (rank from zero on its side, 1-based; how many on that side)."""
    values = sorted({int(b) for b in bonuses})
    sides = [sorted((b for b in values if b < 0), reverse=True), [b for b in values if b > 0]]
    return {b: (rank, len(side)) for side in sides for rank, b in enumerate(side, start=1)}


# A side's bonuses spread from this distance from the palette's centre to its end, 0.5:
# PuOr's lightness runs from 71 to 9.5 (CIELAB L*) over its purple side there, so three
# negative bonuses stay 30 apart (from 0.25 on, -5 and -10 were 23 apart at the dark end and
# looked alike). A side's lone bonus sits in the middle of that range, clear of black.
_DEPTH_RANGE = (0.2, 0.5)
_LONE_DEPTH = 0.35


def bonus_colours(bonuses: Iterable[int]) -> dict[int, tuple[float, float, float]]:
    """Diverging, colour-blind safe colours spread over each side of the palette: the k-th
    bonus nearest zero on either side gets the same strength, so -1 and +1 look alike apart
    from their hue, and neighbours on one side stay apart (from a light shade to the darkest)."""
    palette = matplotlib.colormaps[_BONUS_PALETTE]
    low, high = _DEPTH_RANGE
    colours = {}
    for b, (rank, count) in _ranks(bonuses).items():
        depth = low + (high - low) * (rank - 1) / (count - 1) if count > 1 else _LONE_DEPTH  # from the centre
        colours[b] = mcolors.to_rgb(palette(0.5 + depth if b > 0 else 0.5 - depth))
    if 0 in {int(b) for b in bonuses}:
        colours[0] = mcolors.to_rgb(REFERENCE_GREY)
    return colours


def bonus_markers(bonuses: Iterable[int]) -> dict[int, str]:
    return {b: BONUS_MARKERS[min(rank, len(BONUS_MARKERS)) - 1] for b, (rank, _) in _ranks(bonuses).items()}


def cells_of(frame: pd.DataFrame) -> list[Cell]:
    return [Cell(int(p), int(b), str(n)) for p, b, n in zip(frame["P"], frame["B"], frame["N"])]


def is_reference(frame: pd.DataFrame) -> pd.Series:
    return pd.Series([cell.is_reference for cell in cells_of(frame)], index=frame.index, dtype=bool)


def series_of(frame: pd.DataFrame) -> pd.Series:
    """The paper's series name 'B:N' of each row (with '+' on positive bonuses)."""
    return pd.Series([cell.series for cell in cells_of(frame)], index=frame.index, dtype=object)


def series_title(series: str) -> str:
    """A panel's title: its series with P as the free part, e.g. 'P:-1:B'."""
    return f"P:{series}"


# Not mutated: drawing (marks, sizes, colours, placement), which mutants change by the hundred
# without changing a number. What each figure plots is pinned by test_figure_data; the data
# preparation around it (colours by bonus, series, seed bands, finite intervals) is mutated.
# pragma: no mutate start
def bonus_legend(axes: Axes | Figure, colours: dict[int, tuple[float, float, float]], with_reference: bool,
                  marker: str = "", **placement: object) -> None:
    """Legend of the bonus colours; marker matches what is drawn ('s' bars, '' each bonus's
    own point marker)."""
    markers = bonus_markers(colours)
    handles = [
        Line2D([], [], linestyle="none", marker=marker or markers[b], markersize=4.5, markerfacecolor=colours[b],
               markeredgecolor="0.25", markeredgewidth=0.4, label=signed_bonus(b))
        for b in sorted(colours) if b != 0
    ]
    if with_reference:
        handles.append(reference_handle(marker or "*"))
    options: dict[str, object] = {"loc": "best", "frameon": False, "handletextpad": 0.2,
                                  "borderaxespad": 0.2, "labelspacing": 0.25, "title": "bonus B"} | placement
    axes.legend(handles=handles, **options)


def reference_handle(marker: str) -> Line2D:
    return Line2D([], [], linestyle="none", marker=marker, markersize=8 if marker == "*" else 4.5,
                  markerfacecolor=REFERENCE_COLOUR,
                  markeredgecolor="black", markeredgewidth=0.5, label="HER ref.")


def marker_path(marker: str):
    style = MarkerStyle(marker)
    return style.get_path().transformed(style.get_transform())
# pragma: no mutate end
