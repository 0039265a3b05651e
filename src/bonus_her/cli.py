"""The `bonus-her` command: train one cell, evaluate a model, report a run's progress."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bonus_her.errors import UserError


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{value} is not allowed; it must be a positive integer")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed {text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"seed {value} is not allowed; it must be >= 0")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bonus-her", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    train = commands.add_parser("train", help="train one cell P:B:N and write model.pt, curve.csv, train.json")
    train.add_argument("--cell", required=True, help="P:B:N, e.g. 50:-5:NG, 0:+1:B or 100:0:REF")
    train.add_argument("--out", required=True, type=Path, help="output directory")
    train.add_argument("--config", type=Path, help="YAML file of training settings (defaults: the paper's)")
    train.add_argument("--episodes", type=_positive_int, help="override the training episode budget")
    train.add_argument("--env", help="override the env id, e.g. FetchReach-v4")
    train.add_argument("--seed", type=_seed, default=0, help="training seed (default 0)")
    train.add_argument("--device", help="auto, cpu or cuda (overrides the config)")
    train.add_argument("--threads", type=_positive_int, default=1, help="torch threads (default 1)")
    train.add_argument(
        "--checkpoint-dir", type=Path,
        help="where the resumable checkpoint lives (default: OUT/.checkpoint); deleted when training ends",
    )

    evaluate = commands.add_parser("evaluate", help="test a trained model with the deterministic policy")
    evaluate.add_argument("--model", required=True, type=Path, help="a model.pt written by `bonus-her train`")
    evaluate.add_argument("--seed", required=True, type=_seed, help="test seed: seeds initial states and goals")
    evaluate.add_argument("--episodes", required=True, type=_positive_int, help="number of test episodes")
    evaluate.add_argument("--out", required=True, type=Path, help="output JSON file")
    evaluate.add_argument("--env", help="evaluate on another env id of the same sizes")
    evaluate.add_argument("--threads", type=_positive_int, default=1)

    status = commands.add_parser("status", help="which cells of a pipeline run are done, running or pending")
    status.add_argument("--run", help="run name to check against the config (results/RUN)")
    status.add_argument("--configfile", type=Path, action="append", help="pipeline config file(s), as given to snakemake")
    status.add_argument("--root", type=Path, default=Path("."), help="the pipeline's working directory")
    status.add_argument("--cores", type=_positive_int, default=1, help="cores for the time-left estimate")
    return parser


def _train(args: argparse.Namespace) -> None:
    from bonus_her.cells import Cell
    from bonus_her.config import load_config
    from bonus_her.train import train_cell

    cell = Cell.parse(args.cell)
    config = load_config(args.config).with_overrides(episodes=args.episodes, env_id=args.env, device=args.device)
    checkpoint_dir = args.checkpoint_dir or args.out / ".checkpoint"
    summary = train_cell(cell, config, args.seed, args.out, checkpoint_dir, threads=args.threads)
    print(
        f"{cell.label}: train_reward {summary['train_reward']:.3f} "
        f"train_success_rate {summary['train_success_rate']:.3f} in {summary['seconds']:.1f} s",
        file=sys.stderr,
    )


def _evaluate(args: argparse.Namespace) -> None:
    from bonus_her.atomic import write_json_atomic
    from bonus_her.evaluate import evaluate_model

    result = evaluate_model(args.model, args.seed, args.episodes, args.env, args.threads)
    write_json_atomic(args.out, result)
    print(
        f"{result['cell']} seed {args.seed}: test_reward {result['test_reward']:.3f} "
        f"test_success_rate {result['test_success_rate']:.3f} over {args.episodes} episodes",
        file=sys.stderr,
    )


def _status(args: argparse.Namespace) -> None:
    from bonus_her.status import print_status

    print_status(args.root, args.run, args.configfile, args.cores)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    handlers = {"train": _train, "evaluate": _evaluate, "status": _status}
    try:
        handlers[args.command](args)
    except UserError as error:
        print(f"bonus-her {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"bonus-her {args.command}: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
