"""The bytes of a finished training, checked: the model is the one its records name, no file
is a Git LFS pointer in its place, and an archive's files are the ones its manifest lists.

train.json (of trainings since bonus-her recorded it) and every evaluation name the sha256
of the model they describe; an archive of trainings lists the sha256 of each of its files in
a manifest beside them, in `sha256sum` format (so `sha256sum -c SHA256SUMS` checks it too).
These functions read files and return what is wrong, in words naming the file, or nothing:
the callers (archive and restore, the pipeline's check_runs, `bonus-her status`) add the fix.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

MANIFEST = "SHA256SUMS"
MODEL = "model.safetensors"
# What a clone without git-lfs holds in place of a file stored with Git LFS.
LFS_POINTER_START = b"version https://git-lfs.github.com/spec/v1"
_SHA256 = re.compile(r"[0-9a-f]{64}")
_MANIFEST_LINE = re.compile(r"([0-9a-f]{64})  ([^\n]+)")


def file_sha256(path: Path) -> str:
    """The sha256 of a file's bytes (how train.json and an evaluation name their model)."""
    with open(path, "rb") as file:
        return hashlib.file_digest(file, "sha256").hexdigest()


def is_lfs_pointer(path: Path) -> bool:
    with open(path, "rb") as file:
        return file.read(len(LFS_POINTER_START)) == LFS_POINTER_START


LFS_POINTER = "is a Git LFS pointer, not the file itself (a clone without git-lfs)"


def lfs_pointer_line(path: Path) -> str:
    return (f"{path} {LFS_POINTER}: fetch the files with `git lfs pull` (git-lfs installed), or clone the "
            "repository afresh with git-lfs")


def named_model_digests(training: Path) -> list[tuple[Path, str]]:
    """(the record, the model sha256 it names) for train.json, where it names one, and each
    evaluation under eval/; a record that is unreadable or names none is left to the checks
    that read it in full."""
    named = []
    for record in [Path(training) / "train.json", *sorted((Path(training) / "eval").glob("*.json"))]:
        try:
            digest = json.loads(record.read_text()).get("model_sha256")
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(digest, str) and _SHA256.fullmatch(digest):
            named.append((record, digest))
    return named


def model_problem(training: Path) -> str | None:
    """Why the model of a training folder is not the one its train.json and evaluations name
    (missing, an LFS pointer, other bytes), in words that follow the model's path, or None."""
    model = Path(training) / MODEL
    if not model.is_file():
        return "does not exist"
    if is_lfs_pointer(model):
        return LFS_POINTER
    digest = file_sha256(model)
    for record, named in named_model_digests(training):
        if named != digest:
            return f"is not the model that {record} names (sha256 {digest[:12]}, {record.name}'s {named[:12]})"
    return None


def manifest_text(digests: dict[str, str]) -> str:
    """The manifest of files (relative POSIX path -> sha256), one `<sha256>  <path>` line each, by path."""
    return "".join(f"{digest}  {name}\n" for name, digest in sorted(digests.items()))


def read_manifest(path: Path) -> dict[str, str]:
    """Relative path -> sha256 of a manifest; ValueError naming the first malformed line."""
    digests = {}
    for number, line in enumerate(Path(path).read_text().splitlines(), 1):
        match = _MANIFEST_LINE.fullmatch(line)
        if match is None or match[2] in digests or not _is_inner_path(match[2]):
            raise ValueError(f"{path} line {number} is not `<sha256>  <path inside the archive>` listed once")
        digests[match[2]] = match[1]
    return digests


def _is_inner_path(name: str) -> bool:
    parts = name.split("/")
    return not name.startswith("/") and all(part not in ("", ".", "..") for part in parts)
