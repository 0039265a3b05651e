"""The checks of a result file's parsed content, each failure one line that names the file,
what is wrong in it, and the pipeline command that rebuilds it."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from bonus_her.common.errors import UserError

# Bounds of the counts a result file may hold: TrainConfig's own limits on a run's size.
MAX_HORIZON = 10_000
MAX_EPISODES = 1_000_000_000
MAX_COUNT = 2**62


def short(value: Any) -> str:
    """A value for an error message, cut to one short line (a forged file may hold anything)."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."


class ResultFileError(UserError):
    """A result file that is damaged, forged or of another run: one line naming it."""

    def __init__(self, path: Path, problem: str, remedy: str) -> None:
        super().__init__(f"{path} {problem}; {remedy}")


def retrain_hint(model: Path) -> str:
    """The pipeline command that retrains the cell of `model` (and rewrites its four files)."""
    return f"retrain that cell: rerun your snakemake command with --forcerun {model}"


def rerun_hint(path: Path) -> str:
    """The pipeline command that rebuilds `path` (and every file of its job)."""
    return f"rebuild it: rerun your snakemake command with --forcerun {path}"


class Checker:
    """Checks on one file's parsed content; the first failure becomes a ResultFileError."""

    def __init__(self, path: Path, remedy: str) -> None:
        self.path, self.remedy = Path(path), remedy

    def fail(self, problem: str) -> ResultFileError:
        return ResultFileError(self.path, problem, self.remedy)

    def get(self, mapping: Any, key: str, where: str = "") -> Any:
        if not isinstance(mapping, dict) or key not in mapping:
            raise self.fail(f"has no {where}{key!r}")
        return mapping[key]

    def integer(self, mapping: Any, key: str, low: int = 0, high: int = MAX_COUNT, where: str = "") -> int:
        value = self.get(mapping, key, where)
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise self.fail(f"has {where}{key!r} = {short(value)}, not an integer in [{low}, {high}]")
        return value

    def number(self, mapping: Any, key: str, low: float = -math.inf, high: float = math.inf, where: str = "") -> float:
        value = self.get(mapping, key, where)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or not low <= value <= high:
            raise self.fail(f"has {where}{key!r} = {short(value)}, not a finite number in [{low:g}, {high:g}]")
        return float(value)

    def equal(self, mapping: Any, key: str, expected: Any, why: str = "it is another run's file") -> None:
        value = self.get(mapping, key)
        if value != expected or type(value) is not type(expected):
            raise self.fail(f"has {key!r} = {short(value)} where {expected!r} belongs ({why})")


def read_json_object(path: Path, remedy: str) -> dict:
    try:
        content = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ResultFileError(path, "does not exist", remedy) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ResultFileError(path, f"is not valid JSON ({error})", remedy) from None
    if not isinstance(content, dict):
        raise ResultFileError(path, "is not a JSON object", remedy)
    return content
