"""The trained-model file: what `train` writes and `evaluate` and the episode example read.

A model file holds the actor and critic weights and the normaliser statistics as arrays,
and the cell, training seed and settings as JSON, in the safetensors layout
(bonus_her.files.tensorfile), so that opening a model someone sent never runs code. Files of the
pickle-based format of bonus-her 0.1 (`model.pt`) are refused with a line saying so.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from bonus_her.agent.networks import Actor, Critic
from bonus_her.agent.normalizer import statistics_problem
from bonus_her.common.errors import MAX_SEED, UserError
from bonus_her.files.run_files import MODEL_FILENAME
from bonus_her.files.tensorfile import TensorFileError, load_tree, save_tree
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig, config_from_record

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
        seed = tree["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise ValueError(f"training seed {str(seed)[:40]!r} is not in 0..{MAX_SEED}")
        model = SavedModel(
            cell=Cell.parse(tree["cell"]),
            seed=seed,
            config=config_from_record(tree["config"]),
            actor=dict(tree["actor"]),
            critic=dict(tree["critic"]),
            obs_normalizer=dict(tree["obs_normalizer"]),
            goal_normalizer=dict(tree["goal_normalizer"]),
        )
    except (KeyError, TypeError, ValueError, UserError) as error:
        raise ModelFileError(path, f"has a damaged description ({type(error).__name__}: {error})") from None
    for network in ("actor", "critic"):
        weights = getattr(model, network)
        if not all(isinstance(value, torch.Tensor) for value in weights.values()):
            raise ModelFileError(path, f"has {network} weights that are not arrays")
        if not all(bool(torch.isfinite(value).all()) for value in weights.values()):
            raise ModelFileError(path, f"has {network} weights that are not finite (NaN or infinite)")
    for name, inputs in (("obs_normalizer", "observation"), ("goal_normalizer", "goal")):
        try:
            problem = statistics_problem(getattr(model, name))
        except (KeyError, TypeError, ValueError):
            problem = "normaliser statistics that are not arrays of numbers"
        if problem is not None:
            raise ModelFileError(path, f"has {inputs} {problem}")
    return model


@dataclass(frozen=True)
class ModelIdentity:
    """The training a model file must come from: its cell, training seed and settings' hash."""

    cell: Cell
    seed: int
    settings_sha256: str


def check_model_identity(model: SavedModel, path: Path, identity: ModelIdentity) -> None:
    """Refuse the model of another training (another cell's model dropped into a cell folder,
    or one trained with other settings) before it is evaluated as this one."""
    settings = model.config.sha256()
    if (model.cell, model.seed, settings) != (identity.cell, identity.seed, identity.settings_sha256):
        raise ModelFileError(path, f"is the model of cell {model.cell.label} seed {model.seed}, settings {settings[:12]}, "
                                   f"where cell {identity.cell.label} seed {identity.seed}, settings "
                                   f"{identity.settings_sha256[:12]} belongs (another training's model)")


def check_model_fits(model: SavedModel, path: Path, obs_dim: int, goal_dim: int, action_dim: int) -> None:
    """Refuse, before any network is built, weights whose shapes are not those that the model's
    own settings give on its env. A file cannot hold more weights than its size allows, so
    settings that pass this check cannot ask for more memory than the file describes."""
    config = model.config
    inputs = obs_dim + goal_dim
    # Networks on the meta device have shapes and no storage: nothing is allocated.
    with torch.device("meta"):
        expected = {
            "actor": Actor(inputs, action_dim, config.hidden_layers, config.hidden_units, config.max_u),
            "critic": Critic(inputs, action_dim, config.hidden_layers, config.hidden_units, config.max_u),
        }
    for name, network in expected.items():
        shapes = {key: tuple(value.shape) for key, value in network.state_dict().items()}
        found = {key: tuple(value.shape) for key, value in getattr(model, name).items()}
        if found != shapes:
            raise ModelFileError(path, f"has {name} weights that do not fit its own settings ({config.hidden_layers} "
                                       f"hidden layers of {config.hidden_units} units on {config.env_id})")
