"""The figures: each writes a real PDF, the same bytes every time, from small made-up tables."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
import pytest

from bonus_her.common.errors import UserError
from bonus_her.report import figure_style, figures, figures_checks, figures_curves, figures_results
from bonus_her.report.figure_specs import FIGURES, figures_of, probability_panel_series
from bonus_her.study.cells import Cell

CELLS = ("0:-1:B", "50:-1:B", "0:+1:B", "50:+1:B", "30:-5:NG", "100:0:REF")


def _table() -> pd.DataFrame:
    rows = []
    for index, label in enumerate(CELLS, start=1):
        cell = Cell.parse(label)
        rows.append({
            "id": index, "cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage,
            "train_seeds": 1, "test_reward_mean": -30.0 - index, "test_reward_std": 0.5 * index,
            "test_success_mean": 0.1 * index, "test_success_std": 0.01 * index,
            "train_reward": -50.0 * index, "train_success": 0.02 * index, "episodes": 400,
            "auc_test_success": 0.2, "episodes_to_50": np.nan, "episodes_to_90": np.nan,
        })
    return pd.DataFrame(rows)


def _curves() -> pd.DataFrame:
    rows = []
    for label in CELLS:
        cell = Cell.parse(label)
        for seed in range(2 if cell.probability == 0 else 1):
            for epoch in range(1, 4):
                rows.append({
                    "cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage,
                    "train_seed": seed, "epoch": epoch, "episodes": 200 * epoch, "train_reward": -40.0,
                    "train_success_rate": 0.1, "test_reward": -35.0,
                    "test_success_rate": min(1.0, 0.1 * epoch + 0.05 * seed),
                })
    return pd.DataFrame(rows)


def _example() -> pd.DataFrame:
    steps = np.arange(1, 11)
    reward = np.where(steps <= 5, -1, 0)
    drawn = (steps % 2).astype(int)
    return pd.DataFrame({"step": steps, "reward": reward, "bonus_drawn": drawn, "reward_with_bonus": reward + drawn})


PLOTTERS: dict[str, Callable[[Path], Path]] = {
    "rr_step.pdf": lambda path: figures_results.plot_step_rewards(_example(), path),
    "rr_rew_vs_sr_testing.pdf": lambda path: figures_results.plot_test_scatter(_table(), path),
    "rr_prob_vs_sr_1B_testing.pdf": lambda path: figures_results.plot_probability_panels(_table(), path),
    "rr_rew_vs_sr_training.pdf": lambda path: figures_results.plot_train_scatter(_table(), path),
    "rr_rew_vs_exp_testing.pdf": lambda path: figures_results.plot_test_reward_bars(_table(), path),
    "learning_curves.pdf": lambda path: figures_curves.plot_learning_curves(_curves(), path),
}


def test_the_registry_names_a_builder_for_every_figure_and_every_builder_once() -> None:
    builders = {name for name in dir(figures) if name.startswith("plot_")}
    assert sorted(spec.builder for spec in FIGURES) == sorted(builders) == sorted(figures.BUILDERS)
    assert all(figures.BUILDERS[name] is getattr(figures, name) for name in builders)
    assert len({spec.name for spec in FIGURES}) == len(FIGURES)
    assert [spec.name for spec in FIGURES if spec.paper] == [
        "rr_step.pdf", "rr_rew_vs_sr_testing.pdf", "rr_prob_vs_sr_1B_testing.pdf", "rr_rew_vs_sr_training.pdf",
        "rr_rew_vs_exp_testing.pdf"]
    captions = Path(__file__).resolve().parents[1] / "workflow" / "report" / "figures"
    assert sorted(path.stem for path in captions.glob("*.rst")) == sorted(spec.stem for spec in FIGURES)


def test_draw_figures_writes_what_the_rule_declares(tmp_path: Path) -> None:
    tables = {"table": _table(), "curves": _curves(), "example": _example()}
    inputs = {}
    for name, frame in tables.items():
        inputs[name] = tmp_path / f"{name}.csv"
        frame.to_csv(inputs[name], index=False)
    chosen = [spec for spec in FIGURES if spec.paper or spec.name == "learning_curves.pdf"]
    outputs = {spec.stem: tmp_path / "figures" / spec.name for spec in chosen}
    figures.draw_figures(inputs, outputs)
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == sorted(spec.name for spec in chosen)
    assert figures_of({"published_curve": None}) == tuple(spec for spec in FIGURES if spec.needs is None)


def test_fig3_draws_the_runs_own_series_and_no_empty_panel() -> None:
    """A study of one's own (here without the paper's -10:NG) gets a panel per series it ran,
    in its order, not the paper's four with 'not run' in one."""
    figure = figures_results._probability_figure(_table())
    titles = [axes.get_title() for axes in figure.axes if axes.get_visible()]
    assert titles == ["P:-1:B", "P:+1:B", "P:-5:NG"]
    assert all(not axes.texts for axes in figure.axes)


def test_fig3_of_a_run_with_the_papers_four_series_is_the_papers_figure() -> None:
    assert probability_panel_series(["-15:NG", "-10:NG", "-5:NG", "-1:B", "0:REF", "+1:B", "+10:G"]) == (
        "-1:B", "+1:B", "-5:NG", "-10:NG")
    assert probability_panel_series(["+2:G", "0:REF", "-3:NG", "+2:G"]) == ("+2:G", "-3:NG")
    assert probability_panel_series(["0:REF"]) == ()


def test_fig3_of_a_run_of_the_reference_alone_says_so() -> None:
    figure = figures_results._probability_figure(_table()[lambda frame: frame["N"] == "REF"])
    assert [text.get_text() for text in figure.axes[0].texts] == ["no bonus cells in this run"]


def test_the_test_reward_bars_are_as_wide_as_their_cells_need() -> None:
    """Three cells drew three slabs across the full page width."""
    few = figures_results._test_reward_bars_figure(_table().iloc[:3])
    many = figures_results._test_reward_bars_figure(pd.concat([_table()] * 12, ignore_index=True))
    assert few.get_size_inches()[0] == figure_style.ONE_COLUMN_IN
    assert many.get_size_inches()[0] == figure_style.FULL_WIDTH_IN


def test_the_reference_line_does_not_stretch_the_axes() -> None:
    table = _table()
    axes = figures_results._train_scatter_figure(table).axes[0]
    assert axes.get_ylim()[1] < 1.5 * table["train_success"].max()
    assert axes.get_xlim()[1] >= 0 >= axes.get_ylim()[0]


def test_the_figure_style_does_not_leak_into_the_caller(tmp_path: Path) -> None:
    before = matplotlib.rcParams["pdf.fonttype"]
    figures_results.plot_test_scatter(_table(), tmp_path / "scatter.pdf")
    assert matplotlib.rcParams["pdf.fonttype"] == before


def test_every_bonus_gets_its_own_colour_and_the_reference_bonus_grey() -> None:
    colours = figure_style.bonus_colours([-15, -10, -5, -1, 0, 1, 10])
    assert len(set(colours.values())) == 7
    assert colours[0] == matplotlib.colors.to_rgb(figure_style.REFERENCE_GREY)


def test_a_missing_column_is_named(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="test_success_mean"):
        figures_results.plot_test_scatter(_table().drop(columns="test_success_mean"), tmp_path / "x.pdf")
    assert not (tmp_path / "x.pdf").exists()


# ---- the extra figures: interval estimates and the bonus-rule check ----------------------


def _interval_table() -> pd.DataFrame:
    table = _table().assign(train_seeds=3)
    table["test_success_ci_low"] = table["test_success_mean"] - 0.05
    table["test_success_ci_high"] = table["test_success_mean"] + 0.04
    table["test_success_wilson_low"] = table["test_success_mean"] - 0.01
    table["test_success_wilson_high"] = table["test_success_mean"] + 0.01
    table.loc[table["cell"] == "50:+1:B", ["test_success_ci_low", "test_success_ci_high"]] = np.nan
    return table


def _check() -> pd.DataFrame:
    rows = []
    for label in CELLS:
        cell = Cell.parse(label)
        for stage, reward in (("NG", -1.0), ("G", 0.0)):
            applies = cell.stage in (stage, "B")
            expected = reward + (cell.bonus * (1 - cell.probability / 100) if applies else 0.0)
            for source in ("rollout", "replay"):
                rows.append({"cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage,
                             "source": source, "stage": stage, "expected_per_step": expected,
                             "measured_per_step": expected + 0.001, "rate_z": 0.5, "flagged": False})
    check = pd.DataFrame(rows)
    check.loc[4, ["measured_per_step", "rate_z", "flagged"]] = [check.loc[4, "expected_per_step"] + 1, np.inf, True]
    check.loc[6, ["measured_per_step", "rate_z"]] = [np.nan, np.nan]
    return check


EXTRA_PLOTTERS: dict[str, Callable[[Path], Path]] = {
    "interval_estimates.pdf": lambda path: figures_checks.plot_interval_estimates(_interval_table(), path),
    "reward_check.pdf": lambda path: figures_checks.plot_reward_check(_check(), path),
}


@pytest.mark.parametrize("name", sorted(PLOTTERS) + sorted(EXTRA_PLOTTERS))
def test_each_figure_is_a_pdf_with_the_same_bytes_on_rerun(tmp_path: Path, name: str) -> None:
    plot = {**PLOTTERS, **EXTRA_PLOTTERS}[name]
    path = tmp_path / "out" / name
    first = plot(path).read_bytes()
    second = plot(path).read_bytes()
    assert first.startswith(b"%PDF") and len(first) > 1000
    assert first == second
    assert [p.name for p in path.parent.iterdir()] == [name], "a temp file was left behind"


def test_interval_panels_follow_the_series_and_show_the_reference() -> None:
    figure = figures_checks._interval_figure(_interval_table())
    titles = [axes.get_title() for axes in figure.axes if axes.get_visible()]
    assert titles == ["P:-1:B", "P:+1:B", "P:-5:NG"]
    first = figure.axes[0]
    assert [tick.get_text() for tick in first.get_yticklabels()] == ["0", "50"]
    reference_mean = float(_interval_table().query("N == 'REF'")["test_success_mean"].iloc[0])
    assert any(np.allclose(line.get_xdata(), reference_mean) for line in first.get_lines())
    # One seed-level bar per cell with an interval (50:+1:B has none), a Wilson line for every cell.
    assert sum(len(bars) for axes in figure.axes for bars in axes.containers) == len(CELLS) - 2
    wilson = [collection for axes in figure.axes for collection in axes.collections if collection.get_linewidth()[0] == 2.4]
    assert sum(len(collection.get_segments()) for collection in wilson) == len(CELLS) - 1
    labels = [text.get_text() for text in figure.legends[0].get_texts()]
    assert "95% t interval over training seeds (3)" in labels and "95% Wilson: evaluation noise only" in labels


def test_reward_check_rings_the_flagged_rows() -> None:
    figure = figures_checks._reward_check_figure(_check())
    right = figure.axes[1]
    assert [text.get_text() for text in right.texts] == ["50:-1:B"]
    assert right.get_ylim()[1] < 10, "an infinite z must be drawn at the edge, not stretch the axis"


def test_extra_figures_name_missing_columns(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="test_success_ci_low"):
        figures_checks.plot_interval_estimates(_interval_table().drop(columns="test_success_ci_low"), tmp_path / "i.pdf")
    with pytest.raises(UserError, match="flagged"):
        figures_checks.plot_reward_check(_check().drop(columns="flagged"), tmp_path / "r.pdf")
    assert not list(tmp_path.iterdir())


def test_interval_figure_with_only_the_reference(tmp_path: Path) -> None:
    table = _interval_table()
    path = figures_checks.plot_interval_estimates(table[table["N"] == "REF"], tmp_path / "interval_estimates.pdf")
    assert path.read_bytes().startswith(b"%PDF")


@pytest.mark.parametrize(("episodes", "label"), [(0, "0"), (75, "75"), (100, "100"), (1500, "1.5k"), (96_000, "96k")])
def test_episode_ticks_read_as_numbers_below_a_thousand(episodes, label):
    assert figures_curves._thousands(episodes, 0) == label


def test_the_interval_legend_names_only_what_is_drawn() -> None:
    def labels(table: pd.DataFrame) -> list[str]:
        return [text.get_text() for text in figures_checks._interval_figure(table).legends[0].get_texts()]

    with_intervals = labels(_interval_table())
    assert any("t interval over training seeds (3)" in label for label in with_intervals)
    assert "its t interval" in with_intervals
    one_seed = _interval_table().assign(train_seeds=1, test_success_ci_low=np.nan, test_success_ci_high=np.nan)
    assert not any("t interval" in label for label in labels(one_seed))
    assert "HER reference" in labels(one_seed)
