"""Shared helpers of the pipeline tests: a copy of the workflow in a temp dir, and snakemake calls."""

from __future__ import annotations

import contextlib
import re
import shutil
import subprocess
import sys
from pathlib import Path

import yaml

from bonus_her.report.figure_specs import figures_of

REPO = Path(__file__).resolve().parents[1]
SNAKEMAKE = [sys.executable, "-m", "snakemake"]
WORKFLOW_FILES = ("Snakefile", "config.yaml", "config", "workflow", "paper", "envs", "profiles")
DETERMINISTIC_OUTPUTS = (
    "table.csv", "seeds.csv", "curves.csv", "evaluations.csv", "stage_rewards.csv", "episode_example.csv",
    "table.tex", "experiments.tex", "run.tex", "findings.tex", "paper.pdf",
    *(f"{name}.{ext}" for name in ("comparison", "claims", "reward_check") for ext in ("csv", "tex")),
    *(f"figures/{spec.name}" for spec in figures_of({})),
)


def workdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    for name in WORKFLOW_FILES:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, path / name)
        else:
            shutil.copy(source, path / name)
    return path


def snakemake(cwd: Path, *args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*SNAKEMAKE, "--cores", "2", *args], cwd=cwd, capture_output=True, text=True, timeout=timeout
    )


def planned_jobs(cwd: Path, *configfiles: str, config: tuple[str, ...] | list[str] = ()) -> dict[str, int]:
    """Rule -> job count of what `snakemake -n` would run now (`config`: --config KEY=VALUE entries)."""
    args = ["-n", "--quiet", "rules"]
    for configfile in configfiles:
        args += ["--configfile", configfile]
    if config:
        args += ["--config", *config]
    result = snakemake(cwd, *args)
    assert result.returncode == 0, result.stderr
    counts = dict(re.findall(r"^(\w+)\s+(\d+)$", result.stdout + result.stderr, re.MULTILINE))
    counts.pop("total", None)
    return {rule: int(count) for rule, count in counts.items()}


def tiny_override(cwd: Path, name: str, change) -> str:
    """A config file: the tiny preset with `change` applied to it."""
    config = yaml.safe_load((cwd / "config" / "tiny.yaml").read_text())
    change(config)
    path = cwd / f"{name}.yaml"
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return str(path)


def job_process(cwd: Path, script: str, started: subprocess.Popen, timeout: float = 300) -> int:
    """The process id of the job running workflow/scripts/`script` for the snakemake call
    `started` in `cwd` (Snakemake runs a copy of the script as a child process), once it runs."""
    import os
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and started.poll() is None:
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                arguments = (entry / "cmdline").read_bytes().split(b"\0")
                in_cwd = os.readlink(entry / "cwd") == str(cwd)
            except OSError:  # the process ended while it was looked at
                continue
            if in_cwd and any(argument.endswith(f".{script}".encode()) for argument in arguments):
                return int(entry.name)
        time.sleep(0.01)
    raise AssertionError(f"no {script} job started in {cwd} (snakemake exited {started.returncode})")


@contextlib.contextmanager
def read_only(path: Path):
    """`path` (an existing folder, its files kept) bind-mounted read-only over itself, as a
    read-only mount or share would give it; skips where a mount is not allowed."""
    import pytest

    done = subprocess.run(["mount", "--bind", str(path), str(path)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot bind-mount here: {done.stderr.decode().strip()}")
    try:
        remount = subprocess.run(["mount", "-o", "remount,bind,ro", str(path)], capture_output=True)
        if remount.returncode != 0:
            pytest.skip(f"cannot remount read-only here: {remount.stderr.decode().strip()}")
        yield path
    finally:
        subprocess.run(["umount", str(path)], check=True)
