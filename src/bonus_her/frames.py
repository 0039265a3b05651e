"""Checks on the data frames that the pipeline's stages hand to each other."""

from __future__ import annotations

from collections.abc import Iterable

import pandas as pd

from bonus_her.errors import UserError


def require_columns(frame: pd.DataFrame, columns: Iterable[str], what: str) -> None:
    """Fail with the missing column names rather than with a KeyError deep inside a stage."""
    missing = [column for column in columns if column not in frame.columns]
    if missing:
        raise UserError(f"{what} lacks column(s) {', '.join(missing)}; it has {', '.join(map(str, frame.columns))}")
