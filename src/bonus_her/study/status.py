"""`bonus-her status`: which cells of a pipeline run are finished, in progress or pending,
and what the pipeline's command would do next.

A cell (and training seed) is finished when its training's files and every evaluation
exist, in progress when its checkpoint exists (the epoch comes from the checkpoint's
progress file), pending otherwise; one whose train.json exists beside a missing or
unreadable training file is reported with the command that rebuilds it (Snakemake by itself
does not rebuild a deleted file whose consumers are newer), and one whose train.json
records other training settings as such: the pipeline stops at it, with the line it prints
then, or with replace_finished retrains it. Time left is projected from the finished
trainings' seconds per episode.

Status believes only what it can check: a model that is not the one its train.json and
evaluations name (other bytes, a Git LFS pointer) makes its training incomplete; an
evaluation deleted after its run record was made is named with the command that rebuilds
it (a plain rerun does not); the claims' verdicts count only where their p-values and the
design's level make them and every training of the look is finished and checked.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import sys
from pathlib import Path

from bonus_her.common.errors import UserError
from bonus_her.study.archive import ARCHIVE, finished_trainings
from bonus_her.study.config import TrainConfig, settings_of_record
from bonus_her.study.cost import Speed, block_lines, format_hours, measured_speed
from bonus_her.study.integrity import model_problem
from bonus_her.study.layout import (
    CURVE,
    EVALUATION,
    MODEL,
    RUN_RECORD,
    SUMMARY,
    TIMING,
    cell_path,
    checkpoint_path,
    progress_path,
    results_dir,
)
from bonus_her.study.preset import Study, read_study



def settings_differing(used: object, training: TrainConfig) -> set[str]:
    """The training settings on which a train.json's `config` differs from `training` (none
    when it is no mapping: such a file is left to collect_run's checks)."""
    if not isinstance(used, dict):
        return set()
    used, wanted = settings_of_record(used), dataclasses.asdict(training)
    return {name for name in wanted.keys() | used.keys() if used.get(name) != wanted.get(name)}


def _trained_with_other_settings(results: Path, training: TrainConfig,
                                 study: Study | None = None) -> list[tuple[Path, dict, set[str]]]:
    """(train.json, its settings under the field names, the settings that differ) of each
    finished training under `results` (with `study`, of its own cells and seeds only) that
    used other settings than `training`; unreadable files are left to collect_run's checks."""
    found = []
    for summary_path in _summaries(Path(results), study):
        try:
            used = json.loads(summary_path.read_text())["config"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if differing := settings_differing(used, training):
            found.append((summary_path, settings_of_record(used), differing))
    return found


def finished_with_other_settings(results: Path, training: TrainConfig,
                                 study: Study | None = None) -> tuple[int, dict[str, tuple[list, object]]]:
    """How many finished trainings under `results` used other settings than `training`, and
    per changed setting (the values they used, the value now); with `study`, only its own
    cells and seeds (those replace_finished would retrain)."""
    wanted = dataclasses.asdict(training)
    found = _trained_with_other_settings(results, training, study)
    changed: dict[str, tuple[list, object]] = {}
    for _, used, differing in found:
        for name in differing:
            earlier = changed.setdefault(name, ([], wanted.get(name)))[0]
            if used.get(name) not in earlier:
                earlier.append(used.get(name))
    return len(found), dict(sorted(changed.items()))


def models_with_other_settings(results: Path, training: TrainConfig, study: Study | None = None) -> list[Path]:
    """The model file of each finished training under `results` (with `study`, of its own cells
    and seeds only) of other settings."""
    found = _trained_with_other_settings(results, training, study)
    return [summary_path.parent / Path(MODEL).name for summary_path, _, _ in found]


def _summaries(results: Path, study: Study | None) -> list[Path]:
    """The train.json files under `results`: all of them, or only `study`'s cells and seeds."""
    found = sorted(results.glob("cells/*/seed*/" + Path(SUMMARY).name))
    if study is None:
        return found
    own = {cell_path(results, SUMMARY, cell, seed) for cell in study.cells for seed in study.train_seeds}
    return [path for path in found if path in own]


def settings_change_line(run: str, count: int, changed: dict[str, tuple[list, object]],
                         models: list[Path] | None = None) -> str:
    """The one line that stops a run about to replace finished trainings with other settings.
    Its fix forces those trainings' models too: replace_finished alone retrains only those
    whose Snakemake records hold their settings, never a restored or copied one."""
    what = ", ".join(f"{name} {' or '.join(map(str, earlier))} -> {now}" for name, (earlier, now) in changed.items())
    forced = f" --forcerun {' '.join(map(str, models))}" if models else ""
    return (f"results/{run} holds {count} finished training{'s' if count != 1 else ''} with other settings "
            f"({what}); to keep them, give this config another run: name; to replace them, add "
            f"--config replace_finished=true{forced}")


def cell_states(root: Path, study: Study) -> list[dict]:
    results = root / results_dir(study.run)
    epochs = study.training.total_epochs
    rows = []
    for cell in study.cells:
        for seed in study.train_seeds:
            summary_path = cell_path(results, SUMMARY, cell, seed)
            checkpoint = checkpoint_path(results, cell, seed, study.training)
            progress_file = progress_path(checkpoint)
            row = {"cell": cell.label, "seed": seed, "epochs": epochs}
            missing = [name for name in (MODEL, CURVE, TIMING) if not cell_path(results, name, cell, seed).exists()]
            trained = summary_path.exists()
            summary = _read_summary(summary_path) if trained else None
            # A model that is not the one its records name is as good as missing (model_problem).
            wrong_model = trained and not missing and model_problem(summary_path.parent) is not None
            if trained and (missing or summary is None or wrong_model):
                damaged = [Path(name).name for name in missing] or (
                    ["model.safetensors (not the model its train.json and evaluations name)"] if wrong_model
                    else ["train.json (unreadable)"])
                row.update(state="incomplete", epoch=0, episodes=0, seconds=0.0, damaged=damaged,
                           model=cell_path(results, MODEL, cell, seed).relative_to(root))
            elif summary is not None and settings_differing(summary.get("config"), study.training):
                # Snakemake retrains it (its settings are the train rule's params), or stops first.
                row.update(state="other settings", epoch=0, episodes=0, seconds=0.0)
            elif summary is not None:
                unevaluated = [cell_path(results, EVALUATION, cell, seed, test_seed=t) for t in study.test_seeds
                               if not cell_path(results, EVALUATION, cell, seed, test_seed=t).exists()]
                row.update(state="trained" if unevaluated else "finished", epoch=epochs, seconds=summary["seconds"],
                           episodes=summary["episodes"], evaluated=len(study.test_seeds) - len(unevaluated))
                # Its run record exists, so collect_run read every evaluation: one missing now was
                # deleted since, and a plain rerun does not rebuild it (its consumers are newer).
                if unevaluated and cell_path(results, RUN_RECORD, cell, seed).exists():
                    row["deleted"] = [path.relative_to(root) for path in unevaluated]
            elif checkpoint.exists() or progress_file.exists():
                # The trainer writes the checkpoint, then the progress file: a stop between the two
                # leaves a checkpoint that the next run resumes from and no progress file yet.
                progress = _read_counts(progress_file, ("epoch", "episodes"))
                if progress is None:  # reported on its row; the other trainings are still shown
                    row.update(state="in progress", epoch=None, episodes=0, seconds=0.0,
                               progress=progress_file.relative_to(root),
                               progress_problem="unreadable" if progress_file.exists() else "missing")
                else:
                    row.update(state="in progress", epoch=progress["epoch"], episodes=progress["episodes"],
                               seconds=progress["seconds"])
            else:
                row.update(state="pending", epoch=0, episodes=0, seconds=0.0)
            rows.append(row)
    return rows


def _read_summary(path: Path) -> dict | None:
    return _read_counts(path, ("episodes",))


# A training's episodes are at most TrainConfig's bound on its budget: a larger count (a
# 400-digit number) is a damaged file, not a run to project the time left from.
_MAX_EPISODES = TrainConfig.__dataclass_fields__["episodes"].metadata["allowed"].high


def _read_counts(path: Path, counts: tuple[str, ...]) -> dict | None:
    """The JSON object at `path` if its `counts` are whole numbers of episodes or epochs and its
    seconds a finite number >= 0, else None (unreadable, damaged or forged)."""
    try:
        content = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(content, dict):
        return None
    seconds = content.get("seconds")
    numbers_fit = all(isinstance(content.get(name), int) and not isinstance(content[name], bool)
                      and 0 <= content[name] <= _MAX_EPISODES for name in counts)
    seconds_fit = isinstance(seconds, (int, float)) and not isinstance(seconds, bool) and 0 <= seconds < math.inf
    return content if numbers_fit and seconds_fit else None


def training_speed(root: Path, study: Study, rows: list[dict]) -> Speed:
    """The speed the time left is projected at: the run's finished trainings' (bonus_her.study.cost),
    else that of its trainings in progress (their progress files: wall seconds x threads),
    else bench/throughput.py's figure."""
    measured = measured_speed(root, study)
    running = [row for row in rows if row["state"] == "in progress" and row["episodes"]]
    if measured.measured or not running:
        return measured
    seconds = sum(row["seconds"] for row in running) * study.threads
    return Speed(seconds / sum(row["episodes"] for row in running), len(running),
                 (f"{len(running)} progress file{'s' if len(running) != 1 else ''} of trainings in progress",))


def core_hours_left(rows: list[dict], episodes_per_run: int, speed: Speed) -> float:
    """Training core-hours still to go: every training's episodes not yet run, at `speed`."""
    remaining = sum(max(0, episodes_per_run - row["episodes"]) for row in rows)
    return remaining * speed.core_seconds_per_episode / 3600


def snakemake_command(root: Path, configfiles: list[Path] | None, cores: int) -> str:
    """The pipeline's command for these config files, as the README gives it, run in `root`
    (a config file inside it named relative to it)."""
    def named(path: Path) -> str:
        path = Path(path)
        inside = path.is_absolute() and path.resolve().is_relative_to(Path(root).resolve())
        return str(path.resolve().relative_to(Path(root).resolve())) if inside else str(path)

    return " ".join([".venv/bin/snakemake", f"--cores {cores}", *(f"--configfile {named(path)}" for path in configfiles or [])])


def next_command(root: Path, study: Study, command: str) -> str:
    """What to run next: restore archived trainings the results lack first, then the pipeline."""
    archive = Path(root) / ARCHIVE / study.run
    results = Path(root) / results_dir(study.run)
    missing = archive.is_dir() and any(not (results / folder / Path(SUMMARY).name).exists()
                                       for folder in finished_trainings(archive))
    return f"bonus-her restore {study.run}, then {command}" if missing else command


def _number(text: str) -> float:
    """A claims.csv number; NaN where empty (a test that could not run)."""
    return float(text) if text not in ("", None) else math.nan


# claims.csv holds numbers to 6 decimals (bonus_her.common.frames): two roundings apart at most.
_CSV_ROUNDING = 2e-6


def verdict_problem(row: dict, design_levels: tuple[float, ...]) -> str | None:
    """Why a claims.csv row's supported or contradicted verdict is not the one its p-values
    and level make (bonus_her.analysis.sequential.decide: the two-sided p-value, Holm-adjusted,
    at most the look's level, on the side of the smaller one-sided p-value), or None; to
    the rounding of the file's numbers."""
    claim, verdict = row["claim"], row["verdict"]
    p_support, p_contradict = _number(row["p_support"]), _number(row["p_contradict"])
    p_value, adjusted, alpha = _number(row["p_value"]), _number(row["p_adjusted"]), _number(row["alpha"])
    look = int(row["look"])
    if not 1 <= look <= len(design_levels) or not abs(alpha - design_levels[look - 1]) <= _CSV_ROUNDING:
        return f"claim {claim} is {verdict} at level {row['alpha']} at look {look}, not the design's level there"
    if not all(0 <= number <= 1 for number in (p_support, p_contradict, p_value, adjusted)):
        return f"claim {claim} is {verdict} without p-values in [0, 1]"
    if abs(p_value - min(1.0, 2 * min(p_support, p_contradict))) > _CSV_ROUNDING or adjusted < p_value - _CSV_ROUNDING:
        return (f"claim {claim} has p_value {row['p_value']} and p_adjusted {row['p_adjusted']}, which its one-sided "
                f"p-values ({row['p_support']}, {row['p_contradict']}) do not give")
    if adjusted > alpha + _CSV_ROUNDING:
        return f"claim {claim} is {verdict} beside p_adjusted {row['p_adjusted']}, above its level {row['alpha']}"
    if (p_support > p_contradict) if verdict == "supported" else (p_support < p_contradict):
        return f"claim {claim} is {verdict} where its smaller one-sided p-value is on the other side"
    return None


def _decided_claims(claims_csv: Path, look: int,
                    design_levels: tuple[float, ...]) -> tuple[dict[int, str], str | None] | None:
    """(claim -> verdict of the claims decided in a claims.csv written at this look, what is
    inconsistent in it or None); None if there is none (or it is from an earlier look, or
    unreadable)."""
    try:
        with claims_csv.open(newline="") as handle:
            rows = list(csv.DictReader(handle))
        if not rows or max(int(row["look"]) for row in rows) != look:
            return None
        decided = [row for row in rows if row["verdict"] in ("supported", "contradicted")]
        problems = [problem for row in decided if (problem := verdict_problem(row, design_levels)) is not None]
        return {int(row["claim"]): row["verdict"] for row in decided}, (problems[0] if problems else None)
    except (OSError, ValueError, KeyError, TypeError, AttributeError, csv.Error):
        return None


def look_line(root: Path, study: Study, rows: list[dict] | None = None) -> str | None:
    """Where a study with a sequential design stands: its look, and once the claims of this
    look are tested, whether it stops or which seeds the next block trains. The claims'
    verdicts are believed only where their p-values and level make them and every training
    of this look is finished and its model the one its records name (`rows`: cell_states)."""
    design = study.design
    if design is None:
        return None
    look, seeds = study.look, len(study.train_seeds)
    line = (f"design: look {look} of {design.max_blocks} ({seeds} of {design.block_seeds * design.max_blocks} "
            f"training seeds, level {design.spending[look - 1]:g} at this look)")
    claims_csv = results_dir(study.run) / "claims.csv"
    found = _decided_claims(root / claims_csv, look, design.spending)
    if found is None:
        return line + "; its claims are tested when every training of this look is evaluated"
    decided, problem = found
    rows = cell_states(Path(root), study) if rows is None else rows
    if (unfinished := sum(row["state"] != "finished" for row in rows)) and decided:
        problem = (f"it decides claims {', '.join(map(str, sorted(decided)))} while {unfinished} of {len(rows)} "
                   "trainings of this look are not finished and checked")
    if problem is not None:
        rebuild = ("rebuild it: rerun your snakemake command with --forcerun " + str(claims_csv)) if not unfinished \
            else "its claims are tested when every training of this look is evaluated"
        return f"{line}; {claims_csv} is not believed: {problem}; {rebuild}"
    said = ", ".join(f"claim {claim} {verdict}" for claim, verdict in sorted(decided.items())) or "no claim decided"
    if all(claim in decided for claim in design.stop_claims) or look == design.max_blocks:
        return f"{line}; {said}: the study stops here"
    first = max(study.train_seeds) + 1
    return (f"{line}; {said}: the next look trains seeds {first}-{first + design.block_seeds - 1} "
            "(add them to train_seeds)")


def configs_named(configfiles: list[Path] | None) -> str:
    return " + ".join(["config.yaml", *map(str, configfiles or [])])


def run_mismatch_line(run: str, study: Study, configfiles: list[Path] | None) -> str:
    """Why `--run` does not pick a run by itself: the study comes from the config files."""
    return (f"--run {run}: the config files given ({configs_named(configfiles)}) are those of run {study.run!r}; "
            f"pass the --configfile files that snakemake was given for run {run} (--run only checks them)")


def no_configfile_line(root: Path, study: Study) -> str:
    """Said when status reads config.yaml alone, with the other runs found under results/."""
    runs = sorted(path.name for path in (Path(root) / "results").glob("*/") if path.name != study.run)
    found = f"; results/ also holds {', '.join(runs)}" if runs else ""
    return (f"no --configfile: this is the study of config.yaml alone (run {study.run}, "
            f"{len(study.cells) * len(study.train_seeds)} trainings){found}; for another run pass the --configfile "
            "files given to snakemake")


def outlook_line(root: Path, study: Study, rows: list[dict], cores: int, command: str) -> str:
    """What the pipeline's command would do next: stop at changed settings, build the report,
    or train for the time left; and the command to run next."""
    if not study.replace_finished:
        count, changed = finished_with_other_settings(Path(root) / results_dir(study.run), study.training, study)
        if count:
            models = [path.relative_to(root) for path in
                      models_with_other_settings(Path(root) / results_dir(study.run), study.training, study)]
            return f"snakemake would stop: {settings_change_line(study.run, count, changed, models)}"
    if all(row["state"] == "finished" for row in rows):
        report = results_dir(study.run) / "paper.pdf"
        return (f"every training is finished and evaluated; the report is {report}" if (Path(root) / report).exists()
                else "every training is finished and evaluated; the snakemake command builds the tables and report; "
                     f"next: {command}")
    speed = training_speed(Path(root), study, rows)
    left = core_hours_left(rows, study.training.episodes, speed)
    return (f"time left: about {format_hours(left)} of training ({left / cores:.2f} h on {cores} "
            f"core{'s' if cores != 1 else ''}; {speed.basis(study.training.episodes)}); "
            f"next: {next_command(Path(root), study, command)}")


def print_status(root: Path, run: str | None, configfiles: list[Path] | None, cores: int = 1,
                 summary: bool = False) -> None:
    """One line per training (unless `summary`), then the counts and what the pipeline would do."""
    study = read_study(Path(root), configfiles)
    if run is not None and run != study.run:
        raise UserError(run_mismatch_line(run, study, configfiles))
    if not configfiles:
        print(f"bonus-her status: {no_configfile_line(Path(root), study)}", file=sys.stderr)
    rows = cell_states(Path(root), study)
    for row in [] if summary else rows:
        detail = {
            "finished": "",
            "trained": f"  ({row.get('evaluated', 0)}/{len(study.test_seeds)} evaluations" + (
                       f"; rebuild: rerun your snakemake command with --forcerun {' '.join(map(str, row['deleted']))})"
                       if row.get("deleted") else ")"),
            "in progress": f"  (epoch {row['epoch']}/{row['epochs']})" if row["epoch"] is not None else
                           f"  (epoch unknown: its progress file {row.get('progress')} is {row.get('progress_problem')})",
            "pending": "",
            "incomplete": (f"  ({', '.join(row.get('damaged', []))} missing or damaged: rerun your snakemake "
                           f"command with --forcerun {row.get('model')})"),
            "other settings": "  (train.json: trained with other settings)",
        }[row["state"]]
        print(f"{row['cell']:>12s}  seed {row['seed']:<4d} {row['state']}{detail}")
    counts = {state: sum(row["state"] == state for row in rows)
              for state in ("finished", "trained", "in progress", "pending", "incomplete")}
    # Named only when there are some, so that the usual line stays as it was.
    if other := sum(row["state"] == "other settings" for row in rows):
        counts["with other settings"] = other
    print(", ".join(f"{count} {state}" for state, count in counts.items()) + f" of {len(rows)} trainings")
    if (line := look_line(Path(root), study, rows)) is not None:
        print(line)
    for line in block_lines(Path(root), study, {(row["cell"], row["seed"]): row["state"] for row in rows}):
        print(line)
    print(outlook_line(Path(root), study, rows, cores, snakemake_command(Path(root), configfiles, cores)))
