"""The outputs of one training: the model, the learning curve, the epoch timings and the
summary (train.json), and whether a directory already holds this very training, finished."""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict

from bonus_her.agent.ddpg import DDPG
from bonus_her.common.atomic import write_json_atomic, write_text_atomic
from bonus_her.common.errors import UserError
from bonus_her.files.model import SavedModel, save_model
from bonus_her.files.run_files import CURVE_COLUMNS, TrainOutputs, file_sha256
from bonus_her.study.cells import Cell
from bonus_her.study.config import TrainConfig
from bonus_her.training.progress import Progress
from bonus_her.training.provenance import provenance


def write_outputs(outputs: TrainOutputs, cell: Cell, seed: int, config: TrainConfig, agent: DDPG,
                  progress: Progress) -> dict:
    """The four outputs of a finished training; returns the summary (train.json)."""
    save_model(outputs.model, SavedModel(
        cell=cell, seed=seed, config=config,
        actor=agent.actor.state_dict(), critic=agent.critic.state_dict(),
        obs_normalizer=agent.obs_normalizer.state_dict(),
        goal_normalizer=agent.goal_normalizer.state_dict(),
    ))
    write_text_atomic(outputs.curve, curve_csv(progress.curve))
    write_text_atomic(
        outputs.timing,
        "epoch,seconds\n" + "".join(f"{epoch},{seconds:.3f}\n" for epoch, seconds in enumerate(progress.timings)),
    )
    summary = {
        "cell": cell.label,
        "seed": seed,
        "env": config.env_id,
        "train_reward": progress.run.mean_reward(),
        "train_success_rate": progress.run.success_rate(),
        "episodes": progress.run.episodes,
        "updates": progress.updates,
        "epochs": len(progress.curve),
        "stage_rewards": {stage: asdict(totals) for stage, totals in progress.stages.items()},
        "replay_rewards": {key: asdict(totals) for key, totals in progress.replay.items()},
        "seconds": round(progress.seconds, 3),
        "device": str(agent.device),
        "threads": progress.threads,
        "config": config.to_dict(),
        "config_sha256": config.sha256(),
        # The model file this training wrote, which its evaluations name too (collect_run checks both).
        "model_sha256": file_sha256(outputs.model),
        "provenance": {**provenance(str(agent.device), code=first_code_version(progress.code_parts)),
                       "code_parts": progress.code_parts},
    }
    write_json_atomic(outputs.summary, summary)
    return summary


def first_code_version(code_parts: list[dict]) -> dict:
    """The code version the run started with; unknown for a run resumed from a checkpoint
    that predates the record of code parts."""
    if not code_parts or code_parts[0]["from_episode"] != 0:
        return {"git_commit": None, "git_dirty": None, "package": None}
    return {name: value for name, value in code_parts[0].items() if name != "from_episode"}


def curve_csv(rows: list[dict]) -> str:
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=CURVE_COLUMNS, lineterminator="\n")
    writer.writeheader()
    # csv writes each (Python) float with str(): the shortest text that reads back as the same float.
    writer.writerows(rows)
    return text.getvalue()


def finished_training(outputs: TrainOutputs, cell: Cell, seed: int, config: TrainConfig) -> bool:
    """True if the outputs are those of this very training, finished; UserError if another's.

    Outputs are never silently overwritten: a finished run of the same cell, seed and
    settings means there is nothing to do, and anything else there must be replaced on
    purpose (the CLI's --force).
    """
    directory = outputs.summary.parent
    if directory.exists() and not directory.is_dir():
        raise UserError(f"output directory {str(directory)!r} is a file; pass a directory for the training's outputs")
    present = [path.name for path in outputs.paths() if path.exists()]
    if not present:
        return False
    remedy = "choose another --out, or pass --force to replace them"
    try:
        summary = json.loads(outputs.summary.read_text())
        found = (summary["cell"], summary["seed"], summary["config_sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        raise UserError(f"output directory {str(directory)!r} holds training outputs ({', '.join(present)}) without a "
                        f"readable train.json; {remedy}") from None
    if found != (cell.label, seed, config.sha256()):
        raise UserError(f"output directory {str(directory)!r} holds the finished training of cell {found[0]}, seed "
                        f"{found[1]}, settings {str(found[2])[:12]}, not of {cell.label} seed {seed} settings "
                        f"{config.sha256()[:12]}; {remedy}")
    missing = [path.name for path in outputs.paths() if not path.exists()]
    if missing:
        raise UserError(f"output directory {str(directory)!r} holds an incomplete training (no {', '.join(missing)}); "
                        "pass --force to train it again")
    return True
