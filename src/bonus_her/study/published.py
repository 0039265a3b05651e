"""The published learning curves a benchmark preset may name (package data
`published_curves.csv`; bonus_her.analysis.benchmark says where they come from)."""

from __future__ import annotations

import io
from importlib import resources

import pandas as pd

from bonus_her.common.errors import UserError


def published_curves() -> pd.DataFrame:
    text = resources.files("bonus_her").joinpath("data/published_curves.csv").read_text()
    return pd.read_csv(io.StringIO(text))


def published_names() -> tuple[str, ...]:
    return tuple(dict.fromkeys(published_curves()["curve"]))


def published_curve(name: str) -> pd.DataFrame:
    """(epoch, test_success) of one published curve; UserError naming the allowed ones."""
    curves = published_curves()
    chosen = curves[curves["curve"] == name]
    if chosen.empty:
        raise UserError(f"published curve {name!r} is unknown; allowed: {', '.join(published_names())}")
    return chosen[["epoch", "test_success"]].reset_index(drop=True)
