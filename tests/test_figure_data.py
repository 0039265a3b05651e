"""What each figure plots, read back from its artists, equals the table it is drawn from.

The figure files' bytes are tested in test_figures; here the builders' Figure objects are
opened and every point, bar, error bar, curve and reference line is compared with the rows
of a small results table of irregular numbers (cells out of P order, several series).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import LineCollection, PathCollection, PolyCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from bonus_her.report import figure_style, figures_checks, figures_curves, figures_results, figures_scatter
from bonus_her.study.cells import Cell

CELLS = ("50:-1:B", "0:-1:B", "90:-1:B", "100:0:REF", "30:+1:B", "0:+1:B", "10:-5:NG", "70:-10:NG", "0:-10:NG")


def make_table() -> pd.DataFrame:
    rng = np.random.default_rng(4)
    rows = []
    for index, label in enumerate(CELLS, start=1):
        cell = Cell.parse(label)
        low, high = sorted(rng.uniform(0.05, 0.95, 2))
        rows.append({
            "id": index, "cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage,
            "train_seeds": 3, "test_reward_mean": float(rng.uniform(-55, -10)),
            "test_reward_std": float(rng.uniform(0.1, 3)), "test_success_mean": float(rng.uniform(0.1, 0.9)),
            "test_success_std": float(rng.uniform(0.01, 0.1)), "train_reward": float(rng.uniform(-60, -5)),
            "train_success": float(rng.uniform(0.05, 0.6)), "episodes": 400, "auc_test_success": 0.3,
            "episodes_to_50": np.nan, "episodes_to_90": np.nan,
            "test_success_ci_low": low, "test_success_ci_high": high,
            "test_success_wilson_low": low + 0.01, "test_success_wilson_high": high - 0.01,
        })
    return pd.DataFrame(rows)


TABLE = make_table()
REFERENCE = TABLE[TABLE["N"] == "REF"].iloc[0]
CELLS_ONLY = TABLE[TABLE["N"] != "REF"]


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


def scatter_points(axes) -> list[np.ndarray]:
    return [collection.get_offsets().data for collection in axes.collections if isinstance(collection, PathCollection)]


def assert_points(found: np.ndarray, x: pd.Series, y: pd.Series) -> None:
    np.testing.assert_allclose(found, np.column_stack([x.to_numpy(float), y.to_numpy(float)]))


def test_fig2_plots_each_cells_test_reward_against_its_success_and_the_reference_on_top():
    axes = figures_results._test_scatter_figure(TABLE).axes[0]
    cells, reference = scatter_points(axes)
    assert_points(cells, CELLS_ONLY["test_reward_mean"], CELLS_ONLY["test_success_mean"])
    assert_points(reference, TABLE.loc[[REFERENCE.name], "test_reward_mean"],
                  TABLE.loc[[REFERENCE.name], "test_success_mean"])
    colours = figure_style.bonus_colours(CELLS_ONLY["B"])
    cell_collection = [c for c in axes.collections if isinstance(c, PathCollection)][0]
    np.testing.assert_allclose(cell_collection.get_facecolors()[:, :3], [colours[int(b)] for b in CELLS_ONLY["B"]])


# The quick preset's test results: six negative cells within 2.5 reward units and 0.02 of
# success of each other, beside the positive cells far below.
QUICK_TABLE = TABLE.assign(
    cell=["0:-10:NG", "50:-10:NG", "0:-5:NG", "100:0:REF", "50:-5:NG", "0:-1:B", "50:-1:B", "0:+1:B", "50:+1:B"],
    P=[0, 50, 0, 100, 50, 0, 50, 0, 50], B=[-10, -10, -5, 0, -5, -1, -1, 1, 1],
    N=["NG", "NG", "NG", "REF", "NG", "B", "B", "B", "B"],
    test_reward_mean=[-3.676, -4.164, -4.902, -10.638, -6.164, -4.756, -6.024, -42.79, -37.8],
    test_success_mean=[0.978, 0.98, 0.962, 0.914, 0.968, 0.984, 0.98, 0.146, 0.264])


def _labels(axes) -> list[str]:
    return sorted(text.get_text() for text in axes.texts)


def test_fig2_magnifies_cells_that_would_print_over_each_other():
    """The six negative cells' points overprinted and their labels read '50050': they are
    drawn again, apart, in an inset, labelled there and not in the crowd."""
    axes = figures_results._test_scatter_figure(QUICK_TABLE).axes[0]
    (inset,) = axes.child_axes
    crowd = QUICK_TABLE[QUICK_TABLE["B"] < 0]
    (cells,) = [c.get_offsets().data for c in inset.collections if isinstance(c, PathCollection) and len(c.get_offsets())]
    assert_points(cells, crowd["test_reward_mean"], crowd["test_success_mean"])
    assert _labels(inset) == sorted(str(p) for p in crowd["P"])
    assert _labels(axes) == ["0", "50"]  # the two positive cells, outside the crowd
    fx, fy = figure_style_fractions(inset, crowd["test_reward_mean"], crowd["test_success_mean"])
    assert figures_scatter.crowded_groups(fx, fy) == []


def figure_style_fractions(axes, x, y):
    axes.autoscale_view()
    return figures_scatter.axes_fractions(axes, x, y)


def test_crowded_points_are_grouped_through_their_neighbours():
    dx, dy = figures_scatter.CROWD_DX, figures_scatter.CROWD_DY
    fx = np.array([0.1, 0.1 + 0.9 * dx, 0.1 + 1.8 * dx, 0.5, 0.9, 0.9])
    fy = np.array([0.5, 0.5, 0.5 + 0.5 * dy, 0.5, 0.1, 0.1 + 1.01 * dy])
    assert figures_scatter.crowded_groups(fx, fy) == [[0, 1, 2]]
    assert figures_scatter.crowded_groups(fx[3:], fy[3:]) == []


def test_the_inset_takes_a_corner_free_of_points():
    width, height = figures_scatter.INSET_SIZE
    corners = figures_scatter.INSET_CORNERS
    # A point in the first corner's box sends the inset to the second.
    left, bottom = corners[0]
    assert figures_scatter.free_corner([left + width / 2], [bottom + height / 2]) == corners[1]
    every = [(left + width / 2, bottom + height / 2) for left, bottom in corners]
    assert figures_scatter.free_corner(*zip(*every)) is None


def test_fig4_plots_train_reward_against_train_success_and_the_line_through_the_reference():
    axes = figures_results._train_scatter_figure(TABLE).axes[0]
    cells, reference = scatter_points(axes)
    assert_points(cells, CELLS_ONLY["train_reward"], CELLS_ONLY["train_success"])
    assert_points(reference, pd.Series([REFERENCE["train_reward"]]), pd.Series([REFERENCE["train_success"]]))
    (line,) = [line for line in axes.lines if line.get_linestyle() == ":"]
    x, y = line.get_data()
    assert (x[0], y[0]) == (0, 0)
    assert y[1] / x[1] == pytest.approx(REFERENCE["train_success"] / REFERENCE["train_reward"])


# A user's three-cell study: the -3 cell has the highest train success and the lowest reward.
EDGE_TABLE = TABLE.iloc[[0, 3, 4]].assign(train_reward=[-77.05625, -30.41875, -3.9], train_success=[0.54375, 0.51875, 0.5],
                                          test_reward_mean=[-5.527778, -9.788889, -11.038889],
                                          test_success_mean=[0.972222, 0.955556, 0.95])


@pytest.mark.parametrize("build, x, y", [
    (figures_results._test_scatter_figure, "test_reward_mean", "test_success_mean"),
    (figures_results._train_scatter_figure, "train_reward", "train_success"),
])
def test_scatter_points_keep_clear_of_the_frame(build, x, y):
    """Fig. 4's top point sat on the frame, cut in half (the origin stretched the axis after
    its margins were set); Fig. 2's corner points had no room for their labels."""
    axes = build(EDGE_TABLE).axes[0]
    for limits, values in ((axes.get_xlim(), EDGE_TABLE[x]), (axes.get_ylim(), EDGE_TABLE[y])):
        span = limits[1] - limits[0]
        assert values.min() - limits[0] >= 0.05 * span and limits[1] - values.max() >= 0.05 * span


def test_fig3_plots_each_series_success_by_p_with_its_std_and_the_reference_line():
    figure = figures_results._probability_figure(TABLE)
    assert [axes.get_title() for axes in figure.axes] == ["P:-1:B", "P:+1:B", "P:-5:NG", "P:-10:NG"]
    assert figures_results.PROBABILITY_LABEL in [text.get_text() for text in figure.legends[0].get_texts()]
    for axes, series in zip(figure.axes, ("-1:B", "+1:B", "-5:NG", "-10:NG")):
        bonus, stage = series.split(":")
        rows = CELLS_ONLY[(CELLS_ONLY["B"] == int(bonus)) & (CELLS_ONLY["N"] == stage)].sort_values("P")
        data_line = [line for line in axes.lines if line.get_marker() == "o"][0]
        np.testing.assert_allclose(np.column_stack([np.asarray(values, float) for values in data_line.get_data()]),
                                   rows[["P", "test_success_mean"]].to_numpy(float))
        # The std over test seeds on the point, the interval over training seeds beside it.
        bars, training = [c for c in axes.collections if isinstance(c, LineCollection)]
        segments = np.array(bars.get_segments())
        np.testing.assert_allclose(segments[:, 0, 1], rows["test_success_mean"] - rows["test_success_std"])
        np.testing.assert_allclose(segments[:, 1, 1], rows["test_success_mean"] + rows["test_success_std"])
        beside = np.array(training.get_segments())
        np.testing.assert_allclose(beside[:, 0, 0], rows["P"] + figures_results.TRAINING_INTERVAL_OFFSET)
        np.testing.assert_allclose(beside[:, 0, 1], rows["test_success_ci_low"])
        np.testing.assert_allclose(beside[:, 1, 1], rows["test_success_ci_high"])
        (reference_line,) = [line for line in axes.lines if line.get_linestyle() == "--"]
        assert set(reference_line.get_ydata()) == {REFERENCE["test_success_mean"]}
        # Each series in its bonus's colour among all the run's bonuses, as in Figs. 2 and 4.
        assert matplotlib.colors.to_rgb(data_line.get_color()) == pytest.approx(
            figure_style.bonus_colours(CELLS_ONLY["B"])[int(bonus)])


def test_fig3s_legend_says_which_bars_are_over_test_seeds_and_which_over_training_seeds():
    labels = [text.get_text() for text in figures_results._probability_figure(TABLE).legends[0].get_texts()]
    assert {figures_results.PROBABILITY_LABEL, figures_results.TRAINING_INTERVAL_LABEL,
            figures_results.REFERENCE_INTERVAL_LABEL} <= set(labels)
    assert "test seeds" in figures_results.PROBABILITY_LABEL
    one_seed = figures_results._probability_figure(TABLE.assign(train_seeds=1))
    assert figures_results.TRAINING_INTERVAL_LABEL not in [text.get_text() for text in one_seed.legends[0].get_texts()]
    assert all(len([c for c in axes.collections if isinstance(c, LineCollection)]) == 1 for axes in one_seed.axes)


def test_fig_si1_has_one_bar_per_cell_in_table_order_with_the_std_over_test_seeds():
    figure = figures_results._test_reward_bars_figure(TABLE)
    axes = figure.axes[0]
    bars = [patch for patch in axes.patches if isinstance(patch, Rectangle)]
    np.testing.assert_allclose([bar.get_height() for bar in bars], TABLE["test_reward_mean"])
    assert [label.get_text() for label in axes.get_xticklabels()] == list(TABLE["cell"])
    (errors,) = [c for c in axes.collections if isinstance(c, LineCollection)]
    spans = np.array([segment[:, 1] for segment in errors.get_segments()])
    np.testing.assert_allclose(spans[:, 1] - spans[:, 0], 2 * TABLE["test_reward_std"])
    reference_bar = bars[list(TABLE["N"]).index("REF")]
    assert matplotlib.colors.to_hex(reference_bar.get_facecolor()) == figure_style.REFERENCE_COLOUR


def test_fig1_shows_the_episodes_rewards_and_the_bonus_where_drawn():
    steps = np.arange(1, 13)
    reward = np.where(steps <= 7, -1.0, 0.0)
    drawn = np.array([1, 0, 0, 1, 1, 0, 1, 0, 0, 0, 1, 1])
    example = pd.DataFrame({"step": steps, "reward": reward, "bonus_drawn": drawn, "reward_with_bonus": reward + drawn})
    left, right = figures_results._step_rewards_figure(example).axes
    for axes, column in ((left, "reward"), (right, "reward_with_bonus")):
        np.testing.assert_allclose([bar.get_height() for bar in axes.patches], example[column])
        assert axes.get_title().endswith(f"return {example[column].sum():g}")
    (markers,) = [line for line in right.lines if line.get_marker() == "v"]
    np.testing.assert_array_equal(markers.get_xdata(), steps[drawn == 1])


def curves_table() -> pd.DataFrame:
    rng = np.random.default_rng(8)
    rows = []
    for label in ("100:0:REF", "0:-1:B", "50:-1:B"):
        cell = Cell.parse(label)
        for seed in (0, 1, 2):
            for epoch in range(4):
                rows.append({"cell": label, "P": cell.probability, "B": cell.bonus, "N": cell.stage,
                             "train_seed": seed, "epoch": epoch, "episodes": 100 * (epoch + 1),
                             "test_success_rate": float(rng.uniform(0, 1))})
    return pd.DataFrame(rows)


def test_learning_curves_plot_the_seed_mean_and_the_seed_range_of_each_cell_and_the_reference():
    curves = curves_table()
    axes = figures_curves._learning_curves_figure(curves).axes[0]
    lines = [line for line in axes.lines if isinstance(line, Line2D)]
    bands = [c for c in axes.collections if isinstance(c, PolyCollection)]
    expected = [("100:0:REF", "--"), ("0:-1:B", "-"), ("50:-1:B", "-")]
    assert [line.get_linestyle() for line in lines] == [style for _, style in expected]
    for line, band, (label, _) in zip(lines, bands, expected):
        per_episode = curves[curves["cell"] == label].groupby("episodes")["test_success_rate"]
        np.testing.assert_allclose(line.get_xdata(), per_episode.mean().index)
        np.testing.assert_allclose(line.get_ydata(), per_episode.mean().to_numpy())
        vertices = band.get_paths()[0].vertices
        for episodes, low, high in zip(per_episode.mean().index, per_episode.min(), per_episode.max()):
            at = vertices[np.isclose(vertices[:, 0], episodes), 1]
            assert at.min() == pytest.approx(low) and at.max() == pytest.approx(high)


def test_the_interval_figures_axis_labels_fit_under_their_panels():
    """With three panels a row, 'test success, mean over training seeds' was wider than its
    panel and ran into the next one's."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    figure = figures_checks._interval_figure(TABLE)
    with matplotlib.rc_context(figure_style.STYLE):
        FigureCanvasAgg(figure)
        figure.draw_without_rendering()
        renderer = figure.canvas.get_renderer()
        labelled = [axes for axes in figure.axes if axes.get_visible() and axes.get_xlabel()]
        assert labelled
        for axes in labelled:
            assert axes.xaxis.label.get_window_extent(renderer).width <= axes.get_window_extent(renderer).width


def test_learning_curves_say_which_colour_is_which_p():
    """The colour of each P is named in the legend, beside the reference's line."""
    curves = curves_table()
    figure = figures_curves._learning_curves_figure(curves)
    (legend,) = figure.legends
    labels = [text.get_text() for text in legend.get_texts()]
    probabilities = sorted({int(p) for p, n in zip(curves["P"], curves["N"]) if n != "REF"})
    assert labels == [f"P = {p}" for p in probabilities] + ["HER reference"]
    drawn = {tuple(line.get_color()) for axes in figure.axes for line in axes.lines if line.get_linestyle() == "-"}
    assert {tuple(handle.get_color()) for handle in legend.legend_handles[:-1]} == drawn


def test_interval_figure_draws_each_cells_t_and_wilson_intervals_and_mean_by_p():
    figure = figures_checks._interval_figure(TABLE)
    panels = {axes.get_title(): axes for axes in figure.axes if axes.get_visible() and axes.get_title()}
    for title, axes in panels.items():
        series = title.removeprefix("P:")
        bonus, stage = series.split(":")
        rows = CELLS_ONLY[(CELLS_ONLY["B"] == int(bonus)) & (CELLS_ONLY["N"] == stage)].sort_values("P")
        t_bars = [patch for patch in axes.patches if isinstance(patch, Rectangle) and patch.get_alpha() == 0.8]
        np.testing.assert_allclose([bar.get_x() for bar in t_bars], rows["test_success_ci_low"])
        np.testing.assert_allclose([bar.get_x() + bar.get_width() for bar in t_bars], rows["test_success_ci_high"])
        wilson, means = [c for c in axes.collections if isinstance(c, LineCollection)]
        segments = np.array(wilson.get_segments())
        np.testing.assert_allclose(segments[:, 0, 0], rows["test_success_wilson_low"])
        np.testing.assert_allclose(segments[:, 1, 0], rows["test_success_wilson_high"])
        np.testing.assert_allclose(np.array(means.get_segments())[:, 0, 0], rows["test_success_mean"])
        assert [label.get_text() for label in axes.get_yticklabels()] == [str(p) for p in rows["P"]]
        (reference_line,) = [line for line in axes.lines if line.get_linestyle() == "--"]
        assert set(reference_line.get_xdata()) == {REFERENCE["test_success_mean"]}
    assert len(panels) == 4


# ---- the style every figure shares ---------------------------------------------------------

def test_each_bonus_is_styled_by_its_rank_from_zero_on_its_side():
    """The k-th bonus from zero on either side gets the k-th marker and the same strength of
    its side's hue, from a light shade (depth 0.2 from the palette's centre) to its end
    (0.5); a side with one bonus takes the middle (0.35), not the end, which is near black;
    bonus 0 is grey."""
    palette = matplotlib.colormaps["PuOr_r"]
    bonuses = [-10, -5, 2, -1, 0, 1, -5]
    assert figure_style.bonus_markers(bonuses) == {-1: "o", -5: "s", -10: "^", 1: "o", 2: "s"}
    expected = {-1: palette(0.3), -5: palette(0.15), -10: palette(0.0), 1: palette(0.7), 2: palette(1.0),
                0: matplotlib.colors.to_rgb("0.45")}
    found = figure_style.bonus_colours(bonuses)
    assert set(found) == set(expected)
    for bonus, colour in expected.items():
        np.testing.assert_allclose(found[bonus], colour[:3], err_msg=f"bonus {bonus}")
    lone = figure_style.bonus_colours([-5, 0, 3])
    np.testing.assert_allclose(lone[-5], palette(0.15)[:3])
    np.testing.assert_allclose(lone[3], palette(0.85)[:3])
    np.testing.assert_allclose(lone[0], matplotlib.colors.to_rgb("0.45"))
    assert set(figure_style.bonus_colours([-1, 1])) == {-1, 1}


def _lightness(rgb) -> float:
    """CIELAB L* of an sRGB colour."""
    linear = [value / 12.92 if value <= 0.04045 else ((value + 0.055) / 1.055) ** 2.4 for value in rgb]
    y = 0.2126 * linear[0] + 0.7152 * linear[1] + 0.0722 * linear[2]
    return 116 * y ** (1 / 3) - 16 if y > 0.008856 else 903.3 * y


def test_neighbouring_bonuses_differ_in_lightness_and_a_lone_one_is_not_black():
    """The quick preset's -10, -5 and -1 were hard to tell apart (-10 and -5 23 L* apart,
    both near black); a study's lone -3 was black beside a near-black +2."""
    colours = figure_style.bonus_colours([-10, -5, -1, 0, 1])
    lightness = sorted(_lightness(colours[b]) for b in (-10, -5, -1))
    assert min(np.diff(lightness)) >= 25
    lone = figure_style.bonus_colours([-3, 0, 2])
    assert all(30 <= _lightness(lone[b]) <= 70 for b in (-3, 2))
    assert abs(_lightness(lone[-3]) - _lightness(lone[2])) >= 10


def test_a_new_figure_has_the_asked_size_and_the_constrained_layout():
    figure = figure_style.new_figure(3.5, 2.25)
    assert tuple(figure.get_size_inches()) == (3.5, 2.25)
    assert figure.get_layout_engine().__class__.__name__ == "ConstrainedLayoutEngine"


def test_a_saved_figure_embeds_its_fonts_as_truetype(tmp_path):
    """STYLE's pdf.fonttype 42: text in the PDF stays text (the default, 3, draws glyphs)."""
    def build():
        figure = figure_style.new_figure(2, 1)
        figure.add_subplot().set_title("text")
        return figure

    content = figure_style.save_figure(build, tmp_path / "figure.pdf").read_bytes()
    assert b"/FontFile2" in content and b"/Type3" not in content  # TrueType outlines, no Type 3 glyphs
