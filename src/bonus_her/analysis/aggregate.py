"""Collect a run's run records into the results tables and the learning curves.

Every number is computed from the run records (bonus_her.analysis.results) of the files the train
and evaluate jobs wrote, one per (cell, training seed), in the order they are given: the
study's table order. The unit of
replication is the training seed: seeds.csv has one row per (cell, training seed), its test
success pooled over all of its test episodes, and table.csv's intervals run over those rows
(bonus_her.analysis.stats). The std columns of table.csv are the paper's std over its 5 test
seeds: population std (ddof = 0) over the test seeds within each training seed, pooled over
the cell's training seeds (the root of the mean within-seed variance; with one training seed,
exactly the paper's). A measure of evaluation spread, not an interval: the seed-to-seed
spread is seed_sd_success.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from bonus_her.analysis import stats
from bonus_her.analysis.results import PROVENANCE_FIELDS, read_run_record
from bonus_her.analysis.reward_check import STAGE_REWARD
from bonus_her.common.errors import UserError
from bonus_her.common.frames import write_csv
from bonus_her.files.run_files import CURVE_COLUMNS
from bonus_her.study.cells import REFERENCE, Cell

SPEED_COLUMNS = tuple(f"{name}_{round(100 * fraction)}" for fraction in stats.REACH_FRACTIONS
                      for name in ("episodes_to", "reached"))
SEED_COLUMNS = (
    "cell", "P", "B", "N", "train_seed", "test_episodes", "test_successes", "test_success", "test_reward",
    "train_reward", "train_success", "episodes", "auc_test_success", *SPEED_COLUMNS, "realised_pressure",
)
TABLE_COLUMNS = (
    "id", "cell", "P", "B", "N", "env", "horizon", "episodes", "train_seeds", "test_episodes",
    "test_reward_mean", "test_reward_std", "test_success_mean", "test_success_std",
    "test_success_ci_low", "test_success_ci_high", "test_success_wilson_low", "test_success_wilson_high",
    "test_success_median", "test_success_median_low", "test_success_median_high", "seed_sd_success",
    "train_reward", "train_success", "auc_test_success", *SPEED_COLUMNS,
)
EVALUATION_COLUMNS = (
    "cell", "P", "B", "N", "train_seed", "test_seed", "test_episodes", "test_successes", "test_reward",
    "test_success_rate",
)
STAGE_COLUMNS = (
    "cell", "P", "B", "N", "train_seed", "source", "goal", "stage", "steps", "reward_sum", "bonus_steps",
    "drawn_steps",
)
CURVE_TABLE_COLUMNS = ("cell", "P", "B", "N", "train_seed", *CURVE_COLUMNS)


def cell_columns(cell: Cell) -> dict:
    return {"cell": cell.label, "P": cell.probability, "B": cell.bonus, "N": cell.stage}


class Runs:
    """The run records of a study, keyed by (cell, training seed), in the given order."""

    def __init__(self, records: Sequence[dict]) -> None:
        self.records = {}
        for record in records:
            key = (Cell.parse(record["cell"]), int(record["seed"]))
            if key in self.records:
                raise UserError(f"two run records of cell {record['cell']} seed {record['seed']}; each (cell, seed) has one")
            self.records[key] = record
        self.cells = tuple(dict.fromkeys(cell for cell, _ in self.records))

    @classmethod
    def read(cls, paths: Sequence[Path]) -> "Runs":
        return cls([read_run_record(Path(path)) for path in paths])

    def seeds(self, cell: Cell) -> list[int]:
        return [seed for other, seed in self.records if other == cell]

    def items(self):
        return self.records.items()

    def __getitem__(self, key: tuple[Cell, int]) -> dict:
        return self.records[key]

    def cell_id(self, cell: Cell) -> int:
        return self.cells.index(cell) + 1


def collect_evaluations(runs: Runs) -> pd.DataFrame:
    """One row per (cell, training seed, test seed): that evaluation's episodes, successes,
    mean reward and success rate."""
    rows = [
        {**cell_columns(cell), "train_seed": seed, "test_seed": result["test_seed"],
         "test_episodes": result["episodes"], "test_successes": result["successes"],
         "test_reward": result["test_reward"], "test_success_rate": result["test_success_rate"]}
        for (cell, seed), record in runs.items()
        for result in record["evaluations"]
    ]
    return pd.DataFrame(rows, columns=list(EVALUATION_COLUMNS))


def collect_stage_rewards(runs: Runs) -> pd.DataFrame:
    """Per (cell, seed), training steps and rewards per stage (NG, G) as the rollouts drew
    them, and the replayed transitions the critic learned from, per goal and stage: the
    inputs of the reward check. drawn_steps is known for replayed transitions only (the
    rollout totals record applied bonuses)."""
    rows = []
    for (cell, seed), record in runs.items():
        columns = {**cell_columns(cell), "train_seed": seed}
        for stage, totals in record["stage_rewards"].items():
            rows.append({**columns, "source": "rollout", "goal": "original", "stage": stage, **totals,
                         "drawn_steps": np.nan})
        for key, totals in record["replay_rewards"].items():
            goal, stage = key.split("/")
            rows.append({
                **columns, "source": "replay", "goal": goal, "stage": stage, "steps": totals["transitions"],
                "reward_sum": totals["reward_sum"], "bonus_steps": totals["bonus_transitions"],
                "drawn_steps": totals["drawn_transitions"],
            })
    return pd.DataFrame(rows, columns=list(STAGE_COLUMNS))


def collect_curves(runs: Runs) -> pd.DataFrame:
    rows = [{**cell_columns(cell), "train_seed": seed, **point}
            for (cell, seed), record in runs.items() for point in record["curve"]]
    return pd.DataFrame(rows, columns=list(CURVE_TABLE_COLUMNS))


def realised_pressure(stage_rewards: dict[str, dict]) -> float:
    """Minus the bonus a run actually received per training step, over all its steps: the
    nominal pressure -B(1 - P/100) counts only steps of the cell's stage."""
    steps = sum(totals["steps"] for totals in stage_rewards.values())
    bonus = sum(totals["reward_sum"] - STAGE_REWARD[stage] * totals["steps"] for stage, totals in stage_rewards.items())
    return -bonus / steps if steps else float("nan")


def speed_undefined(reference_success: float) -> str:
    """Why no learning speed can be measured against this reference level ('' when one can).
    A level of zero is no level: every curve is at or above it from its first point, so each
    run would 'reach' it at once and the speed columns would read as the fastest possible."""
    if not np.isfinite(reference_success):
        return "the run has no reference cell (100:0:REF), whose final test success sets the levels"
    if reference_success <= 0:
        return (f"the reference's final test success is {reference_success:.3f}, so the levels (50% and 90% of it) "
                "are zero and every run would reach them at its first evaluation")
    return ""


def speed(curve: pd.DataFrame, reference_success: float) -> dict[str, float]:
    """Episodes to reach each fraction of the reference's final success (censored at the
    budget) and whether it was reached, for one run's learning curve; NaN where the level is
    undefined (speed_undefined)."""
    ordered = curve.sort_values("epoch")
    known = not speed_undefined(reference_success)
    values = {}
    for fraction in stats.REACH_FRACTIONS:
        time, reached = stats.episodes_to_reach(
            ordered["test_success_rate"].to_numpy(float), ordered["episodes"].to_numpy(float),
            fraction * reference_success, stats.RUNNING_WINDOW,
        )
        values[f"episodes_to_{round(100 * fraction)}"] = float(time) if known else np.nan
        values[f"reached_{round(100 * fraction)}"] = float(reached) if known else np.nan
    return values


def reference_level(evaluations: pd.DataFrame, level_seeds: Sequence[int] | None = None) -> float:
    """The reference's final test success: the mean over its training seeds (those of
    `level_seeds` only, when given) of each seed's test episodes pooled (NaN without the
    reference)."""
    reference = evaluations[evaluations["cell"] == REFERENCE.label]
    if level_seeds is not None:
        reference = reference[reference["train_seed"].isin(list(level_seeds))]
    runs = reference.groupby("train_seed")[["test_episodes", "test_successes"]].sum()
    return float((runs["test_successes"] / runs["test_episodes"]).mean()) if len(runs) else float("nan")


def build_seeds(runs: Runs, curves: pd.DataFrame, evaluations: pd.DataFrame,
                level_seeds: Sequence[int] | None = None) -> pd.DataFrame:
    """One row per (cell, training seed): the run's pooled test results, train results,
    learning speed and realised pressure (see SEED_COLUMNS). The speed's levels are fractions
    of the reference's final success over `level_seeds` (all its seeds when None): a
    sequential study passes its first block's, so that the level is fixed at the first look
    and a later block leaves every earlier seed's row, and so every earlier look, as it was."""
    tests = evaluations.assign(reward_total=evaluations["test_reward"] * evaluations["test_episodes"])
    pooled = tests.groupby(["cell", "train_seed"])[["test_episodes", "test_successes", "reward_total"]].sum()
    level = reference_level(evaluations, level_seeds)
    rows = []
    for (cell, seed), run in runs.items():
        totals = pooled.loc[(cell.label, seed)]
        curve = curves[(curves["cell"] == cell.label) & (curves["train_seed"] == seed)]
        rows.append({
            **cell_columns(cell), "train_seed": seed,
            "test_episodes": int(totals["test_episodes"]), "test_successes": int(totals["test_successes"]),
            "test_success": totals["test_successes"] / totals["test_episodes"],
            "test_reward": totals["reward_total"] / totals["test_episodes"],
            "train_reward": run["train_reward"], "train_success": run["train_success_rate"],
            "episodes": int(run["episodes"]), "auc_test_success": float(curve["test_success_rate"].mean()),
            **speed(curve, level), "realised_pressure": realised_pressure(run["stage_rewards"]),
        })
    return pd.DataFrame(rows, columns=list(SEED_COLUMNS))


def within_seed_std(evaluations: pd.DataFrame, column: str) -> float:
    """Population std of `column` over the test seeds of each training seed, pooled over the
    training seeds: sqrt(mean over seeds of the within-seed variance). The std over all
    evaluations would add the training seeds' differences to the test seeds' spread."""
    variances = evaluations.groupby("train_seed", sort=True)[column].var(ddof=0)
    return float(np.sqrt(variances.mean()))


def build_table(records: Runs, seeds: pd.DataFrame, evaluations: pd.DataFrame) -> pd.DataFrame:
    """One row per cell, in the study's order (see TABLE_COLUMNS)."""
    rows = []
    for cell in records.cells:
        runs = seeds[seeds["cell"] == cell.label]
        tests = evaluations[evaluations["cell"] == cell.label]
        success = runs["test_success"].to_numpy(float)
        floor = float(np.mean(stats.evaluation_variance(runs["test_successes"], runs["test_episodes"])))
        low, high = stats.t_interval(success, floor)
        median_low, median_high = stats.median_interval(success)
        wilson_low, wilson_high = stats.wilson_interval(runs["test_successes"].sum(), runs["test_episodes"].sum())
        summary = records[cell, records.seeds(cell)[0]]
        speeds = {}
        for fraction in stats.REACH_FRACTIONS:
            percent = round(100 * fraction)
            times, reached = runs[f"episodes_to_{percent}"].to_numpy(float), runs[f"reached_{percent}"].to_numpy(float)
            known = np.all(np.isfinite(reached))
            speeds[f"episodes_to_{percent}"] = stats.km_median(times, reached.astype(bool)) if known else np.nan
            speeds[f"reached_{percent}"] = float(reached.mean()) if known else np.nan
        rows.append({
            "id": records.cell_id(cell), **cell_columns(cell), "env": summary["env"],
            "horizon": int(summary["horizon"]), "episodes": int(runs["episodes"].iloc[0]),
            "train_seeds": len(runs), "test_episodes": int(runs["test_episodes"].sum()),
            "test_reward_mean": float(runs["test_reward"].mean()),
            "test_reward_std": within_seed_std(tests, "test_reward"),
            "test_success_mean": float(success.mean()),
            "test_success_std": within_seed_std(tests, "test_success_rate"),
            "test_success_ci_low": float(low), "test_success_ci_high": float(high),
            "test_success_wilson_low": float(wilson_low), "test_success_wilson_high": float(wilson_high),
            "test_success_median": float(np.median(success)), "test_success_median_low": float(median_low),
            "test_success_median_high": float(median_high), "seed_sd_success": float(stats.seed_sd(success)),
            "train_reward": float(runs["train_reward"].mean()), "train_success": float(runs["train_success"].mean()),
            "auc_test_success": float(runs["auc_test_success"].mean()), **speeds,
        })
    return pd.DataFrame(rows, columns=list(TABLE_COLUMNS))


def collect_timing(runs: Runs) -> pd.DataFrame:
    """Wall time per training job: kept apart from table.csv, which must be deterministic."""
    return pd.DataFrame([{"cell": cell.label, "train_seed": seed, "episodes": run["episodes"],
                          "seconds": run["seconds"], "device": run["device"]} for (cell, seed), run in runs.items()])


PROVENANCE_COLUMNS = ("cell", "train_seed", *PROVENANCE_FIELDS, "code_parts")
NO_CHECKOUT = "not a checkout"  # the code of a training run from an installed package, not a git checkout


def code_parts_text(provenance: dict) -> str | None:
    """Every code version a training ran under, in order, with the episode each took over from
    ("from episode 0: <commit>; from episode 4000: <commit> (modified)"); None for a training
    that predates the record of its parts."""
    parts = provenance.get("code_parts")
    if not parts:
        return None
    return "; ".join(f"from episode {part['from_episode']}: {part['git_commit'] or NO_CHECKOUT}"
                     f"{' (modified)' if part['git_dirty'] else ''}" for part in parts)


def collect_provenance(runs: Runs) -> pd.DataFrame:
    """Where each training ran and under which code: kept apart from table.csv, which must be
    deterministic. git_commit is the code the training started with; code_parts names every
    version of a training resumed under other code."""
    return pd.DataFrame([{"cell": cell.label, "train_seed": seed,
                          **{name: run["provenance"].get(name) for name in PROVENANCE_FIELDS},
                          "code_parts": code_parts_text(run["provenance"])}
                         for (cell, seed), run in runs.items()], columns=list(PROVENANCE_COLUMNS))


def per_run_tables(runs: Runs, level_seeds: Sequence[int] | None = None) -> tuple[pd.DataFrame, pd.DataFrame,
                                                                                  pd.DataFrame]:
    """(curves, evaluations, seeds) of these runs: the tables every per-seed analysis reads
    (`level_seeds` as in build_seeds)."""
    curves, evaluations = collect_curves(runs), collect_evaluations(runs)
    return curves, evaluations, build_seeds(runs, curves, evaluations, level_seeds)


def aggregate_run(run_records: Sequence[Path], outputs: dict[str, Path],
                  level_seeds: Sequence[int] | None = None) -> None:
    """Read every run record, then write the tables; nothing is written if a record is bad.
    `level_seeds`: the training seeds whose reference sets the speed levels (build_seeds)."""
    runs = Runs.read(run_records)
    curves, evaluations, seeds = per_run_tables(runs, level_seeds)
    frames = {
        "curves": curves, "evaluations": evaluations, "seeds": seeds,
        "stage_rewards": collect_stage_rewards(runs),
        "table": build_table(runs, seeds, evaluations), "timing": collect_timing(runs),
        "provenance": collect_provenance(runs),
    }
    for name, frame in frames.items():
        write_csv(frame, Path(outputs[name]))
    if reason := speed_undefined(reference_level(evaluations, level_seeds)):
        print(f"warning: no learning speed (the episodes_to_* and reached_* columns are empty): {reason}")
