"""Which device a training gets, and the one line that says whether CUDA is usable and why not."""

import os

import pytest
import torch

from bonus_her.agent import device as module
from bonus_her.agent.device import TorchCuda, driver_version, resolve_device, torch_cuda
from bonus_her.common.errors import UserError

CPU_BUILD = TorchCuda(torch="2.13.0+cpu", built_for=None, gpus=(), driver=None)
NO_DRIVER = TorchCuda(torch="2.13.0+cu130", built_for="13.0", gpus=(), driver=None)
OLD_DRIVER = TorchCuda(torch="2.13.0+cu130", built_for="13.0", gpus=(), driver="550.54.15")
NO_GPU_SEEN = TorchCuda(torch="2.13.0+cu130", built_for="13.0", gpus=(), driver="580.65.06")
ONE_GPU = TorchCuda(torch="2.13.0+cu130", built_for="13.0", gpus=("NVIDIA H100 80GB HBM3",), driver="580.65.06")


@pytest.mark.parametrize(("cuda", "line"), [
    (CPU_BUILD, "torch 2.13.0+cpu (CPU build): CUDA not usable: this torch has no CUDA "
                "(on a GPU node, install with TORCH=cuda bash install.sh)"),
    (NO_DRIVER, "torch 2.13.0+cu130 (CUDA 13.0 build): CUDA not usable: no NVIDIA driver is loaded (no GPU here); "
                "CUDA 13.0 needs NVIDIA driver 580 or newer"),
    (OLD_DRIVER, "torch 2.13.0+cu130 (CUDA 13.0 build): CUDA not usable: NVIDIA driver 550.54.15 is too old: "
                 "CUDA 13.0 needs NVIDIA driver 580 or newer"),
    (TorchCuda(torch="2.9.0+cu126", built_for="12.6", gpus=(), driver=None),
     "torch 2.9.0+cu126 (CUDA 12.6 build): CUDA not usable: no NVIDIA driver is loaded (no GPU here)"),
    (ONE_GPU, "torch 2.13.0+cu130 (CUDA 13.0 build): CUDA usable, 1 GPU(s): NVIDIA H100 80GB HBM3 "
              "(NVIDIA driver 580.65.06)"),
    (TorchCuda(torch="2.13.0+cu130", built_for="13.0", gpus=("NVIDIA A100", "NVIDIA A100"), driver=None),
     "torch 2.13.0+cu130 (CUDA 13.0 build): CUDA usable, 2 GPU(s): NVIDIA A100 (NVIDIA driver unknown)"),
])
def test_the_line_says_whether_cuda_is_usable_and_why_not(cuda, line):
    assert cuda.describe() == line
    assert "\n" not in line


def test_a_driver_that_is_new_enough_but_shows_no_gpu_points_at_the_request(monkeypatch):
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "")
    assert NO_GPU_SEEN.why_not() == ("NVIDIA driver 580.65.06 is loaded but torch sees no GPU (the job's GPU request, "
                                     "CUDA_VISIBLE_DEVICES=)")
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES")
    assert NO_GPU_SEEN.why_not().endswith("CUDA_VISIBLE_DEVICES=(unset))")


@pytest.mark.parametrize(("text", "version"), [
    ("NVRM version: NVIDIA UNIX x86_64 Kernel Module  535.104.05  Sat Aug 19 01:15:15 UTC 2023\n"
     "GCC version:  gcc version 12.2.0 (Debian 12.2.0-14)\n", "535.104.05"),
    ("NVRM version: NVIDIA UNIX Open Kernel Module for x86_64  580.65.06  Release Build  "
     "(dvs-builder@U16-I3-B03-4-3)  Sun Jul 27 06:54:38 UTC 2025\n", "580.65.06"),
    ("NVRM version: NVIDIA UNIX x86_64 Kernel Module  580.82\n", "580.82"),
    ("", None),
    ("something else entirely 580.65.06\n", None),
])
def test_the_driver_version_is_read_from_the_kernel_modules_line(text, version):
    assert driver_version(text) == version


@pytest.mark.parametrize(("cuda", "asked", "expected"), [
    (ONE_GPU, "auto", "cuda"), (ONE_GPU, "cuda", "cuda"), (ONE_GPU, "cpu", "cpu"),
    (CPU_BUILD, "auto", "cpu"), (CPU_BUILD, "cpu", "cpu"), (NO_DRIVER, "auto", "cpu"), (OLD_DRIVER, "cpu", "cpu"),
])
def test_the_device_follows_the_setting_and_what_the_machine_has(monkeypatch, cuda, asked, expected):
    monkeypatch.delenv("CUBLAS_WORKSPACE_CONFIG", raising=False)
    assert resolve_device(asked, cuda) == expected
    # A deterministic cuBLAS needs its workspace fixed before CUDA starts.
    assert (os.environ.get("CUBLAS_WORKSPACE_CONFIG") == ":4096:8") == (expected == "cuda")


@pytest.mark.parametrize("cuda", [CPU_BUILD, NO_DRIVER, OLD_DRIVER, NO_GPU_SEEN])
def test_cuda_where_it_is_not_usable_is_refused_with_the_reason(cuda):
    with pytest.raises(UserError) as refused:
        resolve_device("cuda", cuda)
    assert str(refused.value) == f"device 'cuda' was asked for but {cuda.describe()}; allowed here: auto, cpu"


def test_the_facts_are_this_machines(monkeypatch, tmp_path):
    facts = torch_cuda()
    assert facts.torch == torch.__version__ and facts.built_for == torch.version.cuda
    assert facts.usable == torch.cuda.is_available()
    assert resolve_device("auto") == ("cuda" if facts.usable else "cpu")  # by default, these facts
    driver_file = tmp_path / "version"
    driver_file.write_text("NVRM version: NVIDIA UNIX x86_64 Kernel Module  575.57.08  Sat May 24 07:21:18 UTC 2025\n")
    monkeypatch.setattr(module, "DRIVER_VERSION_FILE", driver_file)
    assert torch_cuda().driver == "575.57.08"
    monkeypatch.setattr(module, "DRIVER_VERSION_FILE", tmp_path / "absent")
    assert torch_cuda().driver is None


@pytest.mark.parametrize(("cpuinfo", "flags"), [
    ("processor\t: 0\nflags\t\t: fpu avx2 avx512f avx512bw\n", []),  # AVX-512 without its bf16 extension
    ("flags\t\t: fpu avx512f avx512_bf16 amx_tile\n", ["avx512_bf16"]),
    ("flags\t\t: fpu avx512_bf16 amx_bf16 amx_tile amx_int8\n", ["avx512_bf16", "amx_bf16"]),
    ("", []),
])
def test_bf16_units_are_read_from_the_cpus_flags(cpuinfo, flags):
    assert module.cpu_bf16_flags(cpuinfo) == flags


def test_the_bf16_line_says_whether_the_units_are_there(monkeypatch, tmp_path):
    assert module.describe_bf16(["avx512_bf16", "amx_bf16"]) == (
        "CPU bfloat16 units: yes (avx512_bf16, amx_bf16): precision bf16 runs on them")
    assert module.describe_bf16([]) == (
        "CPU bfloat16 units: no (avx512_bf16 or amx_bf16 not in /proc/cpuinfo): precision bf16 is emulated here "
        "and far slower than fp32 (docs/CLUSTER.md)")
    monkeypatch.setattr(module, "CPUINFO", tmp_path / "missing")
    assert module.cpu_bf16_flags() == []
