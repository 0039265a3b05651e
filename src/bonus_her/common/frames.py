"""The data frames that the pipeline's stages hand to each other: their checks and their CSV form."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import pandas as pd

from bonus_her.common.atomic import write_text_atomic
from bonus_her.common.errors import UserError

# Six decimals: far below any difference the analyses resolve, and the same text every run.
FLOAT_FORMAT = "%.6f"


def require_columns(frame: pd.DataFrame, columns: Iterable[str], what: str) -> None:
    """Fail with the missing column names rather than with a KeyError deep inside a stage."""
    missing = [column for column in columns if column not in frame.columns]
    if missing:
        raise UserError(f"{what} lacks column(s) {', '.join(missing)}; it has {', '.join(map(str, frame.columns))}")


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """The one CSV form of every table a stage writes: fixed float format, written atomically."""
    write_text_atomic(path, frame.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n"))
