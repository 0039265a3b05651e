"""Atomic file writes: a temp file in the target's directory, fsync, then rename."""

from __future__ import annotations

import glob
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any


def _default_file_mode() -> int:
    """0o666 less the umask: what open() would have given, where mkstemp gives 0o600."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _temp_prefix(path: Path) -> str:
    return f".{path.name}."


def remove_stale_temps(path: Path) -> None:
    """Delete the temp files an interrupted earlier write of `path` left behind (a SIGKILL or
    a power cut skips the cleanup below); one writer per path is assumed, as in the pipeline."""
    for stale in Path(path).parent.glob(f"{glob.escape(_temp_prefix(Path(path)))}*.tmp"):
        stale.unlink(missing_ok=True)


def write_atomic(path: Path, write: Callable[[Any], None], mode: str = "w") -> None:
    """Call write(file) on a temp file and rename it over path only once it is complete."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(path)
    handle, temp_name = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(handle, mode) as file:
            write(file)
            file.flush()
            os.fsync(file.fileno())
        os.chmod(temp_name, _default_file_mode())
        os.replace(temp_name, path)
    except BaseException:
        Path(temp_name).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    write_atomic(path, lambda file: file.write(text))


def write_bytes_atomic(path: Path, data: bytes) -> None:
    write_atomic(path, lambda file: file.write(data), mode="wb")


def write_json_atomic(path: Path, payload: Any) -> None:
    write_text_atomic(path, json.dumps(payload, indent=2, sort_keys=True) + "\n")
