"""The pipeline through Snakemake's SLURM executor on a real one-node SLURM cluster.

tests/slurm/cluster.sh installs Debian's slurm packages (as root), starts munged,
slurmctld and slurmd without systemd, and stops them again at the end.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest
from pipeline_helpers import REPO, snakemake, tiny_override, workdir

CLUSTER = REPO / "tests" / "slurm" / "cluster.sh"

pytestmark = [
    pytest.mark.slow,
    pytest.mark.slurm,
    pytest.mark.skipif(os.geteuid() != 0 or shutil.which("apt-get") is None, reason="needs root on Debian"),
]


@pytest.fixture(scope="module")
def cluster():
    started = subprocess.run(["bash", str(CLUSTER), "start"], capture_output=True, text=True, timeout=300)
    assert started.returncode == 0, started.stdout + started.stderr
    yield
    subprocess.run(["bash", str(CLUSTER), "stop"], capture_output=True, text=True, timeout=120)


def through_slurm(cwd: Path, configfile: str, timeout: int) -> subprocess.CompletedProcess:
    return snakemake(cwd, "--profile", "profiles/slurm", "--configfile", configfile, timeout=timeout)


def test_tiny_preset_on_slurm_matches_the_local_run(cluster, tiny_run, tmp_path):
    cwd = workdir(tmp_path / "slurm")
    result = through_slurm(cwd, "config/tiny.yaml", timeout=900)
    assert result.returncode == 0, (result.stdout + result.stderr)[-4000:]
    # Every job went through sbatch: the plugin reports the SLURM job id of each submission.
    # One submission per (cell, training seed) for its train, evaluate and collect_run jobs
    # (group `cell`), and one per later rule: 3 + 7, where ungrouped there were 3 + 6 + 3 + 7.
    submitted = re.findall(r"has been submitted with SLURM jobid (\d+)", result.stdout + result.stderr)
    assert len(set(submitted)) == 10, submitted
    for name in ("table.csv", "table.tex"):
        local = (tiny_run / "results" / "tiny" / name).read_bytes()
        remote = (cwd / "results" / "tiny" / name).read_bytes()
        assert local == remote, f"{name} differs between the SLURM and the local run"
    assert (cwd / "results" / "tiny" / "paper.pdf").exists()


def test_a_failing_slurm_job_is_reported_not_waited_on(cluster, tmp_path):
    cwd = workdir(tmp_path / "failing")
    # A bad config is refused before anything is submitted, so the failure is injected into
    # the job itself: this copy's train script exits non-zero on the compute node.
    (cwd / "workflow" / "scripts" / "train.py").write_text('raise SystemExit("injected failure of the train job")\n')

    def reference_only(config):
        config["series"] = [{"bonus": 0, "stage": "REF", "probabilities": [100]}]

    start = time.monotonic()
    result = through_slurm(cwd, tiny_override(cwd, "broken", reference_only), timeout=400)
    elapsed = time.monotonic() - start
    output = result.stdout + result.stderr
    assert result.returncode != 0
    assert re.search(r"Error in (rule train|group cell)", output), output[-4000:]
    assert elapsed < 300, f"failure took {elapsed:.0f} s to be reported"
