"""The analysis stage: the paper beside the reproduction, the abstract's claims as tests,
and the check of the bonus rule, each as a CSV file and a LaTeX table."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from bonus_her.analysis.claims import check_claims
from bonus_her.analysis.compare import build_comparison, protocol_differences, untrained_paper_cells
from bonus_her.analysis.reward_check import ReplaySchedule, build_reward_check
from bonus_her.common.frames import write_csv
from bonus_her.study.config import TrainConfig
from bonus_her.study.design import design_from_config
from bonus_her.report import latex
from bonus_her.report.findings import render_findings


def analyse(inputs: dict[str, Path], outputs: dict[str, Path], training: TrainConfig, design: dict | None = None) -> None:
    """From the run's table, seeds and stage rewards (inputs by name), write the three
    analyses and their tables (outputs `comparison`, `comparison_tex`, and so on); the
    claims at the look the study's seeds complete under `design` (a config's design block);
    the reward check with the replay schedule of the run's `training` settings; and the
    report's findings (output `findings_tex`) from the claims, seeds and table."""
    table, seeds = pd.read_csv(inputs["table"]), pd.read_csv(inputs["seeds"])
    comparison = build_comparison(table, seeds)
    claims = check_claims(seeds, design=design_from_config(design, seeds["train_seed"].nunique()))
    check = build_reward_check(pd.read_csv(inputs["stage_rewards"]), ReplaySchedule.of(training))
    differences = protocol_differences(table)
    untrained = len(untrained_paper_cells(table))
    for frame, name, render in (
        (comparison, "comparison", lambda frame: latex.render_comparison_table(
            frame, differences, untrained, run_ids=dict(zip(table["cell"], table["id"])))),
        (claims, "claims", latex.render_claims_table),
        (check, "reward_check", latex.render_reward_check_table),
    ):
        write_csv(frame, Path(outputs[name]))
        latex.write_tex(render(frame), Path(outputs[f"{name}_tex"]))
    latex.write_tex(render_findings(claims, seeds, table), Path(outputs["findings_tex"]))
    print(f"comparison: {len(comparison)} cells of this run beside the paper's; {untrained} of the paper's cells, "
          "which this run did not train, counted in the caption")
    flagged = check[check["flagged"]]
    print(f"reward check: {len(flagged)} of {len(check)} rows (cell, source, goal, stage) flagged")
