"""A pilot training's first epoch, retrained with the lean env step, gives the same checkpoint.

Run: .venv/bin/python validation/lean_step/pilot_first_epoch.py [--cell 0:-10:NG] [--seed 0]
         [--reference-commit 2189351] [--out validation/lean_step/pilot_first_epoch.json]

Trains the first epoch (10 cycles of 16 episodes, 400 updates, its 80 test episodes) of a
committed pilot training (validation/study/study-pilot: its recorded settings, cell and seed)
three times, each in a process of its own on one thread:
- reference: the code of `--reference-commit` (gymnasium-robotics' env.step; the trainer is
  the pilot's, unchanged since c9060f9), checked out in a temporary git worktree;
- env.step: this checkout with `lean_step=False`;
- lean: this checkout as it trains (lean_fetch's step).
Each writes the checkpoint the trainer writes after that epoch, with the two things in it
that say when and from which checkout it ran cleared (the epoch's wall time and the code
version). The three files must be byte-identical, and the epoch's learning-curve point must
be the committed pilot's first row. Prints the comparison and writes it as JSON.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PILOT = ROOT / "validation/study/study-pilot/cells"
WAYS = ("reference", "env.step", "lean")


def cell_folder(label: str, seed: int) -> Path:
    probability, bonus, stage = label.split(":")
    return PILOT / f"P{probability}_B{bonus}_{stage}" / f"seed{seed}"


def train_first_epoch(label: str, seed: int, way: str, checkpoint: Path) -> dict:
    """In this process (whichever bonus_her it imports): the first epoch, its checkpoint, its curve row."""
    from bonus_her.files.checkpoint import save_checkpoint
    from bonus_her.study.cells import Cell
    from bonus_her.study.config import config_from_mapping
    from bonus_her.training.train import Trainer

    recorded = json.loads((cell_folder(label, seed) / "train.json").read_text())
    config = config_from_mapping(recorded["config"])
    if config.sha256() != recorded["config_sha256"]:
        raise SystemExit(f"the pilot's settings hash to {config.sha256()}, not its recorded {recorded['config_sha256']}")
    options = {} if way == "reference" else {"lean_step": way == "lean"}
    trainer = Trainer(Cell.parse(label), config, seed, threads=1, **options)
    while trainer.progress.cycle < config.n_cycles:
        trainer.run_cycle()
    row = trainer.finish_epoch()
    # Wall time and checkout are the only things that may differ between the three runs.
    trainer.progress.timings, trainer.progress.seconds, trainer.progress.code_parts = [0.0], 0.0, []
    save_checkpoint(checkpoint, trainer.state_dict())
    return row


def run_way(way: str, label: str, seed: int, checkpoint: Path, source: Path) -> dict:
    environment = {**os.environ, "PYTHONPATH": str(source / "src")}
    command = [sys.executable, __file__, "--worker", way, "--cell", label, "--seed", str(seed),
               "--checkpoint", str(checkpoint)]
    result = subprocess.run(command, env=environment, capture_output=True, text=True, check=True)
    answer = json.loads(result.stdout.splitlines()[-1])
    if Path(answer["package"]) != (source / "src/bonus_her").resolve():
        raise SystemExit(f"the {way} run imported bonus_her from {answer['package']}, not from {source}")
    return answer["row"]


def committed_first_row(label: str, seed: int) -> dict:
    with open(cell_folder(label, seed) / "curve.csv") as file:
        row = next(csv.DictReader(file))
    return {key: float(value) if "." in value else int(value) for key, value in row.items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cell", default="0:-10:NG")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--reference-commit", default="2189351")
    parser.add_argument("--out", type=Path, default=ROOT / "validation/lean_step/pilot_first_epoch.json")
    parser.add_argument("--worker", choices=WAYS, help=argparse.SUPPRESS)
    parser.add_argument("--checkpoint", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        import bonus_her

        row = train_first_epoch(args.cell, args.seed, args.worker, args.checkpoint)
        print(json.dumps({"row": row, "package": str(Path(bonus_her.__file__).resolve().parent)}))
        return 0

    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        reference = scratch / "reference-checkout"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(reference), args.reference_commit],
                       check=True, capture_output=True)
        try:
            commit = subprocess.run(["git", "-C", str(reference), "rev-parse", "HEAD"], check=True,
                                    capture_output=True, text=True).stdout.strip()
            rows, digests = {}, {}
            for way in WAYS:
                checkpoint = scratch / f"{way}.ckpt"
                rows[way] = run_way(way, args.cell, args.seed, checkpoint, reference if way == "reference" else ROOT)
                digests[way] = hashlib.sha256(checkpoint.read_bytes()).hexdigest()
                print(f"{way:10s} checkpoint sha256 {digests[way]}  curve row {rows[way]}", flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(reference)], check=True)
    committed = committed_first_row(args.cell, args.seed)
    result = {
        "cell": args.cell, "seed": args.seed, "reference_commit": commit,
        "checkpoint_sha256": digests, "curve_rows": rows, "committed_first_row": committed,
        "checkpoints_identical": len(set(digests.values())) == 1,
        "rows_equal_committed": all(row == committed for row in rows.values()),
    }
    print(f"checkpoints identical: {result['checkpoints_identical']}; curve rows equal the committed pilot's first "
          f"row: {result['rows_equal_committed']}")
    from bonus_her.common.atomic import write_json_atomic

    write_json_atomic(args.out, result)
    return 0 if result["checkpoints_identical"] and result["rows_equal_committed"] else 1


if __name__ == "__main__":
    sys.exit(main())
