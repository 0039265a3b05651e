"""A study's sequential design: training seeds in blocks, a look at the claims after each
block at its own significance level, and the claims whose decision ends the study.

The tests themselves run in bonus_her.analysis.sequential; this is the design as the config
states it, checked before any training starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bonus_her.common.errors import UserError

# The chance of any false verdict a study allows, over all its claims and looks.
ALPHA = 0.05
CLAIM_COUNT = 5


# A study without a design is one look at the whole ALPHA.
SINGLE_LOOK = (ALPHA,)


@dataclass(frozen=True)
class Design:
    block_seeds: int  # training seeds per block
    spending: tuple[float, ...] = SINGLE_LOOK  # the level of each look; as many looks as blocks at most
    stop_claims: tuple[int, ...] = tuple(range(1, CLAIM_COUNT + 1))  # decided, they end the study

    def __post_init__(self) -> None:
        if self.block_seeds < 1:
            raise UserError(f"design.block_seeds = {self.block_seeds} is not allowed; it must be 1 or more")
        if not self.spending or not all(math.isfinite(a) and 0 < a < 1 for a in self.spending):
            raise UserError(f"design.spending = {list(self.spending)} is not allowed; it must list one level in "
                            "(0, 1) per look")
        if sum(self.spending) > ALPHA + 1e-12:
            raise UserError(f"design.spending = {list(self.spending)} sums to {sum(self.spending):g}; the looks' "
                            f"levels may sum to {ALPHA:g} at most, the study's chance of any false verdict")
        if not self.stop_claims or not set(self.stop_claims) <= set(range(1, CLAIM_COUNT + 1)):
            raise UserError(f"design.stop_when_decided = {list(self.stop_claims)} is not allowed; it must list "
                            f"claims among 1..{CLAIM_COUNT}")

    @property
    def max_blocks(self) -> int:
        return len(self.spending)

    def first_block(self, train_seeds: list[int] | tuple[int, ...]) -> tuple[int, ...]:
        """The training seeds of the first block: the lowest block_seeds, the order in which
        the looks take seeds. Their reference sets the speed levels of every look, so that
        the first look's data, and so its verdicts, stay as they were when later blocks come."""
        return tuple(sorted(train_seeds))[:self.block_seeds]

    def look_of(self, seeds: int) -> int:
        """The look a study of `seeds` training seeds is at: its complete blocks."""
        if seeds % self.block_seeds or not 1 <= seeds // self.block_seeds <= self.max_blocks:
            allowed = ", ".join(str(self.block_seeds * k) for k in range(1, self.max_blocks + 1))
            raise UserError(f"{seeds} training seeds is not a look of this design: blocks of {self.block_seeds} "
                            f"seeds, at most {self.max_blocks} blocks, allow {allowed}")
        return seeds // self.block_seeds


def design_from_config(config: dict | None, seeds: int) -> Design:
    """A study config's `design:` block as a Design; no block is one look of all `seeds`."""
    if config is None:
        return Design(block_seeds=seeds)
    return Design(block_seeds=config["block_seeds"], spending=tuple(float(a) for a in config["spending"]),
                  stop_claims=tuple(config["stop_when_decided"]))
