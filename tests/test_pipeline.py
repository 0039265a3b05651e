"""The Snakemake pipeline end to end on the tiny preset (real physics), and its caching rules."""

from __future__ import annotations

import importlib
import json
import os
import re
import shutil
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
    job_process,
    planned_jobs,
    read_only,
    snakemake,
    tiny_override,
    workdir,
)

from bonus_her.report.figure_specs import figures_of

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


AFTER_CHECK = {"aggregate": 1, "analysis": 1, "figures": 1, "tables": 1, "paper": 1, "all": 1}
DOWNSTREAM = {"check_runs": 1, **AFTER_CHECK}


def test_adding_a_cell_runs_only_that_cell(tiny_run):
    def add_p0(config):
        config["series"][0]["probabilities"].append(0)

    assert planned_jobs(tiny_run, tiny_override(tiny_run, "add", add_p0)) == {
        "train": 1, "evaluate": 2, "collect_run": 1, **DOWNSTREAM}


def test_removing_a_cell_reruns_only_the_aggregate_and_after(tiny_run):
    def drop_plus_one(config):
        del config["series"][2]

    assert planned_jobs(tiny_run, tiny_override(tiny_run, "remove", drop_plus_one)) == DOWNSTREAM


def test_changing_a_training_setting_stops_then_retrains_every_cell_when_told(tiny_run):
    def polyak(config):
        config["training"]["polyak"] = 0.9

    refused = snakemake(tiny_run, "-n", "--configfile", tiny_override(tiny_run, "polyak", polyak))
    assert refused.returncode != 0
    assert ("bonus-her: results/tiny holds 3 finished trainings with other settings (polyak 0.95 -> 0.9); to keep "
            "them, give this config another run: name; to replace them, add --config replace_finished=true --forcerun "
            "results/tiny/cells/P0_B1_B/seed0/model.safetensors results/tiny/cells/P100_B0_REF/seed0/model.safetensors "
            "results/tiny/cells/P50_B-1_B/seed0/model.safetensors\n" in refused.stderr)

    # The fix the line prints, typed as printed; and the setting itself given on the command line.
    replacing = planned_jobs(tiny_run, tiny_override(tiny_run, "polyak", polyak), config=["replace_finished=true"])
    assert replacing == {"train": 3, "evaluate": 6, "collect_run": 3, "episode_example": 1, **DOWNSTREAM}
    typed = snakemake(tiny_run, "-n", "--configfile", "config/tiny.yaml", "--config", 'training={"polyak": 0.9}')
    assert typed.returncode != 0 and "(polyak 0.95 -> 0.9)" in typed.stderr, typed.stderr[-2000:]
    assert planned_jobs(tiny_run, "config/tiny.yaml", config=['training={"polyak": 0.9}', "replace_finished=1"]) == replacing

    def renamed(config):
        polyak(config)
        config["run"] = "tiny-polyak"

    assert planned_jobs(tiny_run, tiny_override(tiny_run, "renamed", renamed))["train"] == 3


def test_a_run_of_the_tables_alone_names_only_the_tables_at_its_end(tiny_run, tmp_path):
    """`snakemake results/<run>/table.csv` ended with "finished: results/<run>/paper.pdf"."""
    copy = tmp_path / "copy"
    shutil.copytree(tiny_run, copy, symlinks=True)
    table = "results/tiny/table.csv"
    result = snakemake(copy, table, "--forcerun", table, "--configfile", "config/tiny.yaml")
    assert result.returncode == 0, result.stderr[-2000:]
    (line,) = [line for line in result.stderr.splitlines() if line.startswith("bonus-her: finished")]
    assert line == ("bonus-her: finished: the tables under results/tiny; its figures and paper.pdf are not built yet "
                    "(the snakemake command without targets builds them)")


def test_a_target_outside_the_study_is_refused_in_one_line_and_the_readmes_forms_run(tiny_run):
    typo = "results/tiny/cells/P50_B5_NG/seed0/model.safetensors"
    refused = snakemake(tiny_run, "-n", typo, "--configfile", "config/tiny.yaml")
    assert refused.returncode != 0 and "Traceback" not in refused.stderr
    assert refused.stderr.splitlines()[-1] == (
        f"bonus-her: target {typo} is outside the study: cell P50_B5_NG is not in run tiny's study; its cells: "
        "P50_B-1_B, P100_B0_REF, P0_B1_B")
    assert "rule train" not in refused.stdout + refused.stderr
    # A path the command line does not name as a cell's still matches no rule outside the study.
    log = snakemake(tiny_run, "-n", "results/tiny/logs/train/P50_B5_NG/seed0.log", "--configfile", "config/tiny.yaml")
    assert log.returncode != 0 and "rule train" not in log.stdout + log.stderr
    cell = "results/tiny/cells/P50_B-1_B/seed0/model.safetensors"
    for form in ((cell, "--configfile", "config/tiny.yaml"), ("--configfile", "config/tiny.yaml", "--", cell)):
        result = snakemake(tiny_run, "-n", *form)
        assert result.returncode == 0 and "Nothing to be done" in result.stdout + result.stderr, result.stderr[-2000:]


def test_changing_the_test_budget_re_evaluates_without_retraining(tiny_run):
    def more_test_episodes(config):
        config["test_episodes"] = 5

    assert planned_jobs(tiny_run, tiny_override(tiny_run, "tests", more_test_episodes)) == {
        "evaluate": 6, "collect_run": 3, **DOWNSTREAM}

    def one_more_test_seed(config):
        config["test_seeds"].append(1003)

    assert planned_jobs(tiny_run, tiny_override(tiny_run, "seeds", one_more_test_seed)) == {
        "evaluate": 3, "collect_run": 3, **DOWNSTREAM}


AFTER_ANALYSIS = {"analysis": 1, "figures": 1, "paper": 1, "all": 1}
# The README's rerun table, row by row: editing the module reruns exactly these jobs.
CODE_EDITS = {
    "report.figures": {"figures": 1, "paper": 1, "all": 1},
    "report.figure_style": {"figures": 1, "paper": 1, "all": 1},
    "report.figure_specs": {"tables": 1, "figures": 1, "paper": 1, "all": 1},
    "analysis.aggregate": AFTER_CHECK,
    "analysis.stats": AFTER_CHECK,
    "analysis.results": {"collect_run": 3, **DOWNSTREAM},
    "analysis.expected": {"collect_run": 3, **DOWNSTREAM},
    "analysis.checker": {"collect_run": 3, **DOWNSTREAM},
    "analysis.claims": AFTER_ANALYSIS,
    "analysis.claim_tests": AFTER_ANALYSIS,
    "analysis.compare": AFTER_ANALYSIS,
    "analysis.reward_check": AFTER_CHECK,  # aggregate subtracts its stage rewards to get the bonus totals
    "report.analysis_tables": AFTER_ANALYSIS,
    "report.findings": AFTER_ANALYSIS,
    "report.latex": {**AFTER_ANALYSIS, "tables": 1},
    "report.pdf": {"tables": 1, "paper": 1, "all": 1},
    "training.example": {"episode_example": 1, "figures": 1, "paper": 1, "all": 1},
    # Retraining costs hundreds of core-hours: an edit of the trainer reruns nothing by
    # itself (README: force it with --forcerun train).
    "training.train": {},
    "agent.ddpg": {},
    "training.evaluate": {},
}


@pytest.mark.parametrize("module", sorted(CODE_EDITS))
def test_editing_a_module_reruns_what_it_changes(tiny_run, module):
    """Snakemake compares the code inputs' modification times with the outputs'."""
    code = Path(importlib.import_module(f"bonus_her.{module}").__file__)
    original, stat = code.read_bytes(), code.stat()
    try:
        code.write_bytes(original + b"\n# an edit\n")
        assert planned_jobs(tiny_run, "config/tiny.yaml") == CODE_EDITS[module]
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
    # The trainer writes the checkpoint, then the progress file status reads: wait for both, or
    # an interruption between the two (wider on a loaded machine) leaves it "pending".
    while not (list(checkpoints.glob("*.ckpt")) and list(checkpoints.glob("*.progress.json"))) \
            and time.monotonic() < deadline:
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
    assert "3 finished, 0 trained, 0 in progress, 0 pending, 0 incomplete of 3 trainings" in result.stdout
    assert "every training is finished and evaluated; the report is results/tiny/paper.pdf" in result.stdout
    assert "time left" not in result.stdout
    summary = subprocess.run(
        [sys.executable, "-m", "bonus_her.cli", "status", "--root", str(tiny_run), "--configfile", "config/tiny.yaml",
         "--summary"], cwd=tiny_run, capture_output=True, text=True, timeout=60,
    )
    assert summary.returncode == 0 and len(summary.stdout.splitlines()) == 2, summary.stdout
    assert summary.stdout.splitlines()[0] == "3 finished, 0 trained, 0 in progress, 0 pending, 0 incomplete of 3 trainings"


def test_status_reports_a_deleted_model_that_snakemake_would_not_rebuild(tiny_run, tmp_path):
    cwd = damaged_copy(tiny_run, tmp_path)
    (cwd / "results" / "tiny" / "cells" / "P50_B-1_B" / "seed0" / "model.safetensors").unlink()
    result = subprocess.run(
        [sys.executable, "-m", "bonus_her.cli", "status", "--root", str(cwd), "--configfile", "config/tiny.yaml"],
        cwd=cwd, capture_output=True, text=True, timeout=60,
    )
    assert result.returncode == 0, result.stderr
    (line,) = [line for line in result.stdout.splitlines() if "50:-1:B" in line]
    assert "incomplete" in line and "model.safetensors missing or damaged" in line
    assert line.endswith("--forcerun results/tiny/cells/P50_B-1_B/seed0/model.safetensors)")
    assert "2 finished, 0 trained, 0 in progress, 0 pending, 1 incomplete of 3 trainings" in result.stdout


def test_html_report_holds_every_figure_and_table(tiny_run):
    result = snakemake(tiny_run, "--configfile", "config/tiny.yaml", "--report", "report.html")
    assert result.returncode == 0, result.stderr[-3000:]
    html = (tiny_run / "report.html").read_text(errors="replace")
    for name in (*(spec.name for spec in figures_of({})), "table.csv", "claims.csv", "comparison.csv", "paper.pdf"):
        assert name in html, name


def test_workflow_is_lint_and_format_clean():
    lint = subprocess.run([*SNAKEMAKE, "--lint", "--configfile", "config/tiny.yaml"], cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert lint.returncode == 0 and "Lints for" not in lint.stdout + lint.stderr, lint.stdout + lint.stderr
    assert "your workflow is in a good condition" in lint.stdout + lint.stderr
    formatted = subprocess.run([sys.executable, "-m", "snakefmt", "--check", "Snakefile", "workflow"], cwd=REPO,
                               capture_output=True, text=True, timeout=120)
    assert formatted.returncode == 0, formatted.stderr


# ---- damaged and hostile files in a run's results --------------------------------------


def damaged_copy(tiny_run: Path, tmp_path: Path) -> Path:
    cwd = tmp_path / "damaged"
    shutil.copytree(tiny_run, cwd, symlinks=True)
    return cwd


def failed_job_log(cwd: Path, rule: str) -> list[str]:
    logs = sorted((cwd / "results" / "tiny" / "logs").glob(f"{rule}/**/*.log")) or \
        sorted((cwd / "results" / "tiny" / "logs").glob(f"{rule}.log"))
    return [line for log in logs for line in log.read_text().splitlines() if line.startswith("error:")]


@pytest.mark.parametrize(
    ("damaged", "rule", "fragments"),
    [
        ("cells/P100_B0_REF/seed0/train.json", "collect_run", ("train.json is not valid JSON", "--forcerun",
                                                               "cells/P100_B0_REF/seed0/model.safetensors")),
        ("cells/P100_B0_REF/seed0/curve.csv", "collect_run", ("curve.csv", "--forcerun")),
        ("cells/P0_B1_B/seed0/eval/test-seed1002.json", "collect_run",
         ("test-seed1002.json is not valid JSON", "--forcerun", "test-seed1002.json")),
        ("cells/P0_B1_B/seed0/run.json", "check_runs", ("run.json is not valid JSON", "--forcerun",
                                                        "cells/P0_B1_B/seed0/run.json")),
    ],
    ids=["train.json", "curve.csv", "evaluation", "run-record"],
)
def test_a_damaged_result_file_stops_its_own_job_and_keeps_the_tables(tiny_run, tmp_path, damaged, rule, fragments):
    cwd = damaged_copy(tiny_run, tmp_path)
    results = cwd / "results" / "tiny"
    (results / damaged).write_text("{garbage, not a result")
    before = {name: (results / name).read_bytes() for name in ("table.csv", "seeds.csv", "table.tex", "paper.pdf")}
    result = snakemake(cwd, "--configfile", "config/tiny.yaml")
    assert result.returncode != 0
    errors = failed_job_log(cwd, rule)
    assert len(errors) == 1, errors
    for fragment in fragments:
        assert fragment in errors[0], errors[0]
    assert "Traceback" not in "".join(errors)
    for name, content in before.items():
        assert (results / name).read_bytes() == content, f"{name} was lost or changed"


def test_a_cuda_config_where_cuda_is_not_usable_stops_each_training_at_its_start_in_one_line(tmp_path):
    """`training: {device: cuda}` plans on any machine (a login node has no GPU); each train job
    that lands where CUDA is not usable stops before its first episode, saying why."""
    import torch

    if torch.cuda.is_available():
        pytest.skip("CUDA is usable here")
    cwd = workdir(tmp_path / "work")
    configfile = tiny_override(cwd, "cuda", lambda config: config["training"].update(device="cuda"))
    result = snakemake(cwd, "--configfile", configfile, "--keep-going", "--until", "train")
    assert result.returncode != 0
    errors = failed_job_log(cwd, "train")
    assert len(errors) == 3 and len(set(errors)) == 1, errors  # one line in each job's log
    assert errors[0].startswith("error: device 'cuda' was asked for but torch ") and "CUDA not usable" in errors[0]
    assert "Traceback" not in result.stderr
    assert result.stderr.count("bonus-her: error: device 'cuda' was asked for") == 3  # and on the console
    assert not list((cwd / "results").rglob("model.safetensors"))


def test_a_forged_run_record_stops_check_runs_and_keeps_the_tables(tiny_run, tmp_path):
    """A run record whose numbers were changed and its checksum recomputed, as anyone can."""
    from bonus_her.analysis.results import _record_digest

    cwd = damaged_copy(tiny_run, tmp_path)
    results = cwd / "results" / "tiny"
    path = results / "cells" / "P0_B1_B" / "seed0" / "run.json"
    record = json.loads(path.read_text())
    record.pop("sha256")
    record["evaluations"][0]["successes"] = record["evaluations"][0]["episodes"] + 3
    path.write_text(json.dumps({**record, "sha256": _record_digest(record)}))
    before = {name: (results / name).read_bytes() for name in ("table.csv", "seeds.csv", "table.tex", "paper.pdf")}
    result = snakemake(cwd, "--configfile", "config/tiny.yaml")
    assert result.returncode != 0
    errors = failed_job_log(cwd, "check_runs")
    assert len(errors) == 1 and "evaluations[0].'successes'" in errors[0] and "--forcerun" in errors[0], errors
    for name, content in before.items():
        assert (results / name).read_bytes() == content, f"{name} was lost or changed"


def test_every_file_the_pipeline_writes_is_kept_until_its_job_replaces_it():
    """Snakemake deletes a job's outputs before it starts, and a rerun does not rebuild a
    missing file whose consumers are up to date: every output is flagged update() instead, so
    it stays until its job replaces it and is restored if the job fails."""
    result = subprocess.run([*SNAKEMAKE, "-n", "--forceall", "--cores", "1", "--configfile", "config/tiny.yaml"],
                            cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    outputs = [path for line in result.stdout.splitlines() if line.startswith("    output: ")
               for path in line[len("    output: "):].split(", ")]
    assert len(outputs) > 20 and "results/tiny/runs.checked.json (update)" in outputs
    assert [path for path in outputs if not path.endswith(" (update)")] == []


@pytest.mark.parametrize(("rule", "kept"), [
    ("check_runs", ("runs.checked.json", "table.csv", "seeds.csv", "paper.pdf")),
    ("aggregate", ("table.csv", "seeds.csv", "curves.csv", "provenance.csv", "table.tex", "paper.pdf")),
])
def test_a_job_killed_by_sigkill_leaves_its_last_outputs_and_a_rerun_that_passes(tiny_run, tmp_path, rule, kept):
    """A forced job killed half-way: its previous outputs are back in place (Snakemake deleted
    them before the job started, and the plain rerun said "Nothing to be done")."""
    cwd = damaged_copy(tiny_run, tmp_path)
    results = cwd / "results" / "tiny"
    before = {name: (results / name).read_bytes() for name in kept}
    started = subprocess.Popen([*SNAKEMAKE, "--cores", "2", "--configfile", "config/tiny.yaml", "--forcerun", rule],
                               cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    os.kill(job_process(cwd, f"{rule}.py", started), signal.SIGKILL)
    _, stderr = started.communicate(timeout=600)
    assert started.returncode != 0, stderr[-2000:]
    for name, content in before.items():
        assert (results / name).exists() and (results / name).read_bytes() == content, f"{name} was lost or changed"
    rerun = snakemake(cwd, "--configfile", "config/tiny.yaml")
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    assert all((results / name).exists() for name in kept)


TABLES = ("table.csv", "seeds.csv", "table.tex", "paper.pdf")


def suggested_arguments(error: str) -> list[str]:
    """The snakemake arguments that an error line says to add."""
    return error.split("rerun your snakemake command with ", 1)[1].split()


def test_another_cells_model_in_a_cell_folder_is_blamed_and_the_suggested_retraining_mends_it(tiny_run, tmp_path):
    """Its evaluations would name the cell it came from: the evaluate job blames the model,
    and the command it suggests retrains the cell (re-evaluating it would fail again)."""
    cwd = damaged_copy(tiny_run, tmp_path)
    results = cwd / "results" / "tiny"
    shutil.copy(results / "cells" / "P0_B1_B" / "seed0" / "model.safetensors",
                results / "cells" / "P100_B0_REF" / "seed0" / "model.safetensors")
    before = {name: (results / name).read_bytes() for name in TABLES}
    result = snakemake(cwd, "--configfile", "config/tiny.yaml", "--keep-going")
    assert result.returncode != 0
    errors = failed_job_log(cwd, "evaluate")
    assert len(errors) == 2, errors
    from bonus_her.study.preset import read_study

    model = "results/tiny/cells/P100_B0_REF/seed0/model.safetensors"
    settings = read_study(cwd, [cwd / "config" / "tiny.yaml"]).training.sha256()[:12]
    assert errors == 2 * [
        f"error: model file '{model}' is the model of cell 0:+1:B seed 0, settings {settings}, where cell 100:0:REF "
        f"seed 0, settings {settings} belongs (another training's model); retrain that cell: rerun your snakemake "
        f"command with --forcerun {model}"]
    for name, content in before.items():
        assert (results / name).read_bytes() == content, f"{name} was lost or changed"
    mended = snakemake(cwd, "--configfile", "config/tiny.yaml", *suggested_arguments(errors[0]))
    assert mended.returncode == 0, mended.stderr[-3000:]
    evaluation = json.loads((results / "cells" / "P100_B0_REF" / "seed0" / "eval" / "test-seed1001.json").read_text())
    assert evaluation["cell"] == "100:0:REF"
    settled = snakemake(cwd, "--configfile", "config/tiny.yaml", "-n")
    assert "Nothing to be done" in settled.stdout + settled.stderr


def test_a_record_relabelled_as_another_cell_is_blamed_and_the_suggested_rebuild_mends_it(tiny_run, tmp_path):
    """Relabelled to collide with 100:0:REF's genuine record, which check_runs reads after it:
    the relabelled file is named (it is in another cell's folder, where the genuine one was
    blamed as the second record of its cell), and rebuilding it from its folder's files mends it."""
    from bonus_her.analysis.results import _record_digest

    cwd = damaged_copy(tiny_run, tmp_path)
    results = cwd / "results" / "tiny"
    path = results / "cells" / "P50_B-1_B" / "seed0" / "run.json"
    record = json.loads(path.read_text())
    record.pop("sha256")
    record["cell"] = "100:0:REF"
    path.write_text(json.dumps({**record, "sha256": _record_digest(record)}))
    before = {name: (results / name).read_bytes() for name in TABLES}
    result = snakemake(cwd, "--configfile", "config/tiny.yaml")
    assert result.returncode != 0
    relative = "results/tiny/cells/P50_B-1_B/seed0/run.json"
    assert failed_job_log(cwd, "check_runs") == [
        f"error: {relative} has 'cell' = '100:0:REF' where '50:-1:B' belongs (the cell of its folder); rebuild it: "
        f"rerun your snakemake command with --forcerun {relative}"]
    for name, content in before.items():
        assert (results / name).read_bytes() == content, f"{name} was lost or changed"
    mended = snakemake(cwd, "--configfile", "config/tiny.yaml", *suggested_arguments(failed_job_log(cwd, "check_runs")[0]))
    assert mended.returncode == 0, mended.stderr[-3000:]
    assert json.loads(path.read_text())["cell"] == "50:-1:B"


@pytest.mark.parametrize("folder", ["cells/P0_B1_B/seed0/eval", "."], ids=["evaluation-folder", "results-folder"])
def test_a_read_only_folder_of_the_results_stops_the_pipeline_with_one_line_naming_it(tiny_run, tmp_path, folder):
    """A job would write there: Snakemake gave a traceback ending in a read-only file system
    error (the folder of one cell's evaluations) or its 29-line ProtectedOutputException."""
    cwd = damaged_copy(tiny_run, tmp_path)
    blocked = (cwd / "results" / "tiny" / folder).resolve()
    with read_only(blocked):
        result = snakemake(cwd, "--configfile", "config/tiny.yaml", "--forcerun",
                           "results/tiny/cells/P0_B1_B/seed0/eval/test-seed1001.json", timeout=300)
    # Besides Snakemake's notice that a --configfile extends config.yaml.
    lines = [line for line in result.stderr.splitlines() if line.strip() and not line.startswith("Config file ")]
    assert result.returncode != 0 and lines == [
        f"bonus-her: cannot write the results: {str(blocked)!r} is read-only; run where it can be written, or set run: "
        "to a new name"], result.stderr[-3000:]


def test_a_damaged_model_names_the_retrain_command_in_the_evaluate_log(tiny_run, tmp_path):
    cwd = damaged_copy(tiny_run, tmp_path)
    model = cwd / "results" / "tiny" / "cells" / "P50_B-1_B" / "seed0" / "model.safetensors"
    model.write_bytes(model.read_bytes()[:-64])
    result = snakemake(cwd, "--configfile", "config/tiny.yaml", "--keep-going")
    assert result.returncode != 0
    # The model is newer than both of its evaluations: both jobs run, and both say the same.
    errors = failed_job_log(cwd, "evaluate")
    assert len(errors) == 2, errors
    for error in errors:
        assert "cut short" in error
        assert error.endswith("retrain that cell: rerun your snakemake command with --forcerun "
                              "results/tiny/cells/P50_B-1_B/seed0/model.safetensors")
    assert "error: model file" in result.stderr  # the same line on the console


def test_a_pickled_model_in_the_results_never_runs(tiny_run, tmp_path):
    import pickle

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'marker'}",))

    cwd = damaged_copy(tiny_run, tmp_path)
    model = cwd / "results" / "tiny" / "cells" / "P100_B0_REF" / "seed0" / "model.safetensors"
    model.write_bytes(pickle.dumps({"actor": Payload()}))
    result = snakemake(cwd, "--configfile", "config/tiny.yaml", "--forcerun", "episode_example",
                       "results/tiny/cells/P100_B0_REF/seed0/eval/test-seed1001.json", "--keep-going")
    assert result.returncode != 0
    assert not (tmp_path / "marker").exists()
    for rule in ("evaluate", "episode_example"):
        errors = failed_job_log(cwd, rule)
        assert errors and all("pickle-based format" in line for line in errors), (rule, errors)


def test_html_report_lists_no_model_file(tiny_run):
    """Model files stay out of the report (the paper grid's would be about 85 MB)."""
    html = tiny_run / "report.html"
    if not html.exists():
        assert snakemake(tiny_run, "--configfile", "config/tiny.yaml", "--report", "report.html").returncode == 0
    text = html.read_text(errors="replace")
    embedded = re.findall(r"filename=([^;]+);base64", text)
    assert "table.csv" in embedded and "paper.pdf" in embedded
    assert not [name for name in embedded if name.endswith(".safetensors")], embedded
    assert "random bonus rewards" in text  # the workflow description of the report: directive
