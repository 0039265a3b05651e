"""Self-verifying checkpoint files: a magic header, the payload's sha256, then the payload.

A truncated or corrupt file fails the length or hash check, so it is reported and ignored
instead of unpickled.
"""

from __future__ import annotations

import hashlib
import io
from pathlib import Path
from typing import Any

import torch

from bonus_her.atomic import write_bytes_atomic

MAGIC = b"BONUSHER-CKPT-1\n"
_DIGEST_BYTES = 32


class CorruptCheckpoint(Exception):
    pass


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    payload = buffer.getvalue()
    write_bytes_atomic(path, MAGIC + hashlib.sha256(payload).digest() + payload)


def load_checkpoint(path: Path) -> dict[str, Any]:
    data = Path(path).read_bytes()
    header = len(MAGIC) + _DIGEST_BYTES
    if len(data) < header or not data.startswith(MAGIC):
        raise CorruptCheckpoint("not a bonus-her checkpoint or cut short in its header")
    digest, payload = data[len(MAGIC) : header], data[header:]
    if hashlib.sha256(payload).digest() != digest:
        raise CorruptCheckpoint(f"checksum mismatch over {len(payload)} payload bytes (truncated or damaged)")
    return torch.load(io.BytesIO(payload), weights_only=False)
