"""Where a result came from: the code, the machine and the execution settings.

Bit-identical reruns are promised for the same code, machine and thread count, so every
train.json and evaluation JSON records them. None of it enters the deterministic outputs
(tables, figures), which must not change from one machine or checkout to the next.
"""

from __future__ import annotations

import platform
import socket
import subprocess
from pathlib import Path

import torch

from bonus_her import versions
from bonus_her.agent.device import torch_cuda

_PACKAGE_DIR = Path(__file__).resolve().parent


def _git(*args: str) -> str | None:
    try:
        result = subprocess.run(["git", *args], cwd=_PACKAGE_DIR, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return result.stdout.strip() if result.returncode == 0 else None


def code_version() -> dict[str, object]:
    """The git commit of the checkout the package runs from and whether its tree differs from
    that commit, now; outside a checkout (an installed package), the package version alone.

    Asked anew each call: a training takes its code version when it starts (and when it
    resumes), not when it writes its outputs hours later, after the checkout may have moved."""
    commit = _git("rev-parse", "HEAD")
    if commit is None:
        return {"git_commit": None, "git_dirty": None, "package": versions()["bonus-her"]}
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"git_commit": commit, "git_dirty": bool(status), "package": versions()["bonus-her"]}


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def device_name(device: str) -> str:
    if device.startswith("cuda") and torch.cuda.is_available():
        return torch.cuda.get_device_name(torch.device(device))
    return cpu_model()


def provenance(device: str = "cpu", code: dict[str, object] | None = None) -> dict[str, object]:
    """The record stored with every result under the key "provenance"; `code` is the code
    version the result was computed with (by default, the checkout's now)."""
    return {
        **(code_version() if code is None else code),
        "hostname": socket.gethostname(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu_model(),
        "torch_threads": torch.get_num_threads(),
        "device": device,
        "device_name": device_name(device),
        # Whether CUDA was usable, and why not: what a training with `device: auto` fell back on.
        "cuda": torch_cuda().describe(),
        "versions": versions(),
    }
