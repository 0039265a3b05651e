"""Resumable training checkpoints that cannot carry code.

A checkpoint is a tree of plain data and arrays (networks, optimiser moments, normalisers,
replay buffers, RNG states, progress) in the safetensors layout of bonus_her.files.tensorfile,
checksummed and written atomically, with the buffers streamed from their memory. Loading
parses JSON and copies bytes; it never unpickles.

CorruptCheckpoint means the file is proven unusable (not a checkpoint, damaged, truncated,
the old pickle format, or another run's): training starts over. An error while reading
(I/O, memory) is not proof of anything and is left to propagate, so the caller can stop
and keep the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from bonus_her.files.tensorfile import TensorFileError, load_tree, save_tree

CHECKPOINT_FORMAT = "bonus-her-checkpoint/3"
# The pickle-based checkpoints of bonus-her 0.1 started with this line.
_PICKLE_MAGIC = b"BONUSHER-CKPT-2\n"


class CorruptCheckpoint(Exception):
    pass


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    save_tree(path, {"format": CHECKPOINT_FORMAT, **state})


def load_checkpoint(path: Path) -> dict[str, Any]:
    with open(path, "rb") as file:
        if file.read(len(_PICKLE_MAGIC)) == _PICKLE_MAGIC:
            raise CorruptCheckpoint("it is in the pickle-based format of bonus-her 0.1, which is never loaded")
    try:
        state = load_tree(path)
    except TensorFileError as error:
        raise CorruptCheckpoint(str(error)) from None
    if not isinstance(state, dict) or state.pop("format", None) != CHECKPOINT_FORMAT:
        raise CorruptCheckpoint(f"it is not a bonus-her checkpoint (format {CHECKPOINT_FORMAT!r} expected)")
    return state
