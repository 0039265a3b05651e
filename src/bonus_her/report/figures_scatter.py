"""The one-point-per-cell scatters (Figs. 2 and 4): colour and marker by bonus, each cell
labelled with its P, and a magnified inset for a group of cells so close that their points
and labels would print over each other (the quick preset's six negative cells all sit near
test success 0.97, a few reward units apart, beside two positive cells far below)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from bonus_her.report.figure_style import (
    LABELLED_CELLS_MAX,
    REFERENCE_COLOUR,
    SCATTER_MARGIN,
    bonus_colours,
    bonus_legend,
    bonus_markers,
    is_reference,
    marker_path,
)

# Two points crowd each other when they are closer than this in both directions, in
# fractions of the axes: about the width and the height of a 5 pt label of two or three
# digits in a one-column panel.
CROWD_DX, CROWD_DY = 0.07, 0.05
# The inset, in fractions of the axes, and the corners it may take (its lower-left corner),
# far enough from the axes' own edges for its tick labels not to fall on theirs.
INSET_SIZE = (0.42, 0.38)
INSET_CORNERS = ((0.55, 0.13), (0.13, 0.13), (0.13, 0.55), (0.55, 0.55))
_LABEL = {"xytext": (3, 2), "textcoords": "offset points", "fontsize": 5, "color": "0.3"}


def crowded_groups(fx: np.ndarray, fy: np.ndarray) -> list[list[int]]:
    """Groups of two or more points linked by crowding (closer than CROWD_DX and CROWD_DY,
    directly or through other points), largest first; positions are axes fractions."""
    fx, fy = np.asarray(fx, float), np.asarray(fy, float)
    group = list(range(len(fx)))

    def root(index: int) -> int:
        while group[index] != index:
            index = group[index]
        return index

    for i in range(len(fx)):
        for j in range(i + 1, len(fx)):
            if abs(fx[i] - fx[j]) < CROWD_DX and abs(fy[i] - fy[j]) < CROWD_DY:
                group[root(j)] = root(i)
    members: dict[int, list[int]] = {}
    for index in range(len(fx)):
        members.setdefault(root(index), []).append(index)
    return sorted((found for found in members.values() if len(found) > 1), key=lambda found: (-len(found), found[0]))


def free_corner(fx: np.ndarray, fy: np.ndarray) -> tuple[float, float] | None:
    """The first corner of INSET_CORNERS whose inset box holds no point, if any."""
    fx, fy = np.asarray(fx, float), np.asarray(fy, float)
    width, height = INSET_SIZE
    for left, bottom in INSET_CORNERS:
        inside = (fx > left - CROWD_DX) & (fx < left + width + CROWD_DX) & (fy > bottom - CROWD_DY) & (
            fy < bottom + height + CROWD_DY)
        if not inside.any():
            return left, bottom
    return None


def axes_fractions(axes: Axes, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    (x0, x1), (y0, y1) = axes.get_xlim(), axes.get_ylim()
    return (np.asarray(x, float) - x0) / (x1 - x0), (np.asarray(y, float) - y0) / (y1 - y0)


# Not mutated: drawing (marks, sizes, colours, placement); the grouping above is.
# pragma: no mutate start
def _draw(axes: Axes, table: pd.DataFrame, x: str, y: str, colours: dict, markers: dict) -> None:
    """The cells' points (one collection, in the table's order) and the reference's star on top."""
    cells, reference = table[~is_reference(table)], table[is_reference(table)]
    points = axes.scatter(cells[x], cells[y], c=[colours[int(b)] for b in cells["B"]], s=16,
                          edgecolors="0.25", linewidths=0.4, zorder=2)
    points.set_paths([marker_path(markers[int(b)]) for b in cells["B"]])
    axes.scatter(reference[x], reference[y], marker="*", s=90, color=REFERENCE_COLOUR,
                 edgecolors="black", linewidths=0.5, zorder=3)


def _label(axes: Axes, cells: pd.DataFrame, x: str, y: str) -> None:
    for p, px, py in zip(cells["P"], cells[x], cells[y]):
        axes.annotate(str(int(p)), (px, py), **_LABEL)


def scatter_by_bonus(axes: Axes, table: pd.DataFrame, x: str, y: str) -> None:
    """One point per cell, coloured and shaped by bonus, the reference a large red star on
    top. Its labels and inset come after the axes' limits are final (label_scatter)."""
    axes.margins(SCATTER_MARGIN)
    cells = table[~is_reference(table)]
    _draw(axes, table, x, y, bonus_colours(cells["B"]), bonus_markers(cells["B"]))


def label_scatter(axes: Axes, table: pd.DataFrame, x: str, y: str) -> None:
    """Each cell's P beside its point where the figure has few cells; the largest crowded
    group magnified in an inset in a free corner (its labels there, not in the crowd), and
    the legend under the axes."""
    cells = table[~is_reference(table)]
    colours, markers = bonus_colours(cells["B"]), bonus_markers(cells["B"])
    labelled = len(table) <= LABELLED_CELLS_MAX
    if labelled:
        axes.autoscale_view()
        fx, fy = axes_fractions(axes, table[x], table[y])
        groups = crowded_groups(fx, fy)
        corner = free_corner(fx, fy) if groups else None
        zoomed = table.iloc[groups[0]] if corner is not None else table.iloc[[]]
        _label(axes, cells.drop(index=zoomed.index, errors="ignore"), x, y)
        if len(zoomed):
            inset = axes.inset_axes([*corner, *INSET_SIZE])
            _draw(inset, zoomed, x, y, colours, markers)
            inset.margins(0.25)
            _label(inset, zoomed[~is_reference(zoomed)], x, y)
            inset.tick_params(labelsize=5, length=2, pad=1)
            inset.spines[:].set_visible(True)
            axes.indicate_inset_zoom(inset, edgecolor="0.45", linewidth=0.6)
    figure = axes.get_figure()
    bonus_legend(figure, colours, with_reference=bool(is_reference(table).any()), loc="outside lower center",
                 ncols=min(len(colours) + 1, 5),
                 title="bonus B (point labels: P)" if labelled else "bonus B")
# pragma: no mutate end
