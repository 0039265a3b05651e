"""A sequential study: training seeds in blocks, the claims tested after each block (a look),
each look with its own share of the error rate.

A design (bonus_her.study.design) fixes, before its trainings run, the training seeds per
block, the significance level spent at each look (its number of entries is the cap on
blocks) and the claims whose decision ends the study. At look j the claim tests run on the seeds of blocks 1..j, Holm's
procedure at that look's level runs over the claims not decided at an earlier look, and a
claim decided once keeps its verdict. Whatever the tests' correlation from one look to the
next, the chance of any false verdict over all looks and claims is at most the sum of the
looks' levels (a union bound: Holm holds its level at each look), so the levels may sum to
ALPHA at most. The study stops at the first look where every claim named to stop it is
decided, or at the last.

Everything is vectorised over leading axes like the claim tests, so that synthetic studies
(bonus_her.planning.design_calibration) calibrate the very code a study runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bonus_her.analysis import claim_tests, stats
from bonus_her.analysis.claim_data import ALPHA, CLAIM_COUNT, ClaimTest, StudyArrays
from bonus_her.study.design import Design

@dataclass
class Looks:
    """Where a study stands after its looks, per claim (leading axes, then claims)."""

    codes: np.ndarray  # +1 supported, -1 contradicted, 0 undecided
    decided_at: np.ndarray  # the look that decided it (1-based), 0 if none has
    results: list[list[ClaimTest]]  # per look, the five tests as they ran there
    data: list[StudyArrays]  # per look, the seeds it saw
    adjusted: np.ndarray  # (..., looks, claims): Holm-adjusted p-values among the claims still open
    stopped_at: np.ndarray  # the look after which the study stops, 0 while it goes on


def two_sided(p_support: np.ndarray, p_contradict: np.ndarray) -> np.ndarray:
    return np.minimum(1.0, 2 * np.minimum(p_support, p_contradict))


def decide(p_support: np.ndarray, p_contradict: np.ndarray, alpha: float = ALPHA) -> tuple[np.ndarray, np.ndarray]:
    """(Holm-adjusted p-values, codes) over the last axis, one entry per claim; code +1
    supported, -1 contradicted, 0 inconclusive. A NaN p-value is a test not performed: it
    leaves the family."""
    adjusted = stats.holm(two_sided(p_support, p_contradict))
    significant = np.isfinite(adjusted) & (adjusted <= alpha)
    return adjusted, np.where(significant, np.where(p_support <= p_contradict, 1, -1), 0)


def _first_seeds(data: StudyArrays, seeds: int) -> StudyArrays:
    return StudyArrays(cells=data.cells, successes=data.successes[..., :seeds], trials=data.trials[..., :seeds],
                       auc=data.auc[..., :seeds], time=data.time[..., :seeds])


def run_looks(data: StudyArrays, design: Design, n_permutations: int = claim_tests.N_PERMUTATIONS,
              seed: int = 0) -> Looks:
    """The claims after each look this study's seeds complete (seeds in block order)."""
    looks = design.look_of(data.success.shape[-1])
    lead = data.success.shape[:-2]
    codes = np.zeros((*lead, CLAIM_COUNT), int)
    decided_at = np.zeros((*lead, CLAIM_COUNT), int)
    stopped_at = np.zeros(lead, int)
    stop = np.array([claim - 1 for claim in design.stop_claims])
    results, seen, adjusted = [], [], []
    for look in range(1, looks + 1):
        alpha = design.spending[look - 1]
        seen.append(_first_seeds(data, look * design.block_seeds))
        tests = claim_tests.run_tests(seen[-1], n_permutations, seed, alpha)
        p_support = np.stack([test.p_support for test in tests], axis=-1)
        p_contradict = np.stack([test.p_contradict for test in tests], axis=-1)
        # A claim decided earlier, or a study already stopped, leaves this look's family.
        open_claims = (codes == 0) & (stopped_at == 0)[..., None]
        p_support, p_contradict = (np.where(open_claims, p, np.nan) for p in (p_support, p_contradict))
        look_adjusted, look_codes = decide(p_support, p_contradict, alpha)
        newly = (look_codes != 0) & open_claims
        codes = np.where(newly, look_codes, codes)
        decided_at = np.where(newly, look, decided_at)
        done = np.all(codes[..., stop] != 0, axis=-1) | (look == design.max_blocks)
        stopped_at = np.where((stopped_at == 0) & done, look, stopped_at)
        results.append(tests)
        adjusted.append(look_adjusted)
    return Looks(codes, decided_at, results, seen, np.stack(adjusted, axis=-2), stopped_at)
