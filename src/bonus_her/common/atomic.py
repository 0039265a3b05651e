"""Atomic file writes: a temp file in the target's directory, fsync, then rename."""

from __future__ import annotations

import fcntl
import glob
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from bonus_her.common.errors import UserError

LOCK_NAME = ".lock"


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


@contextmanager
def locked_directory(directory: Path) -> Iterator[None]:
    """Hold an exclusive lock on `directory` for the block, so that two processes never write
    one folder's files at once; UserError at once if another process holds it. The lock is the
    kernel's (flock on the folder's .lock file): it goes with the process, even on SIGKILL."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise UserError(f"output directory {str(directory)!r} is a file; pass a directory for the training's outputs")
    created = not directory.exists()
    directory.mkdir(parents=True, exist_ok=True)
    try:
        with open(directory / LOCK_NAME, "a") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise UserError(f"output directory {str(directory)!r} is in use by another training (a bonus-her train "
                                "or a pipeline job); wait for it to end, or train into another folder") from None
            yield
    except BaseException:
        # A refused or failed run leaves no folder behind that it made and wrote nothing in.
        if created and [path.name for path in directory.iterdir()] == [LOCK_NAME]:
            (directory / LOCK_NAME).unlink()
            directory.rmdir()
        raise
