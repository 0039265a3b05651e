"""The Snakemake pipeline end to end on the tiny preset (real physics), and its caching rules."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pipeline_helpers import (
    DETERMINISTIC_OUTPUTS,
    REPO,
    SNAKEMAKE,
    planned_jobs,
    snakemake,
    tiny_override,
    workdir,
)

import bonus_her.figures
from bonus_her.layout import EXTRA_FIGURE_NAMES, FIGURE_NAMES

pytestmark = pytest.mark.slow

def test_every_output_exists(tiny_run):
    results = tiny_run / "results" / "tiny"
    for name in DETERMINISTIC_OUTPUTS:
        assert (results / name).stat().st_size > 0, name
    assert (results / "paper.pdf").read_bytes().startswith(b"%PDF")
    table = (results / "table.csv").read_text().splitlines()
    assert len(table) == 1 + 3 and table[0].startswith("id,cell,P,B,N")
    assert not list((results / "checkpoints").glob("*.ckpt"))
    for benchmark in ("train/P100_B0_REF/seed0.tsv", "evaluate/P100_B0_REF/seed0-test1001.tsv", "paper.tsv"):
        assert (results / "benchmarks" / benchmark).exists()


def test_second_call_does_nothing(tiny_run):
    assert planned_jobs(tiny_run, "config/tiny.yaml") == {}


def test_two_runs_from_scratch_are_byte_identical(tiny_run, tmp_path):
    other = workdir(tmp_path / "again")
    result = snakemake(other, "--configfile", "config/tiny.yaml")
    assert result.returncode == 0, result.stderr[-3000:]
    for name in DETERMINISTIC_OUTPUTS:
        first = (tiny_run / "results" / "tiny" / name).read_bytes()
        second = (other / "results" / "tiny" / name).read_bytes()
        assert first == second, f"{name} differs between two runs"


DOWNSTREAM = {"aggregate": 1, "analysis": 1, "figures": 1, "tables": 1, "paper": 1, "all": 1}


def test_adding_a_cell_runs_only_that_cell(tiny_run):
    def add_p0(config):
        config["series"][0]["probabilities"].append(0)

    assert planned_jobs(tiny_run, tiny_override(tiny_run, "add", add_p0)) == {"train": 1, "evaluate": 2, **DOWNSTREAM}


def test_removing_a_cell_reruns_only_the_aggregate_and_after(tiny_run):
    def drop_plus_one(config):
        del config["series"][2]

    assert planned_jobs(tiny_run, tiny_override(tiny_run, "remove", drop_plus_one)) == DOWNSTREAM


def test_changing_a_training_setting_retrains_every_cell(tiny_run):
    def polyak(config):
        config["training"]["polyak"] = 0.9

    jobs = planned_jobs(tiny_run, tiny_override(tiny_run, "polyak", polyak))
    assert jobs == {"train": 3, "evaluate": 6, "episode_example": 1, **DOWNSTREAM}


def test_changing_the_test_budget_re_evaluates_without_retraining(tiny_run):
    def more_test_episodes(config):
        config["test_episodes"] = 5

    assert planned_jobs(tiny_run, tiny_override(tiny_run, "tests", more_test_episodes)) == {"evaluate": 6, **DOWNSTREAM}

    def one_more_test_seed(config):
        config["test_seeds"].append(1003)

    assert planned_jobs(tiny_run, tiny_override(tiny_run, "seeds", one_more_test_seed)) == {"evaluate": 3, **DOWNSTREAM}


def test_editing_plot_code_redraws_figures_only(tiny_run):
    """Snakemake compares input checksums, so the edit must change the file's content."""
    code = Path(bonus_her.figures.__file__)
    original, stat = code.read_bytes(), code.stat()
    try:
        code.write_bytes(original + b"\n# an edit of the plotting code\n")
        assert planned_jobs(tiny_run, "config/tiny.yaml") == {"figures": 1, "paper": 1, "all": 1}
    finally:
        code.write_bytes(original)
        os.utime(code, ns=(stat.st_atime_ns, stat.st_mtime_ns))


def test_interrupted_training_resumes_from_its_checkpoint(tmp_path):
    cwd = workdir(tmp_path / "resume")

    def long_training(config):
        config["series"] = [{"bonus": 0, "stage": "REF", "probabilities": [100]}]
        config["training"].update(episodes=80, n_cycles=1, n_batches=20)

    configfile = tiny_override(cwd, "long", long_training)
    target = "results/tiny/cells/P100_B0_REF/seed0/model.safetensors"
    process = subprocess.Popen(
        [*SNAKEMAKE, "--cores", "1", target, "--configfile", configfile], cwd=cwd,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
        # A shell that runs commands in the background hands them SIGINT ignored; restore the
        # default so that snakemake and its job react to Ctrl-C as in a terminal.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    checkpoints = cwd / "results" / "tiny" / "checkpoints"
    deadline = time.monotonic() + 120
    while not list(checkpoints.glob("*.ckpt")) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert process.poll() is None, "training ended before it could be interrupted"
    os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C sends: to snakemake and its running job
    process.wait(timeout=60)
    assert not (cwd / target).exists()
    assert list(checkpoints.glob("*.ckpt")), "the checkpoint must survive the interruption"
    status = subprocess.run(
        [sys.executable, "-m", "bonus_her.cli", "status", "--root", str(cwd), "--configfile", configfile],
        capture_output=True, text=True, timeout=60,
    )
    assert "in progress  (epoch" in status.stdout, status.stdout + status.stderr
    result = snakemake(cwd, target, "--configfile", configfile)
    assert result.returncode == 0, result.stderr[-3000:]
    log = (cwd / "results/tiny/logs/train/P100_B0_REF/seed0.log").read_text()
    assert "resuming 100:0:REF seed 0" in log
    assert not list(checkpoints.glob("*.ckpt"))


def test_status_reports_finished_cells(tiny_run):
    result = subprocess.run(
        [sys.executable, "-m", "bonus_her.cli", "status", "--root", str(tiny_run), "--configfile", "config/tiny.yaml"],
        cwd=tiny_run, capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert "3 finished, 0 trained, 0 in progress, 0 pending of 3 trainings" in result.stdout
    assert "time left: 0.00 core-hours" in result.stdout


def test_html_report_holds_every_figure_and_table(tiny_run):
    result = snakemake(tiny_run, "--configfile", "config/tiny.yaml", "--report", "report.html")
    assert result.returncode == 0, result.stderr[-3000:]
    html = (tiny_run / "report.html").read_text(errors="replace")
    for name in (*FIGURE_NAMES, *EXTRA_FIGURE_NAMES, "table.csv", "claims.csv", "comparison.csv", "paper.pdf"):
        assert name in html, name


def test_workflow_is_lint_and_format_clean():
    lint = subprocess.run([*SNAKEMAKE, "--lint", "--configfile", "config/tiny.yaml"], cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert lint.returncode == 0 and "Lints for" not in lint.stdout + lint.stderr, lint.stdout + lint.stderr
    assert "your workflow is in a good condition" in lint.stdout + lint.stderr
    formatted = subprocess.run([sys.executable, "-m", "snakefmt", "--check", "Snakefile", "workflow"], cwd=REPO,
                               capture_output=True, text=True, timeout=120)
    assert formatted.returncode == 0, formatted.stderr
