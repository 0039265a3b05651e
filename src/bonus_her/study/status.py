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
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

from bonus_her.common.errors import UserError
from bonus_her.study.archive import ARCHIVE, finished_trainings
from bonus_her.study.cost import Speed, block_lines, format_hours, measured_speed
from bonus_her.study.config import TrainConfig
from bonus_her.study.layout import (
    CURVE,
    EVALUATION,
    MODEL,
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
    wanted = training.to_dict()
    return {name for name in wanted if used.get(name) != wanted[name]}


def finished_with_other_settings(results: Path, training: TrainConfig,
                                 study: Study | None = None) -> tuple[int, dict[str, tuple[list, object]]]:
    """How many finished trainings under `results` used other settings than `training`, and
    per changed setting (the values they used, the value now); with `study`, only its own
    cells and seeds (those replace_finished would retrain). Unreadable files are left to
    collect_run's checks."""
    wanted = training.to_dict()
    count, changed = 0, {}
    for summary_path in _summaries(Path(results), study):
        try:
            used = json.loads(summary_path.read_text())["config"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        differing = settings_differing(used, training)
        if differing:
            count += 1
            for name in differing:
                earlier = changed.setdefault(name, ([], wanted[name]))[0]
                if used.get(name) not in earlier:
                    earlier.append(used.get(name))
    return count, dict(sorted(changed.items()))


def _summaries(results: Path, study: Study | None) -> list[Path]:
    """The train.json files under `results`: all of them, or only `study`'s cells and seeds."""
    found = sorted(results.glob("cells/*/seed*/" + Path(SUMMARY).name))
    if study is None:
        return found
    own = {cell_path(results, SUMMARY, cell, seed) for cell in study.cells for seed in study.train_seeds}
    return [path for path in found if path in own]


def settings_change_line(run: str, count: int, changed: dict[str, tuple[list, object]]) -> str:
    """The one line that stops a run about to replace finished trainings with other settings."""
    what = ", ".join(f"{name} {' or '.join(map(str, earlier))} -> {now}" for name, (earlier, now) in changed.items())
    return (f"results/{run} holds {count} finished training{'s' if count != 1 else ''} with other settings "
            f"({what}); to keep them, give this config another run: name; to replace them, add "
            "--config replace_finished=true")


def cell_states(root: Path, study: Study) -> list[dict]:
    results = root / results_dir(study.run)
    epochs = study.training.total_epochs
    rows = []
    for cell in study.cells:
        for seed in study.train_seeds:
            summary_path = cell_path(results, SUMMARY, cell, seed)
            checkpoint = checkpoint_path(results, cell, seed, study.training)
            row = {"cell": cell.label, "seed": seed, "epochs": epochs}
            missing = [name for name in (MODEL, CURVE, TIMING) if not cell_path(results, name, cell, seed).exists()]
            trained = summary_path.exists()
            summary = _read_summary(summary_path) if trained else None
            if trained and (missing or summary is None):
                damaged = [Path(name).name for name in missing] or ["train.json (unreadable)"]
                row.update(state="incomplete", epoch=0, episodes=0, seconds=0.0, damaged=damaged,
                           model=cell_path(results, MODEL, cell, seed).relative_to(root))
            elif summary is not None and settings_differing(summary.get("config"), study.training):
                # Snakemake retrains it (its settings are the train rule's params), or stops first.
                row.update(state="other settings", epoch=0, episodes=0, seconds=0.0)
            elif summary is not None:
                evaluated = sum(cell_path(results, EVALUATION, cell, seed, test_seed=t).exists()
                                for t in study.test_seeds)
                row.update(state="finished" if evaluated == len(study.test_seeds) else "trained",
                           epoch=epochs, seconds=summary["seconds"], episodes=summary["episodes"],
                           evaluated=evaluated)
            elif progress_path(checkpoint).exists():
                progress = _read_counts(progress_path(checkpoint), ("epoch", "episodes"))
                if progress is None:  # reported on its row; the other trainings are still shown
                    row.update(state="in progress", epoch=None, episodes=0, seconds=0.0,
                               progress=progress_path(checkpoint).relative_to(root))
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


def _decided_claims(claims_csv: Path, look: int) -> dict[int, str] | None:
    """Claim -> verdict of the claims decided in a claims.csv written at this look; None if
    there is none (or it is from an earlier look, or unreadable)."""
    try:
        with claims_csv.open(newline="") as handle:
            rows = list(csv.DictReader(handle))
        if not rows or max(int(row["look"]) for row in rows) != look:
            return None
        return {int(row["claim"]): row["verdict"] for row in rows if row["verdict"] in ("supported", "contradicted")}
    except (OSError, ValueError, KeyError, TypeError, csv.Error):
        return None


def look_line(root: Path, study: Study) -> str | None:
    """Where a study with a sequential design stands: its look, and once the claims of this
    look are tested, whether it stops or which seeds the next block trains."""
    design = study.design
    if design is None:
        return None
    look, seeds = study.look, len(study.train_seeds)
    line = (f"design: look {look} of {design.max_blocks} ({seeds} of {design.block_seeds * design.max_blocks} "
            f"training seeds, level {design.spending[look - 1]:g} at this look)")
    decided = _decided_claims(root / results_dir(study.run) / "claims.csv", look)
    if decided is None:
        return line + "; its claims are tested when every training of this look is evaluated"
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
            return f"snakemake would stop: {settings_change_line(study.run, count, changed)}"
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
            "trained": f"  ({row.get('evaluated', 0)}/{len(study.test_seeds)} evaluations)",
            "in progress": f"  (epoch {row['epoch']}/{row['epochs']})" if row["epoch"] is not None else
                           f"  (epoch unknown: its progress file {row.get('progress')} is unreadable)",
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
    if (line := look_line(Path(root), study)) is not None:
        print(line)
    for line in block_lines(Path(root), study, {(row["cell"], row["seed"]): row["state"] for row in rows}):
        print(line)
    print(outlook_line(Path(root), study, rows, cores, snakemake_command(Path(root), configfiles, cores)))
