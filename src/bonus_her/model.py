"""The trained-model file: what `train` writes and `evaluate` and the episode example read.

A model file holds the actor and critic weights and the normaliser statistics as arrays,
and the cell, training seed and settings as JSON, in the safetensors layout
(bonus_her.tensorfile), so that opening a model someone sent never runs code. Files of the
pickle-based format of bonus-her 0.1 (`model.pt`) are refused with a line saying so.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from bonus_her.cells import Cell
from bonus_her.config import TrainConfig, config_from_mapping
from bonus_her.errors import UserError
from bonus_her.run_files import MODEL_FILENAME
from bonus_her.tensorfile import TensorFileError, load_tree, save_tree

MODEL_FORMAT = "bonus-her-model/2"
# torch.save archives are zip files; a bare pickle starts with the PROTO opcode and its
# protocol number. A tensor file has its JSON header's "{" right after the 8-byte length.
_PICKLE_SIGNATURES = (b"PK\x03\x04", b"\x80\x02", b"\x80\x03", b"\x80\x04", b"\x80\x05")


class ModelFileError(UserError):
    """A model file that cannot be used; `path` lets a caller say how to rebuild it."""

    def __init__(self, path: Path, problem: str, remedy: str = "retrain its cell") -> None:
        self.path, self.problem = Path(path), problem
        super().__init__(f"model file {str(path)!r} {problem}; {remedy}")

    def with_remedy(self, remedy: str) -> "ModelFileError":
        """The same problem, with the caller's exact instructions for rebuilding the file."""
        return ModelFileError(self.path, self.problem, remedy)


@dataclass(frozen=True)
class SavedModel:
    cell: Cell
    seed: int
    config: TrainConfig
    actor: dict[str, torch.Tensor]
    critic: dict[str, torch.Tensor]
    obs_normalizer: dict[str, Any]
    goal_normalizer: dict[str, Any]


def save_model(path: Path, model: SavedModel) -> None:
    save_tree(path, {
        "format": MODEL_FORMAT,
        "cell": model.cell.label,
        "seed": model.seed,
        "config": model.config.to_dict(),
        "actor": model.actor,
        "critic": model.critic,
        "obs_normalizer": model.obs_normalizer,
        "goal_normalizer": model.goal_normalizer,
    })


def _refuse_pickle(path: Path) -> None:
    with open(path, "rb") as file:
        start = file.read(9)
    if start[8:9] != b"{" and start.startswith(_PICKLE_SIGNATURES):
        raise ModelFileError(
            path, "is in the pickle-based format of bonus-her 0.1, which is never loaded because unpickling can run code",
            f"retrain its cell to get a {MODEL_FILENAME}",
        )


def load_model(path: Path) -> SavedModel:
    """Read and check a model file; ModelFileError (one line, what to do) for any problem."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"model file {str(path)!r} is a directory; expected a {MODEL_FILENAME} written by `bonus-her train`")
    if not path.is_file():
        raise UserError(f"model file {str(path)!r} does not exist; expected a {MODEL_FILENAME} written by `bonus-her train`")
    _refuse_pickle(path)
    try:
        tree = load_tree(path)
    except TensorFileError as error:
        raise ModelFileError(path, f"is not a usable bonus-her model: {error}") from None
    if not isinstance(tree, dict) or tree.get("format") != MODEL_FORMAT:
        found = tree.get("format") if isinstance(tree, dict) else None
        raise ModelFileError(path, f"is not a bonus-her model (format {found!r}, expected {MODEL_FORMAT!r})")
    try:
        return SavedModel(
            cell=Cell.parse(tree["cell"]),
            seed=int(tree["seed"]),
            config=config_from_mapping(tree["config"]),
            actor=dict(tree["actor"]),
            critic=dict(tree["critic"]),
            obs_normalizer=dict(tree["obs_normalizer"]),
            goal_normalizer=dict(tree["goal_normalizer"]),
        )
    except (KeyError, TypeError, ValueError, UserError) as error:
        raise ModelFileError(path, f"has a damaged description ({type(error).__name__}: {error})") from None
