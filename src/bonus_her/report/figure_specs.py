"""The run's figures, registered once: file, drawing function, inputs, and whether it is one
of the paper's. The figures rule declares one output per entry (its caption is
workflow/report/figures/<stem>.rst), the figures job draws each with its function, and the
tests check every entry against bonus_her.report.figures. Kept apart from that module so that
reading the registry (the Snakefile does) does not import the plotting stack.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import PurePath


@dataclass(frozen=True)
class FigureSpec:
    name: str  # file name under results/<run>/figures/
    builder: str  # the function of bonus_her.report.figures that draws it from its inputs, then the path
    inputs: tuple[str, ...]  # the run's tables it is drawn from, by the figures rule's input names
    paper: bool  # one of the paper's own figures (its LaTeX label names the file)
    needs: str | None = None  # a study setting without which the figure is not made

    @property
    def stem(self) -> str:
        return PurePath(self.name).stem


FIGURES = (
    FigureSpec("rr_step.pdf", "plot_step_rewards", ("example",), paper=True),
    FigureSpec("rr_rew_vs_sr_testing.pdf", "plot_test_scatter", ("table",), paper=True),
    FigureSpec("rr_prob_vs_sr_1B_testing.pdf", "plot_probability_panels", ("table",), paper=True),
    FigureSpec("rr_rew_vs_sr_training.pdf", "plot_train_scatter", ("table",), paper=True),
    FigureSpec("rr_rew_vs_exp_testing.pdf", "plot_test_reward_bars", ("table",), paper=True),
    FigureSpec("learning_curves.pdf", "plot_learning_curves", ("curves",), paper=False),
    FigureSpec("interval_estimates.pdf", "plot_interval_estimates", ("table",), paper=False),
    FigureSpec("reward_check.pdf", "plot_reward_check", ("reward_check",), paper=False),
    FigureSpec("benchmark.pdf", "plot_benchmark", ("benchmark",), paper=False, needs="published_curve"),
)


def figures_of(settings: dict[str, object]) -> tuple[FigureSpec, ...]:
    """The figures a run makes: all, less those whose needed setting is unset."""
    return tuple(spec for spec in FIGURES if spec.needs is None or settings.get(spec.needs) is not None)


# The paper's Fig. 3: four of its series along P.
PAPER_PANEL_SERIES = ("-1:B", "+1:B", "-5:NG", "-10:NG")


def probability_panel_series(series: Iterable[str]) -> tuple[str, ...]:
    """The series of Fig. 3's panels (names such as '+1:B'), from the run's series in its
    order: the paper's four when the run has them all, so a run of the paper's grid draws the
    paper's figure; else every series of the run but the reference, so a study of one's own
    draws its own series and no empty panels."""
    own = tuple(dict.fromkeys(name for name in series if not name.endswith(":REF")))
    return PAPER_PANEL_SERIES if set(PAPER_PANEL_SERIES) <= set(own) else own
