"""A training cell (P, B, N) of the study: parsing, validation and names.

P is the percent of steps that keep the original reward, B the integer bonus added to the
reward when the bonus is drawn, N the stage where it may apply (docs/SEMANTICS.md section 1).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from bonus_her.common.errors import UserError

STAGES = ("NG", "G", "B", "REF")
# Rewards are float32: beyond this a bonus would swamp the -1/0 reward and lose precision in
# sums over an episode (the paper's bonuses lie in -15..10).
MAX_BONUS = 1000
_CELL_PATTERN = re.compile(r"^(?P<p>[^:]+):(?P<b>[^:]+):(?P<n>[^:]+)$")
_DIRNAME_PATTERN = re.compile(r"^P(?P<p>\d+)_B(?P<b>-?\d+)_(?P<n>[A-Z]+)$")


def signed_bonus(bonus: int) -> str:
    """Bonuses read as offsets, so a positive one carries its '+', as in the paper."""
    return f"+{bonus}" if bonus > 0 else str(bonus)


@dataclass(frozen=True, order=True)
class Cell:
    probability: int
    bonus: int
    stage: str

    def __post_init__(self) -> None:
        if isinstance(self.probability, bool) or not isinstance(self.probability, int):
            raise UserError(f"probability {self.probability!r} is not an integer; allowed: 0..100")
        if not 0 <= self.probability <= 100:
            raise UserError(f"probability {self.probability} is out of range; allowed: 0..100")
        if isinstance(self.bonus, bool) or not isinstance(self.bonus, int):
            raise UserError(f"bonus {self.bonus!r} is not an integer")
        if abs(self.bonus) > MAX_BONUS:
            raise UserError(f"bonus {self.bonus} is out of range; allowed: -{MAX_BONUS}..{MAX_BONUS}")
        if self.stage not in STAGES:
            raise UserError(f"stage {self.stage!r} is unknown; allowed: {', '.join(STAGES)}")
        if self.stage == "REF" and (self.probability, self.bonus) != (100, 0):
            raise UserError(
                f"cell {self.probability}:{self.bonus}:REF is not the reference; "
                "the only REF cell is 100:0:REF"
            )

    @classmethod
    def parse(cls, text: str) -> "Cell":
        """Parse 'P:B:N' (e.g. '50:-5:NG', '0:+1:B', '100:0:REF') or a directory name ('P50_B-5_NG')."""
        match = _CELL_PATTERN.match(text.strip())
        if match is None and _DIRNAME_PATTERN.match(text.strip()):
            # The name users see in results/<run>/cells/ means the same cell.
            return cls.from_dirname(text.strip())
        if match is None:
            raise UserError(f"cell {text!r} is not of the form P:B:N (e.g. 50:-5:NG) or a cell directory name "
                            "(e.g. P50_B-5_NG)")
        try:
            probability = int(match["p"])
        except ValueError:
            raise UserError(f"probability {match['p']!r} in cell {text!r} is not an integer; allowed: 0..100") from None
        try:
            bonus = int(match["b"])
        except ValueError:
            raise UserError(f"bonus {match['b']!r} in cell {text!r} is not an integer") from None
        return cls(probability, bonus, match["n"])

    @classmethod
    def from_dirname(cls, name: str) -> "Cell":
        match = _DIRNAME_PATTERN.match(name)
        if match is None:
            raise UserError(f"{name!r} is not a cell directory name like P50_B-5_NG")
        return cls(int(match["p"]), int(match["b"]), match["n"])

    @property
    def label(self) -> str:
        """The paper's name, with an explicit sign on positive bonuses: '0:+1:NG'."""
        return f"{self.probability}:{signed_bonus(self.bonus)}:{self.stage}"

    @property
    def series(self) -> str:
        """The (B, N) series the cell belongs to, e.g. '-1:B'."""
        return self.label.split(":", 1)[1]

    @property
    def dirname(self) -> str:
        """A file-system and wildcard friendly name: 'P50_B-5_NG'."""
        return f"P{self.probability}_B{self.bonus}_{self.stage}"

    @property
    def is_reference(self) -> bool:
        return self.stage == "REF"

    def __str__(self) -> str:
        return self.label


REFERENCE = Cell(100, 0, "REF")
