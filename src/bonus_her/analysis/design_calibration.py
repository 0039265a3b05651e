"""A sequential design's operating characteristics, by simulation: its false verdicts over all
looks and claims, its power look by look, and how many blocks it trains before it stops.

Synthetic studies (bonus_her.analysis.simulate) with the design's largest seed count run look
by look through bonus_her.analysis.sequential.run_looks, the code a real study runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bonus_her.analysis import simulate
from bonus_her.analysis.claim_data import CLAIM_COUNT
from bonus_her.analysis.sequential import run_looks
from bonus_her.study.design import Design


@dataclass(frozen=True)
class DesignRates:
    """A design's operating characteristics over synthetic studies run to its stopping rule."""

    scenario: str
    replications: int
    supported_by_look: np.ndarray  # (looks, claims): share supported at or before each look
    all_supported_by_look: np.ndarray  # (looks,): share with every claim that stops the study supported
    false: np.ndarray  # (claims,): share with a false verdict at any look
    any_false: float  # share of studies with any false verdict
    stopped_by_look: np.ndarray  # (looks,): share of studies stopped at or before each look
    expected_blocks: float

    def as_dict(self) -> dict:
        return {"scenario": self.scenario, "replications": self.replications,
                "supported_by_look": self.supported_by_look.tolist(),
                "all_supported_by_look": self.all_supported_by_look.tolist(), "false": self.false.tolist(),
                "any_false": self.any_false, "stopped_by_look": self.stopped_by_look.tolist(),
                "expected_blocks": self.expected_blocks}


def calibrate_design(shape: simulate.Shape, design: Design, scenario: simulate.Scenario, replications: int,
                     seed: int, n_permutations: int, block: int = 250) -> DesignRates:
    """Synthetic studies of `shape`'s cells with the design's largest seed count, each run
    look by look to its stopping rule; the verdicts a study reaches before it stops count."""
    full = simulate.with_seeds(shape, design.block_seeds * design.max_blocks)
    rng = np.random.default_rng(seed)
    supported = np.zeros((design.max_blocks, CLAIM_COUNT))
    all_supported = np.zeros(design.max_blocks)
    stop = [claim - 1 for claim in design.stop_claims]
    stopped = np.zeros(design.max_blocks)
    false = np.zeros(CLAIM_COUNT)
    any_false = 0.0
    done = 0
    while done < replications:
        count = min(block, replications - done)
        looks = run_looks(simulate.draw_studies(full, scenario, count, rng), design, n_permutations, seed + done)
        wrong = simulate.false_verdicts(looks.codes, scenario)
        false += wrong.sum(axis=0)
        any_false += np.any(wrong, axis=-1).sum()
        for look in range(1, design.max_blocks + 1):
            reached = (looks.decided_at > 0) & (looks.decided_at <= look)
            supported[look - 1] += np.sum(reached & (looks.codes == 1), axis=0)
            all_supported[look - 1] += np.sum(np.all((reached & (looks.codes == 1))[..., stop], axis=-1))
            stopped[look - 1] += np.sum((looks.stopped_at > 0) & (looks.stopped_at <= look))
        done += count
    return DesignRates(scenario.name, replications, supported / replications, all_supported / replications,
                       false / replications,
                       any_false / replications, stopped / replications,
                       float(1 + np.sum(1 - stopped[:-1] / replications)))
