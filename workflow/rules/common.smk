import math
import os
import shutil
import sys
from importlib.util import find_spec
from pathlib import Path

from bonus_her.files.sizes import checkpoint_bytes_bound
from bonus_her.study import layout
from bonus_her.study.cells import REFERENCE, Cell
from bonus_her.common.errors import UserError
from bonus_her.report.figure_specs import figures_of
from bonus_her.study.config import REPORTED_AGENT_SETTINGS
from bonus_her.study.preset import (
    cluster_cores_line,
    command_line_typed,
    config_sources_line,
    load_study,
)
from bonus_her.study.cost import cost_line, measured_speed
from bonus_her.study.status import (
    finished_with_other_settings,
    models_with_other_settings,
    settings_change_line,
)
from bonus_her.study.targets import outside_study_line, study_wildcards
from bonus_her.study.tasks import TASK_DIMENSIONS

# A config of too many values (a YAML alias bomb) stops before anything walks it, in a line
# naming the file or --config that holds them.
if _bloated := config_sources_line(
    workflow.configfiles, workflow.config_settings.config
):
    sys.exit(f"bonus-her: invalid configuration: {_bloated}")
# --config values arrive as text; read in place, so that the jobs' scripts see them typed too.
config.update(command_line_typed(config, workflow.config_settings.config))
try:
    STUDY = load_study(config)
except UserError as error:
    sys.exit(f"bonus-her: invalid configuration: {error}")

RESULTS = str(layout.results_dir(STUDY.run))
# A run whose files the system cannot name would fail in its first job that writes one.
_too_long = layout.path_limit_problem(
    layout.deepest_folder(os.path.abspath(RESULTS), STUDY.cells, STUDY.train_seeds),
    *layout.system_path_limits(RESULTS),
)
if _too_long:
    sys.exit(f"bonus-her: invalid configuration: {_too_long}")
# Snakemake hands the Snakefile no targets; the command line holds them.
if workflow.is_main_process:
    if _outside := outside_study_line(sys.argv[1:], STUDY, Path.cwd()):
        sys.exit(f"bonus-her: {_outside}")
# On a cluster --cores is each job's CPUs, and the width Snakemake fits a cell's group into;
# Snakemake itself tells a cluster run by its --jobs (nodes), set only there.
if workflow.nodes is not None and workflow.is_main_process:
    if _cores_problem := cluster_cores_line(
        workflow.resource_settings.cores, STUDY.threads
    ):
        print(f"bonus-her: {_cores_problem}", file=sys.stderr)
# A changed training setting would retrain every cell into the same folder, replacing its
# finished models: that takes a decision, not a silent rerun.
if not STUDY.replace_finished:
    _count, _changed = finished_with_other_settings(RESULTS, STUDY.training, STUDY)
    if _count:
        _models = models_with_other_settings(RESULTS, STUDY.training, STUDY)
        sys.exit(
            f"bonus-her: {settings_change_line(STUDY.run, _count, _changed, _models)}"
        )
_pending = sum(
    not os.path.exists(
        f"{RESULTS}/{layout.SUMMARY}".format(cell=cell.dirname, seed=seed)
    )
    for cell in STUDY.cells
    for seed in STUDY.train_seeds
)
# Said before anything starts, whenever there are trainings to run, at the speed measured on
# the run's own finished trainings (else bench/throughput.py's, named).
if _pending and workflow.is_main_process:
    print(
        f"bonus-her: {cost_line(STUDY, _pending, measured_speed(Path.cwd(), STUDY))}",
        file=sys.stderr,
    )
# paper.pdf needs a TeX engine; without one every table (.csv and .tex) and figure is still built.
TEX = shutil.which("latexmk") is not None
if not TEX:
    print(
        "bonus-her: latexmk is not on PATH: paper.pdf is not built (tables and figures are); "
        "README, 'On a fresh machine', says how to get it",
        file=sys.stderr,
    )
FIGURES = figures_of({"published_curve": STUDY.published_curve})
ANALYSES = ("comparison", "claims", "reward_check")


# Only the study's cells and seeds: no job is ever planned for another.
wildcard_constraints:
    **study_wildcards(STUDY),


# Every rule's outputs are flagged update(): Snakemake then keeps a job's previous outputs
# until the job replaces them (each is written atomically) and restores them if the job
# fails, so a job killed half-way never leaves a file deleted that a plain rerun would not
# rebuild (Snakemake does not rebuild a missing file whose consumers are up to date).
def result(pattern):
    """A path pattern of bonus_her.study.layout, under this run's results directory."""
    return f"{RESULTS}/{pattern}"


def module_files(*names):
    """The source files of bonus_her modules (found without importing them): a rule lists the
    modules it runs, so that editing one reruns that rule and what follows."""
    return [find_spec(f"bonus_her.{name}").origin for name in names]


def run_records():
    """Every (cell, training seed)'s run record, in the study's table order."""
    return expand(
        result(layout.RUN_RECORD),
        cell=[cell.dirname for cell in STUDY.cells],
        seed=STUDY.train_seeds,
    )


def evaluations_of_run(wildcards):
    return expand(
        result(layout.EVALUATION),
        cell=wildcards.cell,
        seed=wildcards.seed,
        test_seed=STUDY.test_seeds,
    )


def example_model():
    """Fig. 1 replays the reference policy (or the first cell's, if the study has none)."""
    cell = REFERENCE if REFERENCE in STUDY.cells else STUDY.cells[0]
    return expand(result(layout.MODEL), cell=cell.dirname, seed=STUDY.train_seeds[0])


def checkpoint_of(wildcards):
    cell = Cell.from_dirname(wildcards.cell)
    return str(
        layout.checkpoint_path(RESULTS, cell, int(wildcards.seed), STUDY.training)
    )


def _built_from_the_tables(path):
    """Whether `path` exists and is no older than table.csv: built from the tables there now."""
    return os.path.exists(path) and os.path.getmtime(path) >= os.path.getmtime(
        result("table.csv")
    )


def finished_line():
    """What a finished run built, said at its end: the report, or the tables and figures, or
    the tables only (a run of some targets: table.csv, say), or only the jobs asked for.
    """
    if not os.path.exists(result("table.csv")):
        return f"finished the jobs asked for; the tables and the report under {RESULTS} are not built yet"
    if TEX and _built_from_the_tables(result("paper.pdf")):
        return f"finished: {result('paper.pdf')} (its tables and figures beside it)"
    if all(_built_from_the_tables(result(f"figures/{spec.name}")) for spec in FIGURES):
        if not TEX:
            return f"finished: tables and figures under {RESULTS} (no paper.pdf: latexmk is not on PATH)"
        return (
            f"finished: tables and figures under {RESULTS}; paper.pdf is not built yet "
            "(the snakemake command without targets builds it)"
        )
    return (
        f"finished: the tables under {RESULTS}; its figures{' and paper.pdf' if TEX else ''} are not built "
        "yet (the snakemake command without targets builds them)"
    )


def unwritable_results():
    """A folder of this run's results tree, or the nearest existing one on the way to it,
    that cannot be written, else None (bonus_her.study.layout.unwritable_folder)."""
    blocked = layout.unwritable_folder(RESULTS)
    return None if blocked is None else str(blocked)


def unwritable_line(folder):
    return (
        f"cannot write the results: {folder!r} is read-only; "
        "run where it can be written, or set run: to a new name"
    )


def analysis_design():
    """The study's design as plain values (None without one), for the analysis rule's params."""
    design = STUDY.design
    if design is None:
        return None
    return {
        "block_seeds": design.block_seeds,
        "spending": list(design.spending),
        "stop_when_decided": list(design.stop_claims),
    }


def speed_level_seeds():
    """The training seeds whose reference sets the speed levels: a sequential study's first
    block (fixed at its first look), or every seed of a study without a design (None).
    """
    if STUDY.design is None:
        return None
    return list(STUDY.design.first_block(STUDY.train_seeds))


def train_gpus():
    return 1 if STUDY.training.device == "cuda" else 0


def train_disk_mb():
    """Peak disk of one training: its checkpoint (at most checkpoint_bytes_bound) written
    beside the previous one, which the rename then replaces, plus 100 MB for the model,
    curve and TensorBoard events. The checkpoint is deleted when the training finishes.
    """
    dims = TASK_DIMENSIONS[STUDY.training.env_id]
    return math.ceil(2 * checkpoint_bytes_bound(STUDY.training, *dims) / 1e6) + 100


def figure_outputs():
    return {
        spec.stem: report(
            update(result(f"figures/{spec.name}")),
            caption=f"../report/figures/{spec.stem}.rst",
            category="Figures",
        )
        for spec in FIGURES
    }


def figure_inputs():
    inputs = {
        "table": result("table.csv"),
        "curves": result("curves.csv"),
        "example": result("episode_example.csv"),
        "reward_check": result("reward_check.csv"),
    }
    if STUDY.published_curve is not None:
        inputs["benchmark"] = result("benchmark.csv")
    return inputs


def final_outputs():
    return [
        result("table.csv"),
        result("table.tex"),
        result("experiments.tex"),
        result("findings.tex"),
        *(result(f"{name}.{ext}") for name in ANALYSES for ext in ("csv", "tex")),
        *(result(f"figures/{spec.name}") for spec in FIGURES),
        *([result("benchmark.csv")] if STUDY.published_curve is not None else []),
        *([result("paper.pdf")] if TEX else []),
    ]


# A read-only part of an existing results tree stops every call now: Snakemake would refuse
# the write-protected outputs of a job in 29 lines before any hook runs (onstart checks a tree
# that does not exist yet, so that a dry run of a new run still plans).
if os.path.exists(RESULTS) and (_blocked := unwritable_results()):
    sys.exit(f"bonus-her: {unwritable_line(_blocked)}")
