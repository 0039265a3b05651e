"""Where the networks train, and whether CUDA is usable here, said in one line with the reason.

A GPU node gets torch's CUDA build from `TORCH=cuda bash install.sh`; that build still runs
on the CPU where no GPU or too old a driver is found. The install, `bonus-her --version`,
the provenance of every result and the refusal of `device: cuda` all say which case holds,
in the words of `TorchCuda.describe`.
"""

from __future__ import annotations

import os
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import torch

from bonus_her.common.errors import UserError

# The oldest NVIDIA Linux driver each CUDA major version runs on (NVIDIA's CUDA release notes).
MIN_DRIVER = {13: 580}
# Where a loaded NVIDIA kernel driver states its version.
DRIVER_VERSION_FILE = Path("/proc/driver/nvidia/version")


@dataclass(frozen=True)
class TorchCuda:
    """What decides whether torch can train on a GPU here."""

    torch: str  # torch.__version__, e.g. "2.13.0+cu130"
    built_for: str | None  # the CUDA version torch was built for; None for a CPU build
    gpus: tuple[str, ...]  # the GPUs torch can use: none where CUDA is not usable
    driver: str | None  # the loaded NVIDIA kernel driver's version; None where none is loaded

    @property
    def usable(self) -> bool:
        return bool(self.gpus)

    def describe(self) -> str:
        build = f"torch {self.torch} ({f'CUDA {self.built_for} build' if self.built_for else 'CPU build'})"
        if self.usable:
            names = ", ".join(sorted(set(self.gpus)))
            return f"{build}: CUDA usable, {len(self.gpus)} GPU(s): {names} (NVIDIA driver {self.driver or 'unknown'})"
        return f"{build}: CUDA not usable: {self.why_not()}"

    def why_not(self) -> str:
        if self.built_for is None:
            return "this torch has no CUDA (on a GPU node, install with TORCH=cuda bash install.sh)"
        major = int(self.built_for.split(".")[0])
        needed = f"CUDA {self.built_for} needs NVIDIA driver {MIN_DRIVER[major]} or newer" if major in MIN_DRIVER else ""
        if self.driver is None:
            return "no NVIDIA driver is loaded (no GPU here)" + (f"; {needed}" if needed else "")
        if major in MIN_DRIVER and int(self.driver.split(".")[0]) < MIN_DRIVER[major]:
            return f"NVIDIA driver {self.driver} is too old: {needed}"
        return (f"NVIDIA driver {self.driver} is loaded but torch sees no GPU (the job's GPU request, "
                f"CUDA_VISIBLE_DEVICES={os.environ.get('CUDA_VISIBLE_DEVICES', '(unset)')})")


def driver_version(text: str) -> str | None:
    """The version in /proc/driver/nvidia/version's text, of the proprietary or the open module."""
    found = re.search(r"Kernel Module(?: for \w+)?\s+(\d+\.\d+(?:\.\d+)?)", text)
    return found.group(1) if found else None


def torch_cuda() -> TorchCuda:
    """This machine's facts. torch warns instead of answering when the driver is too old: that
    warning is the reason `describe` already gives, so it is not printed again."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        available = torch.cuda.is_available()
    gpus = tuple(torch.cuda.get_device_name(index) for index in range(torch.cuda.device_count())) if available else ()
    try:
        driver = driver_version(DRIVER_VERSION_FILE.read_text())
    except OSError:
        driver = None
    return TorchCuda(torch=torch.__version__, built_for=torch.version.cuda, gpus=gpus, driver=driver)


def resolve_device(device: str, cuda: TorchCuda | None = None) -> str:
    """The device a `device` setting trains on with `cuda` (by default, this machine's facts):
    `auto` is CUDA where usable, else the CPU; `cuda` where CUDA is not usable is refused with
    the reason."""
    if cuda is None:
        cuda = torch_cuda()
    if device == "auto":
        device = "cuda" if cuda.usable else "cpu"
    if device == "cuda":
        if not cuda.usable:
            raise UserError(f"device 'cuda' was asked for but {cuda.describe()}; allowed here: auto, cpu")
        # Deterministic cuBLAS (torch.use_deterministic_algorithms) needs a fixed workspace.
        os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    return device


# The CPU flags of bfloat16 units: without either, torch emulates bf16 matrix products.
BF16_CPU_FLAGS = ("avx512_bf16", "amx_bf16")
CPUINFO = Path("/proc/cpuinfo")


def cpu_bf16_flags(cpuinfo: str | None = None) -> list[str]:
    """The bfloat16 flags (BF16_CPU_FLAGS) that /proc/cpuinfo's text lists; none where it cannot be read."""
    if cpuinfo is None:
        try:
            cpuinfo = CPUINFO.read_text()
        except OSError:
            cpuinfo = ""
    flags = set(cpuinfo.split())
    return [flag for flag in BF16_CPU_FLAGS if flag in flags]


def describe_bf16(flags: list[str]) -> str:
    """One line: whether `precision: bf16` runs on bfloat16 units here or is emulated."""
    if flags:
        return f"CPU bfloat16 units: yes ({', '.join(flags)}): precision bf16 runs on them"
    return (f"CPU bfloat16 units: no ({' or '.join(BF16_CPU_FLAGS)} not in /proc/cpuinfo): precision bf16 is "
            "emulated here and far slower than fp32 (docs/CLUSTER.md)")
