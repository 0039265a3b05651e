"""The pipeline through Snakemake's SLURM executor: the sbatch calls it makes (stand-in
SLURM commands that record them), and whole runs on a real one-node SLURM cluster.

tests/slurm/cluster.sh installs Debian's slurm packages (as root), starts munged,
slurmctld and slurmd without systemd, with two partitions on the node (main and gpu), and
stops them again at the end.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from pipeline_helpers import REPO, SNAKEMAKE, tiny_override, workdir

CLUSTER = REPO / "tests" / "slurm" / "cluster.sh"

pytestmark = pytest.mark.slow
needs_root = pytest.mark.skipif(os.geteuid() != 0 or shutil.which("apt-get") is None, reason="needs root on Debian")


@pytest.fixture(scope="module")
def cluster():
    started = subprocess.run(["bash", str(CLUSTER), "start"], capture_output=True, text=True, timeout=300)
    assert started.returncode == 0, started.stdout + started.stderr
    yield
    subprocess.run(["bash", str(CLUSTER), "stop"], capture_output=True, text=True, timeout=120)


def through_slurm(cwd: Path, configfile: str, timeout: int, env: dict | None = None,
                  profile: str = "profiles/slurm") -> subprocess.CompletedProcess:
    """The profile's own command, with no --cores of the test's: the profile sets each job's CPUs."""
    return subprocess.run([*SNAKEMAKE, "--profile", profile, "--configfile", configfile], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout, env=env)


def documented_gpu_route(cwd: Path) -> str:
    """A copy of the SLURM profile with the GPU partition set as its comment (4.) says, the
    block taken from that comment itself."""
    profile_text = (cwd / "profiles" / "slurm" / "config.yaml").read_text()
    lines = profile_text.splitlines()
    start = lines.index("#         set-resources:")
    block = []
    for line in lines[start:]:
        if not line.startswith("#         "):
            break
        block.append(line.removeprefix("#         "))
    profile = yaml.safe_load(profile_text)
    for rule, resources in yaml.safe_load("\n".join(block))["set-resources"].items():
        profile["set-resources"][rule] = {**profile["set-resources"].get(rule, {}), **resources}
    (cwd / "profiles" / "slurm-gpu").mkdir()
    (cwd / "profiles" / "slurm-gpu" / "config.yaml").write_text(yaml.safe_dump(profile))
    return "profiles/slurm-gpu"


def recording(bin_dir: Path, sbatch_body: str) -> dict:
    """An environment whose `sbatch` appends its arguments to bin_dir/sbatch.calls, then runs
    sbatch_body; `sacct` fails as it does without slurmdbd (the plugin asks it for an account)."""
    bin_dir.mkdir(parents=True, exist_ok=True)
    (bin_dir / "sbatch").write_text(f'#!/bin/sh\nprintf \'%s\\n\' "$*" >> "{bin_dir}/sbatch.calls"\n{sbatch_body}\n')
    (bin_dir / "sacct").write_text("#!/bin/sh\necho 'sacct: error: no accounting storage' >&2\nexit 1\n")
    for name in ("sbatch", "sacct"):
        (bin_dir / name).chmod(0o755)
    return {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}"}


def requests(call: str) -> dict[str, str]:
    """What one recorded sbatch call asks for (its options before the wrapped command)."""
    options = call.split(" --wrap=")[0]
    found = {name: re.search(pattern, options) for name, pattern in (
        ("partition", r" -p (\S+)"), ("minutes", r" -t (\d+)"), ("mem_mb", r" --mem (\d+)"),
        ("cpus", r" --cpus-per-task=(\d+)"), ("rule", r" --comment (\S+)"))}
    return {name: match[1] if match else None for name, match in found.items()}


def cell_jobs(calls: list[str]) -> list[dict[str, str]]:
    return [found for found in map(requests, calls) if found["rule"] == "rule_cell_collect_run_evaluate_train"]


def sized_tiny(config):
    """The tiny preset with three test seeds and a training that needs more memory than an evaluation."""
    config["test_seeds"] = [1001, 1002, 1003]
    config["resources"] = {"train_mem_mb": 1200, "train_runtime": 7, "evaluate_mem_mb": 700, "evaluate_runtime": 3}


# A cell's job: the training, then the three evaluations one after another, then collect_run
# (5 minutes), in the memory of the largest, on the one CPU they each use (threads: 1).
SIZED_CELL_JOB = {"minutes": str(7 + 3 * 3 + 5), "mem_mb": "1200", "cpus": "1"}


def test_a_cells_slurm_job_asks_for_its_peak_with_its_parts_in_sequence(tmp_path):
    cwd = workdir(tmp_path / "sized")
    env = recording(tmp_path / "bin", "echo 'sbatch: error: a stand-in, nothing submitted' >&2; exit 1")
    result = through_slurm(cwd, tiny_override(cwd, "sized", sized_tiny), timeout=300, env=env)
    calls = (tmp_path / "bin" / "sbatch.calls").read_text().splitlines()
    jobs = cell_jobs(calls)
    # Three cells, each submitted twice (retries: 1), then the run gives up.
    assert result.returncode != 0 and len(jobs) == 6, (result.stdout + result.stderr)[-3000:]
    assert all(job == {**SIZED_CELL_JOB, "partition": "main", "rule": job["rule"]} for job in jobs), jobs


def test_the_documented_gpu_partition_takes_a_cells_whole_job(tmp_path):
    cwd = workdir(tmp_path / "gpu")
    env = recording(tmp_path / "bin", "echo 'sbatch: error: a stand-in, nothing submitted' >&2; exit 1")
    result = through_slurm(cwd, tiny_override(cwd, "sized", sized_tiny), timeout=300, env=env,
                           profile=documented_gpu_route(cwd))
    output = result.stdout + result.stderr
    assert "Error grouping resources" not in output, output[-3000:]
    jobs = cell_jobs((tmp_path / "bin" / "sbatch.calls").read_text().splitlines())
    assert len(jobs) == 6 and all(job == {**SIZED_CELL_JOB, "partition": "gpu", "rule": job["rule"]} for job in jobs), jobs


@pytest.mark.parametrize("cores, fragment", [
    (None, "a cell's job asks for the CPUs of all its evaluations"), (4, "a cell's job asks for up to 4 CPUs"),
    (1, None)])
def test_a_cores_value_that_is_not_threads_is_named_before_submitting(tmp_path, cores, fragment):
    cwd = workdir(tmp_path / "cores")
    profile = cwd / "profiles" / "slurm" / "config.yaml"
    text = profile.read_text()
    profile.write_text(re.sub(r"(?m)^cores: 1 .*$", "" if cores is None else f"cores: {cores}", text))
    env = recording(tmp_path / "bin", "exit 1")
    result = through_slurm(cwd, "config/tiny.yaml", timeout=300, env=env)
    lines = [line for line in result.stderr.splitlines() if line.startswith("bonus-her: --cores")]
    if fragment is None:
        assert not lines, lines
    else:
        assert len(lines) == 1 and fragment in lines[0] and "pass --cores 1" in lines[0], result.stderr[-3000:]


LATER_JOBS = [("check_runs", "10", "1000"), ("episode_example", "10", "1000"), ("analysis", "10", "1000"),
              ("aggregate", "30", "2000"), ("figures", "30", "2000"), ("paper", "30", "2000"), ("tables", "5", "500")]


@pytest.mark.slurm
@needs_root
def test_tiny_preset_on_slurm_matches_the_local_run(cluster, tiny_run, tmp_path):
    # The documented GPU route on the cluster's second partition (the node has no GPU, so
    # the config keeps device: cpu): a cell's whole job runs there, the later rules on main.
    cwd = workdir(tmp_path / "slurm")
    env = recording(tmp_path / "bin", f'exec {shutil.which("sbatch")} "$@"')
    result = through_slurm(cwd, "config/tiny.yaml", timeout=900, env=env, profile=documented_gpu_route(cwd))
    assert result.returncode == 0, (result.stdout + result.stderr)[-4000:]
    # Every job went through sbatch: the plugin reports the SLURM job id of each submission.
    # One submission per (cell, training seed) for its train, evaluate and collect_run jobs
    # (group `cell`), and one per later rule: 3 + 7, where ungrouped there were 3 + 6 + 3 + 7.
    submitted = re.findall(r"has been submitted with SLURM jobid (\d+)", result.stdout + result.stderr)
    assert len(set(submitted)) == 10, submitted
    calls = [requests(call) for call in (tmp_path / "bin" / "sbatch.calls").read_text().splitlines()]
    # tiny: training 5 min, two evaluations of 5, collect_run 5; 1000 MB each; one CPU. The
    # later rules as docs/CLUSTER.md's table says, on the default partition.
    asked = sorted((call["rule"], call["partition"], call["minutes"], call["mem_mb"], call["cpus"]) for call in calls)
    assert asked == sorted([*[("rule_cell_collect_run_evaluate_train", "gpu", "20", "1000", "1")] * 3,
                            *[(f"rule_{rule}", "main", minutes, mem_mb, "1") for rule, minutes, mem_mb in LATER_JOBS]])
    for name in ("table.csv", "table.tex"):
        local = (tiny_run / "results" / "tiny" / name).read_bytes()
        remote = (cwd / "results" / "tiny" / name).read_bytes()
        assert local == remote, f"{name} differs between the SLURM and the local run"
    assert (cwd / "results" / "tiny" / "paper.pdf").exists()


@pytest.mark.slurm
@needs_root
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
