"""A sequential design's operating characteristics, by simulation: its false verdicts over all
looks and claims, its power look by look, and how many blocks it trains before it stops.

Synthetic studies (bonus_her.planning.simulate) with the design's largest seed count run look
by look through bonus_her.analysis.sequential.run_looks, the code a real study runs.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from bonus_her.planning import simulate
from bonus_her.analysis.claim_data import CLAIM_COUNT
from bonus_her.analysis.sequential import run_looks
from bonus_her.common.errors import UserError
from bonus_her.study.cells import REFERENCE
from bonus_her.study.design import Design


@dataclass(frozen=True)
class DesignRates:
    """A design's operating characteristics over synthetic studies run to its stopping rule."""

    scenario: str
    replications: int
    supported_by_look: np.ndarray  # (looks, claims): share supported at or before each look
    contradicted_by_look: np.ndarray  # (looks, claims): share contradicted at or before each look
    all_supported_by_look: np.ndarray  # (looks,): share with every claim that stops the study supported
    all_decided_by_look: np.ndarray  # (looks,): share with every claim that stops the study decided, either way
    false: np.ndarray  # (claims,): share with a false verdict at any look
    any_false: float  # share of studies with any false verdict
    stopped_by_look: np.ndarray  # (looks,): share of studies stopped at or before each look
    expected_blocks: float

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "replications": self.replications,
                "supported_by_look": self.supported_by_look.tolist(),
                "contradicted_by_look": self.contradicted_by_look.tolist(),
                "all_supported_by_look": self.all_supported_by_look.tolist(),
                "all_decided_by_look": self.all_decided_by_look.tolist(), "false": self.false.tolist(),
                "any_false": self.any_false, "stopped_by_look": self.stopped_by_look.tolist(),
                "expected_blocks": self.expected_blocks}


def calibrate_design(shape: simulate.Shape, design: Design, scenario: simulate.Scenario, replications: int,
                     seed: int, n_permutations: int, block: int = 250) -> DesignRates:
    """Synthetic studies of `shape`'s cells with the design's largest seed count, each run
    look by look to its stopping rule, the speed's level fixed by the first block as the
    pipeline fixes it; the verdicts a study reaches before it stops count."""
    full = simulate.with_seeds(shape, design.block_seeds * design.max_blocks)
    rng = np.random.default_rng(seed)
    supported = np.zeros((design.max_blocks, CLAIM_COUNT))
    contradicted = np.zeros((design.max_blocks, CLAIM_COUNT))
    all_supported = np.zeros(design.max_blocks)
    all_decided = np.zeros(design.max_blocks)
    stop = [claim - 1 for claim in design.stop_claims]
    stopped = np.zeros(design.max_blocks)
    false = np.zeros(CLAIM_COUNT)
    any_false = 0.0
    done = 0
    while done < replications:
        count = min(block, replications - done)
        data = simulate.draw_studies(full, scenario, count, rng, level_seeds=design.block_seeds)
        looks = run_looks(data, design, n_permutations, seed + done)
        wrong = simulate.false_verdicts(looks.codes, scenario)
        false += wrong.sum(axis=0)
        any_false += np.any(wrong, axis=-1).sum()
        for look in range(1, design.max_blocks + 1):
            reached = (looks.decided_at > 0) & (looks.decided_at <= look)
            supported[look - 1] += np.sum(reached & (looks.codes == 1), axis=0)
            contradicted[look - 1] += np.sum(reached & (looks.codes == -1), axis=0)
            all_supported[look - 1] += np.sum(np.all((reached & (looks.codes == 1))[..., stop], axis=-1))
            all_decided[look - 1] += np.sum(np.all(reached[..., stop], axis=-1))
            stopped[look - 1] += np.sum((looks.stopped_at > 0) & (looks.stopped_at <= look))
        done += count
    return DesignRates(scenario.name, replications, supported / replications, contradicted / replications,
                       all_supported / replications, all_decided / replications, false / replications,
                       any_false / replications, stopped / replications,
                       float(1 + np.sum(1 - stopped[:-1] / replications)))


# The learning curve's time constants and speed spreads searched when a scenario is fitted (a
# reference that reaches half its success late, as the pilot's does, needs the long ones).
TIME_CONSTANTS = (0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.25, 1.5, 2.0)
SPEED_SPREADS = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 0.8)


def _log_time_summary(data, shape: simulate.Shape) -> tuple[float, float]:
    """(the reference's sd of log time over seeds, averaged over studies as a variance; its
    mean log time as a fraction of the budget's log) of synthetic studies."""
    log_time = np.log(data.time[:, data.reference()])
    budget = np.log(shape.epochs * shape.epoch_episodes)
    return float(np.sqrt(np.mean(np.var(log_time, axis=-1, ddof=1)))), float(np.mean(log_time) / budget)


def _reference_row(measured: dict, quantity: str) -> dict:
    return next(row for row in measured["spreads"] if row["cell"] == REFERENCE.label and row["quantity"] == quantity)


def fitted_scenario(measured: dict, shape: simulate.Shape, replications: int = 200, seed: int = 0) -> simulate.Scenario:
    """The generator's null scenario for a measured spread (validation/study/measure.py's
    JSON): every cell drawn like the measured reference, with its median final success and
    its seed spread on the logit scale, as their shared share the one-sided 95% lower bound of
    the mean correlation of a seed's cells (0 if negative or undefined: a few seeds' correlation
    is mostly noise, and a shared seed effect the seeds do not show would lend the paired tests
    power they may not have) and the test seeds' logit spread; logistic learning curves
    whose time constant and speed spread are the pair, of a grid, whose synthetic log times
    come closest to the reference's (their sd over seeds, and their mean against the
    budget's log). The reference's spread, not the cells' pooled one: under no effect every
    cell is like the reference, and cells that do not learn at all vary far less."""
    success = _reference_row(measured, "logit success")
    base = simulate.Scenario(
        f"the pilot's spread ({success['seeds']} reference seeds)", success=float(1 / (1 + np.exp(-success["mean"]))),
        seed_sd=float(success["sd"]), curve="logistic",
        shared=float(np.clip(np.nan_to_num(measured["correlation_lower_bound"]["logit success"]), 0.0, 0.95)),
        test_seed_sd=float(np.nan_to_num(measured["test_seeds"]["logit_sd"])))
    target_sd = float(_reference_row(measured, "log episodes to 50%")["sd"])
    target_time = float(measured["reference_log_time_fraction"])
    best, best_distance = base, np.inf
    for time_constant in TIME_CONSTANTS:
        for speed_sd in SPEED_SPREADS:
            candidate = replace(base, time_constant=time_constant, speed_sd=speed_sd)
            data = simulate.draw_studies(shape, candidate, replications, np.random.default_rng(seed))
            sd, fraction = _log_time_summary(data, shape)
            distance = ((sd - target_sd) / max(target_sd, 1e-3)) ** 2 + ((fraction - target_time) / 0.01) ** 2
            if distance < best_distance:
                best, best_distance = candidate, distance
    return best


def measured_pattern(measured: dict) -> dict[str, float]:
    """Each cell's shift of logit final success against the reference, as measured
    (validation/study/measure.py's JSON: the mean over shared training seeds of the cell's
    logit success minus the reference's)."""
    rows = [row for row in measured["effect_to_noise"] if row["quantity"] == "logit success"]
    if not rows or not all(np.isfinite(row["mean"]) for row in rows):
        raise UserError("the measured spread has no finite 'logit success' effect per cell; rerun "
                        "validation/study/measure.py")
    return {row["cell"]: float(row["mean"]) for row in rows}


def pooled_cell_sd(measured: dict) -> float:
    """The measured seed spread (logit success) of the cells other than the reference, pooled
    as the root of their mean variance."""
    sds = [row["sd"] for row in measured["spreads"]
           if row["quantity"] == "logit success" and row["cell"] != REFERENCE.label]
    if not sds or not all(np.isfinite(sds)):
        raise UserError("the measured spread has no finite 'logit success' sd for a cell other than the "
                        "reference; rerun validation/study/measure.py")
    return float(np.sqrt(np.mean(np.square(sds))))
