"""Self-verifying checkpoint files: a magic header, the payload's sha256, then the payload.

The payload is a torch.save archive streamed straight to the file, with the replay
buffers' numpy arrays handed over as tensors that share their memory, so a checkpoint of
full buffers (hundreds of MB) is written without being copied in memory. A truncated or
corrupt file fails the length or hash check, so it is reported and ignored instead of
unpickled.
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import torch

from bonus_her.atomic import write_atomic

MAGIC = b"BONUSHER-CKPT-2\n"
_DIGEST_BYTES = 32


class CorruptCheckpoint(Exception):
    pass


class _HashingWriter(io.RawIOBase):
    """Writes through to a file while hashing every byte, so the payload is read once."""

    def __init__(self, file: BinaryIO) -> None:
        self.file = file
        self.digest = hashlib.sha256()

    def writable(self) -> bool:
        return True

    def write(self, data) -> int:
        self.digest.update(data)
        return self.file.write(data)


def _arrays_as_tensors(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(value))
    if isinstance(value, dict):
        return {key: _arrays_as_tensors(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_arrays_as_tensors(item) for item in value]
    return value


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """Write `state` atomically; numpy arrays in it come back as torch tensors on load."""

    def write(file: BinaryIO) -> None:
        file.write(MAGIC)
        file.write(bytes(_DIGEST_BYTES))  # filled in once the payload is written
        hashing = _HashingWriter(file)
        torch.save(_arrays_as_tensors(state), hashing)
        file.seek(len(MAGIC))
        file.write(hashing.digest.digest())
        file.seek(0, io.SEEK_END)

    write_atomic(path, write, mode="wb")


def load_checkpoint(path: Path) -> dict[str, Any]:
    data = Path(path).read_bytes()
    header = len(MAGIC) + _DIGEST_BYTES
    if len(data) < header or not data.startswith(MAGIC):
        raise CorruptCheckpoint("not a bonus-her checkpoint or cut short in its header")
    digest, payload = data[len(MAGIC) : header], memoryview(data)[header:]
    if hashlib.sha256(payload).digest() != digest:
        raise CorruptCheckpoint(f"checksum mismatch over {len(payload)} payload bytes (truncated or damaged)")
    return torch.load(io.BytesIO(payload), weights_only=False)
