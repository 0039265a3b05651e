"""Files of arrays that cannot carry code: the safetensors layout, streamed, with a checksum.

A model or checkpoint must be safe to open even when it came from someone else: unpickling
(torch.load with weights_only=False, pickle.load) runs whatever the file says. This module
writes and reads the safetensors layout (https://github.com/huggingface/safetensors): an
8-byte little-endian header length, a JSON header giving each array's dtype, shape and byte
range, then the raw bytes. Reading parses JSON and copies bytes, nothing else.

Everything that is not an array (the cell, the config, optimiser settings, RNG states,
progress) is one JSON document in the header's metadata, next to the sha256 of that
document and the data section, so a damaged or truncated file is refused rather than half
loaded. A nested tree of dicts, lists, plain values and arrays is stored with each array
replaced by a reference to its entry, and comes back with numpy arrays and torch tensors
where they were.

Arrays are written straight from their memory, so a checkpoint of full replay buffers
(hundreds of MB) is never copied while it is written.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import torch

from bonus_her.common.atomic import write_atomic

_DTYPE_NAMES = {
    np.dtype(np.float32): "F32",
    np.dtype(np.float64): "F64",
    np.dtype(np.int64): "I64",
    np.dtype(np.int32): "I32",
    np.dtype(np.uint8): "U8",
    np.dtype(np.bool_): "BOOL",
}
_DTYPES = {name: dtype for dtype, name in _DTYPE_NAMES.items()}
_METADATA = "__metadata__"
# Metadata keys: the JSON document and the checksum over it and the data section.
DOCUMENT_KEY = "bonus-her"
DIGEST_KEY = "bonus-her-sha256"
# A header is JSON text; anything larger than this is not one of ours (safetensors' own cap).
_MAX_HEADER_BYTES = 100_000_000
# More dimensions than any array here has (a replay buffer's are 3); a bound, so that a shape
# is checked before its size is computed.
_MAX_DIMENSIONS = 8
_CHUNK_BYTES = 1 << 24


class TensorFileError(Exception):
    """The file is not a readable tensor file of this format, or it is damaged."""


def _is_array(value: Any) -> bool:
    return isinstance(value, (np.ndarray, torch.Tensor))


def _as_numpy(value: np.ndarray | torch.Tensor) -> np.ndarray:
    array = value.detach().cpu().numpy() if isinstance(value, torch.Tensor) else value
    array = np.ascontiguousarray(array)
    if array.dtype not in _DTYPE_NAMES:
        raise TypeError(f"arrays of dtype {array.dtype} cannot be stored; allowed: {', '.join(map(str, _DTYPE_NAMES))}")
    return array


def split_tree(tree: Any) -> tuple[Any, dict[str, np.ndarray]]:
    """(the tree with every array replaced by a reference, the arrays by reference name)."""
    arrays: dict[str, np.ndarray] = {}

    def walk(value: Any, path: str) -> Any:
        if _is_array(value):
            arrays[path] = _as_numpy(value)
            return {"$tensor" if isinstance(value, torch.Tensor) else "$array": path}
        if isinstance(value, dict):
            if not all(isinstance(key, str) for key in value):
                raise TypeError(f"{path or 'the tree'} has a key that is not a string")
            return {key: walk(item, f"{path}/{key}" if path else key) for key, item in value.items()}
        if isinstance(value, (list, tuple)):
            return [walk(item, f"{path}/{index}") for index, item in enumerate(value)]
        if value is None or isinstance(value, (bool, int, float, str)):
            return value
        raise TypeError(f"{path} holds a {type(value).__name__}, which a tensor file cannot store")

    return walk(tree, ""), arrays


def join_tree(skeleton: Any, arrays: dict[str, np.ndarray]) -> Any:
    """The inverse of split_tree: references replaced by their arrays (tensors as tensors)."""
    if isinstance(skeleton, dict):
        if len(skeleton) == 1 and ("$array" in skeleton or "$tensor" in skeleton):
            (kind, name), = skeleton.items()
            if name not in arrays:
                raise TensorFileError(f"the document refers to an array {name!r} that the file lacks")
            return torch.from_numpy(arrays[name]) if kind == "$tensor" else arrays[name]
        return {key: join_tree(item, arrays) for key, item in skeleton.items()}
    if isinstance(skeleton, list):
        return [join_tree(item, arrays) for item in skeleton]
    return skeleton


def _views(arrays: dict[str, np.ndarray]) -> Iterator[memoryview]:
    for array in arrays.values():
        if array.size:
            yield memoryview(array.reshape(-1).view(np.uint8))


def _digest(document: str, arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256(document.encode())
    for view in _views(arrays):
        digest.update(view)
    return digest.hexdigest()


def save_tree(path: Path, tree: Any) -> None:
    """Write `tree` atomically: a reader sees the old file or the complete new one."""
    skeleton, arrays = split_tree(tree)
    document = json.dumps(skeleton, sort_keys=True, separators=(",", ":"), allow_nan=True)
    header: dict[str, Any] = {_METADATA: {DOCUMENT_KEY: document, DIGEST_KEY: _digest(document, arrays)}}
    offset = 0
    for name, array in arrays.items():
        header[name] = {"dtype": _DTYPE_NAMES[array.dtype], "shape": list(array.shape),
                        "data_offsets": [offset, offset + array.nbytes]}
        offset += array.nbytes
    header_bytes = json.dumps(header, separators=(",", ":")).encode()
    header_bytes += b" " * (-len(header_bytes) % 8)  # the data section starts 8-byte aligned

    def write(file: BinaryIO) -> None:
        file.write(struct.pack("<Q", len(header_bytes)))
        file.write(header_bytes)
        for view in _views(arrays):
            file.write(view)

    write_atomic(path, write, mode="wb")


def _read_header(file: BinaryIO, file_size: int) -> dict[str, Any]:
    prefix = file.read(8)
    if len(prefix) < 8:
        raise TensorFileError("it is shorter than a tensor file's header")
    (length,) = struct.unpack("<Q", prefix)
    if length > min(_MAX_HEADER_BYTES, file_size - 8):
        raise TensorFileError("its header length is out of range (not a tensor file, or cut short)")
    try:
        header = json.loads(file.read(length).decode())
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise TensorFileError("its header is not valid JSON (not a tensor file, or damaged)") from None
    except RecursionError:
        raise TensorFileError("its header is nested too deeply to be one of ours") from None
    if not isinstance(header, dict):
        raise TensorFileError("its header is not a JSON object")
    return header


def _entries(header: dict[str, Any], data_size: int) -> list[tuple[str, np.dtype, tuple[int, ...], int, int]]:
    """Each array's (name, dtype, shape, start, end), checked to tile the data section exactly."""
    entries = []
    for name, entry in header.items():
        if name == _METADATA:
            continue
        try:
            dtype = _DTYPES[entry["dtype"]]
            shape = tuple(_whole_number(size) for size in entry["shape"])
            start, end = (_whole_number(value) for value in entry["data_offsets"])
        except (KeyError, TypeError, ValueError):
            raise TensorFileError(f"the entry of array {name!r} is malformed") from None
        if len(shape) > _MAX_DIMENSIONS:
            raise TensorFileError(f"array {name!r} has {len(shape)} dimensions, more than {_MAX_DIMENSIONS}")
        # In Python integers, which cannot overflow: a forged shape such as [2**62, 4] is
        # refused here, since no byte range within the file can match it.
        if end - start != dtype.itemsize * math.prod(shape):
            raise TensorFileError(f"array {name!r} has a byte range that does not match its shape")
        entries.append((name, dtype, shape, start, end))
    entries.sort(key=lambda entry: entry[3])
    position = 0
    for name, _, _, start, end in entries:
        if start != position:
            raise TensorFileError(f"array {name!r} does not start where the previous one ends")
        position = end
    if position != data_size:
        raise TensorFileError(f"its data section holds {data_size} bytes, the header describes {position} (cut short or padded)")
    return entries


def _whole_number(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{value!r} is not a whole number")
    return value


def load_tree(path: Path) -> Any:
    """Read a file written by save_tree; TensorFileError if it is foreign, damaged or truncated."""
    path = Path(path)
    file_size = path.stat().st_size
    with open(path, "rb") as file:
        header = _read_header(file, file_size)
        metadata = header.get(_METADATA)
        if not isinstance(metadata, dict) or not isinstance(metadata.get(DOCUMENT_KEY), str):
            raise TensorFileError("it is a tensor file without a bonus-her document")
        data_start = file.tell()
        entries = _entries(header, file_size - data_start)
        arrays: dict[str, np.ndarray] = {}
        for name, dtype, shape, _, _ in entries:
            array = np.empty(shape, dtype)
            view = memoryview(array.reshape(-1).view(np.uint8))
            for chunk_start in range(0, len(view), _CHUNK_BYTES):
                chunk = view[chunk_start : chunk_start + _CHUNK_BYTES]
                if file.readinto(chunk) != len(chunk):
                    raise TensorFileError(f"array {name!r} is cut short")
            arrays[name] = array
    document = metadata[DOCUMENT_KEY]
    if metadata.get(DIGEST_KEY) != _digest(document, arrays):
        raise TensorFileError(f"checksum mismatch over {file_size} bytes (damaged)")
    try:
        return join_tree(json.loads(document), arrays)
    except json.JSONDecodeError:
        raise TensorFileError("its document is not valid JSON") from None
    except RecursionError:
        raise TensorFileError("its document is nested too deeply to be one of ours") from None
