"""The lock files, read entry by entry: each package's exact version and the sha256 of every file
that pip may install for it (`pip install --require-hashes` accepts those files only)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from packaging.utils import canonicalize_name

REPO = Path(__file__).resolve().parents[1]
CPU_LOCK = REPO / "envs" / "requirements.lock"
CUDA_LOCK = REPO / "envs" / "requirements-cuda.lock"

_ENTRY = re.compile(r"([A-Za-z0-9_.-]+)==(\S+)((?: --hash=sha256:[0-9a-f]{64})+)")


@dataclass(frozen=True)
class Pin:
    name: str  # as the lock spells it
    version: str
    hashes: frozenset[str]


def read_lock(path: Path) -> dict[str, Pin]:
    """Canonical package name -> its pin; any line that is neither a comment nor part of a
    hashed `name==version` entry fails the read."""
    entries = re.sub(r" \\\n\s+", " ", path.read_text())
    pins = {}
    for line in entries.splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        entry = _ENTRY.fullmatch(line)
        assert entry, f"{path.name}: not a hashed pin: {line[:120]}"
        name, version, hashes = entry.groups()
        assert canonicalize_name(name) not in pins, f"{path.name}: {name} is pinned twice"
        pins[canonicalize_name(name)] = Pin(name, version, frozenset(re.findall(r"[0-9a-f]{64}", hashes)))
    return pins
