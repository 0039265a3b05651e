"""The figures rule's entry: every registered figure (bonus_her.report.figure_specs) drawn by
its builder from the tables the rule was given."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from bonus_her.report.figure_specs import FIGURES
from bonus_her.report.figures_checks import plot_interval_estimates, plot_reward_check
from bonus_her.report.figures_curves import plot_benchmark, plot_learning_curves
from bonus_her.report.figures_results import (
    plot_probability_panels,
    plot_step_rewards,
    plot_test_reward_bars,
    plot_test_scatter,
    plot_train_scatter,
)

# Not mutated: the figures rule's file I/O.
# pragma: no mutate start
# Each FigureSpec names its builder: figure_specs is read by the Snakefile, which must not
# import matplotlib.
BUILDERS = {builder.__name__: builder for builder in (
    plot_learning_curves, plot_test_reward_bars, plot_probability_panels, plot_train_scatter, plot_test_scatter,
    plot_step_rewards, plot_interval_estimates, plot_reward_check, plot_benchmark,
)}


def draw_figures(inputs: dict[str, Path], outputs: dict[str, Path]) -> None:
    """Draw every figure the rule declares (outputs by stem, see bonus_her.report.figure_specs) from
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
