"""How much real trainings vary: the figures a study design is sized from.

From a run's per-seed table (seeds.csv), its evaluations (evaluations.csv) and its learning
curves (curves.csv):

* each cell's seed-to-seed spread in every quantity a claim tests: final test success on the
  logit scale, the log of the episodes to half the reference's success, the area under the
  learning curve;
* how alike the cells of one training seed are: the correlation, over seeds, of the cells'
  deviations from their own means (every cell of a seed starts from one initialisation), and
  how much of it the seeds show (its lower confidence bound);
* the spread between test seeds beyond binomial: a fixed policy's success varies from one
  test seed's goals to another's by more than its episodes' binomial noise when some goals
  are harder than others;
* the effect-to-noise ratio of each cell against the reference, per training seed, in each
  quantity and at each point of the learning curves (what an earlier measuring point, a
  smaller budget, would have seen);
* what a training costs, from the Snakemake benchmark files of the run's jobs
  (training_cost).

Spreads are over training seeds, the unit of replication.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats
from scipy.special import logit

from bonus_her.study.cells import Cell

# Final success is put on the logit scale with half a success added either side, so that a
# run at 0 or 1 success keeps a finite value.
QUANTITIES = {
    "logit success": lambda seeds: logit((seeds["test_successes"] + 0.5) / (seeds["test_episodes"] + 1)),
    "log episodes to 50%": lambda seeds: np.log(seeds["episodes_to_50"]),
    "auc": lambda seeds: seeds["auc_test_success"],
}


def _by_cell(seeds: pd.DataFrame, quantity: str) -> pd.DataFrame:
    """(training seed x cell) of one quantity, cells in the seeds table's order."""
    values = seeds.assign(value=QUANTITIES[quantity](seeds).astype(float))
    table = values.pivot(index="train_seed", columns="cell", values="value")
    return table[list(dict.fromkeys(seeds["cell"]))]


def seed_spreads(seeds: pd.DataFrame) -> pd.DataFrame:
    """Per cell and quantity: seeds, mean, standard deviation over training seeds (ddof 1)."""
    rows = []
    for quantity in QUANTITIES:
        table = _by_cell(seeds, quantity)
        for cell in table.columns:
            values = table[cell].dropna()
            rows.append({"cell": cell, "quantity": quantity, "seeds": len(values), "mean": values.mean(),
                         "sd": values.std(ddof=1)})
    return pd.DataFrame(rows)


def pooled_sd(seeds: pd.DataFrame, quantity: str) -> float:
    """The within-cell standard deviation pooled over the cells (each cell's own mean taken out)."""
    table = _by_cell(seeds, quantity)
    deviations = table - table.mean()
    degrees = int(table.notna().sum().sum()) - table.shape[1]
    return float(np.sqrt(np.nansum(deviations.to_numpy() ** 2) / degrees))


# Two points always lie on a line: a correlation needs this many seeds that both cells have.
MIN_CORRELATION_SEEDS = 3


def cell_correlations(seeds: pd.DataFrame, quantity: str) -> pd.DataFrame:
    """Pearson correlation over training seeds between the cells' deviations from their means
    (NaN for two cells that share fewer than MIN_CORRELATION_SEEDS seeds)."""
    table = _by_cell(seeds, quantity)
    return (table - table.mean()).corr(min_periods=MIN_CORRELATION_SEEDS)


def mean_correlation(correlations: pd.DataFrame) -> float:
    """The mean of the correlations between distinct cells (NaN when none is defined)."""
    values = correlations.to_numpy()[~np.eye(len(correlations), dtype=bool)]
    values = values[np.isfinite(values)]
    return float(values.mean()) if len(values) else float("nan")  # NaN: no two cells share 3 seeds


def fewest_shared_seeds(seeds: pd.DataFrame, quantity: str) -> int:
    """The fewest training seeds that any two cells both have (0 with one cell)."""
    present = _by_cell(seeds, quantity).notna().astype(int)
    shared = (present.T @ present).to_numpy()
    off_diagonal = shared[~np.eye(len(shared), dtype=bool)]
    return int(off_diagonal.min()) if len(off_diagonal) else 0


def correlation_lower_bound(correlation: float, seeds: int, level: float = 0.95) -> float:
    """The one-sided lower confidence bound, at `level`, of a correlation measured on `seeds`
    training seeds (Fisher's z, standard error 1/sqrt(seeds - 3); NaN below 4 seeds or for an
    undefined correlation). For a mean over pairs of cells it is cautious: the mean of
    several pairs' estimates varies less than one pair's."""
    if seeds < 4 or not np.isfinite(correlation):
        return float("nan")
    z = np.arctanh(np.clip(correlation, -0.999999, 0.999999))
    return float(np.tanh(z - stats.norm.ppf(level) / np.sqrt(seeds - 3)))


def test_seed_overdispersion(evaluations: pd.DataFrame) -> dict[str, float]:
    """How much a run's success varies between its test seeds beyond binomial noise.

    Per run, Pearson's chi-square of its test seeds' success counts against one common rate
    (the run's pooled rate); summed over the runs that are neither at 0 nor at 1 success, with
    its degrees of freedom (test seeds - 1 per run). `dispersion` is chi-square / df (1 for
    binomial noise alone); `logit_sd` is the spread of a test seed's rate around its run's
    rate on the logit scale that this excess amounts to (the delta method:
    (dispersion - 1) / m / (p (1 - p)) on average, m the episodes per test seed), 0 when
    there is no excess."""
    chi_square = degrees = 0.0
    extra = []
    for _, run in evaluations.groupby(["cell", "train_seed"]):
        successes, episodes = run["test_successes"].to_numpy(float), run["test_episodes"].to_numpy(float)
        rate = successes.sum() / episodes.sum()
        if len(run) < 2 or rate in (0.0, 1.0):
            continue
        expected = episodes * rate
        run_chi = float(np.sum((successes - expected) ** 2 / (expected * (1 - rate))))
        chi_square += run_chi
        degrees += len(run) - 1
        extra.append((run_chi / (len(run) - 1) - 1) / float(episodes.mean()) / (rate * (1 - rate)))
    dispersion = chi_square / degrees if degrees else float("nan")
    excess = float(np.mean(extra)) if extra else float("nan")
    return {"chi_square": chi_square, "df": degrees, "dispersion": dispersion,
            "logit_sd": float(np.sqrt(max(0.0, excess))) if extra else float("nan")}


def effect_to_noise(seeds: pd.DataFrame) -> pd.DataFrame:
    """Per cell other than the reference and quantity: the mean over training seeds of the
    cell minus the reference, its standard deviation, and their ratio (a paired test's power
    grows with it times the square root of the seeds)."""
    rows = []
    reference = Cell(100, 0, "REF").label
    for quantity in QUANTITIES:
        table = _by_cell(seeds, quantity)
        sign = -1.0 if quantity.startswith("log episodes") else 1.0  # fewer episodes is better
        for cell in table.columns:
            if cell == reference:
                continue
            contrast = (sign * (table[cell] - table[reference])).dropna()
            sd = contrast.std(ddof=1)
            rows.append({"cell": cell, "quantity": quantity, "seeds": len(contrast), "mean": contrast.mean(),
                         "sd": sd, "ratio": contrast.mean() / sd if sd > 0 else float("nan")})
    return pd.DataFrame(rows)


def curve_effects(curves: pd.DataFrame, window: int = 5) -> pd.DataFrame:
    """At each point of the learning curves: the reference's mean test success over seeds,
    the seed standard deviation of its logit, and each other cell's effect-to-noise ratio
    against the reference in logit success, each run's success a running mean over `window`
    points (its curve points test few episodes each)."""
    reference = Cell(100, 0, "REF").label
    ordered = curves.sort_values(["cell", "train_seed", "episodes"])
    smoothed = ordered.assign(success=ordered.groupby(["cell", "train_seed"])["test_success_rate"].transform(
        lambda values: values.rolling(window, min_periods=1).mean()))
    rows = []
    for episodes, point in smoothed.groupby("episodes"):
        table = point.pivot(index="train_seed", columns="cell", values="success")
        logits = logit(np.clip(table, 0.005, 0.995))
        row = {"episodes": int(episodes), "reference_success": float(table[reference].mean()),
               "reference_logit_sd": float(logits[reference].std(ddof=1))}
        for cell in table.columns:
            if cell != reference:
                contrast = (logits[cell] - logits[reference]).dropna()
                sd = contrast.std(ddof=1)
                row[f"ratio {cell}"] = float(contrast.mean() / sd) if sd > 0 else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def trained_in_one_job(summary: Path) -> bool:
    """Whether the training of this train.json ran in one job: a training resumed from its
    checkpoint has one code part per start, and its job's benchmark file holds the CPU time
    of its last job alone."""
    return summary.is_file() and len(json.loads(summary.read_text())["provenance"]["code_parts"]) == 1


def training_cost(results: Path) -> dict[str, float]:
    """Mean CPU and wall hours of a training, over the run's trainings that ran in one job,
    and the CPU hours of a training's evaluations, from the benchmark files of its jobs
    (results/benchmarks/{train,evaluate}/<cell>/seed<k>*.tsv; CPU time is what a shared
    machine does not inflate). Empty when no training ran in one job."""
    benchmarks = sorted((results / "benchmarks" / "train").glob("*/seed*.tsv"))
    whole = [path for path in benchmarks
             if trained_in_one_job(results / "cells" / path.parent.name / path.stem / "train.json")]
    if not whole:
        return {}
    trains = [pd.read_csv(path, sep="\t").iloc[0] for path in whole]
    evaluations = sorted((results / "benchmarks" / "evaluate").glob("*/seed*-test*.tsv"))
    evaluate_cpu = sum(float(pd.read_csv(path, sep="\t")["cpu_time"].iloc[0]) for path in evaluations)
    return {"trainings": len(whole), "resumed_trainings_left_out": len(benchmarks) - len(whole),
            "train_cpu_hours": float(np.mean([row["cpu_time"] for row in trains])) / 3600,
            "train_wall_hours": float(np.mean([row["s"] for row in trains])) / 3600,
            "evaluate_cpu_hours": evaluate_cpu / len(benchmarks) / 3600}
