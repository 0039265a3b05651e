"""The `bonus-her` command: train one cell, evaluate a model, report a run's progress, and
archive or restore a run's finished trainings."""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from pathlib import Path

from bonus_her.common.errors import MAX_SEED, UserError, os_error_line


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
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"seed {value} is not allowed; it must be in 0..{MAX_SEED}")
    return value


class _VersionAction(argparse.Action):
    """--version: the package, then torch's build and whether CUDA is usable here, then whether
    this CPU has bfloat16 units (torch is imported for this only: the other commands do not
    wait for it)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=argparse.SUPPRESS, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from bonus_her import __version__

        if importlib.util.find_spec("torch") is None:  # a driver environment without the training stack
            print(f"bonus-her {__version__}\ntorch: not installed")
        else:
            from bonus_her.agent.device import cpu_bf16_flags, describe_bf16, torch_cuda

            print(f"bonus-her {__version__}\n{torch_cuda().describe()}\n{describe_bf16(cpu_bf16_flags())}")
        parser.exit()


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors in one line, like every other error of the command."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from bonus_her.study.config import settings_help

    parser = _OneLineParser(prog="bonus-her", description=__doc__)
    parser.add_argument("--version", action=_VersionAction, help="the version, torch's build, whether CUDA is usable and whether the CPU has bfloat16 units")
    commands = parser.add_subparsers(dest="command", required=True)

    train = commands.add_parser(
        "train", help="train one cell P:B:N and write model.safetensors, curve.csv, train.json",
        epilog=settings_help() + "\n\nFull reference with allowed values: docs/CONFIGURATION.md.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    train.add_argument("--cell", required=True, help="P:B:N, e.g. 50:-5:NG, 0:+1:B or 100:0:REF (or P50_B-5_NG)")
    train.add_argument("--out", required=True, type=Path, help="output directory")
    train.add_argument("--config", type=Path, help="YAML file of training settings, flat or a pipeline config's "
                       "training: block (defaults: the paper's, listed below)")
    train.add_argument("--episodes", type=_positive_int, help="override the training episode budget")
    train.add_argument("--env", help="override the env id, e.g. FetchReach-v4")
    train.add_argument("--seed", type=_seed, default=0, help="training seed (default 0)")
    train.add_argument("--device", help="auto, cpu or cuda (overrides the config)")
    train.add_argument("--threads", type=_positive_int, default=1, help="torch threads (default 1)")
    train.add_argument("--force", action="store_true", help="train even if OUT holds finished outputs (they are replaced)")
    train.add_argument("--tensorboard", type=Path, help="write TensorBoard events of every epoch to this directory")
    train.add_argument(
        "--checkpoint-dir", type=Path,
        help="where the resumable checkpoint lives (default: OUT/.checkpoint); deleted when training ends",
    )

    evaluate = commands.add_parser("evaluate", help="test a trained model with the deterministic policy")
    evaluate.add_argument("--model", required=True, type=Path, help="a model.safetensors written by `bonus-her train`")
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
    status.add_argument("--summary", action="store_true", help="only the counts and the time left, no line per training")
    for name, what in (("archive", "copy a run's finished trainings from results/RUN into validation/study/RUN"),
                       ("restore", "put the archived trainings of validation/study/RUN back into results/RUN")):
        command = commands.add_parser(name, help=what)
        command.add_argument("run", help="the run name (results/RUN)")
        command.add_argument("--root", type=Path, default=Path("."), help="the pipeline's working directory")
    mechanism = commands.add_parser(
        "mechanism", help="test config/mechanism.yaml's seven hypotheses on its four finished runs' seeds.csv")
    mechanism.add_argument("--root", type=Path, default=Path("."), help="the pipeline's working directory")
    mechanism.add_argument("--flips", type=_positive_int, default=9999,
                           help="random sign patterns per test beyond 13 seeds (exact below)")
    return parser


def _train(args: argparse.Namespace) -> None:
    from bonus_her.files.run_files import TrainOutputs
    from bonus_her.study.cells import Cell
    from bonus_her.study.config import load_config
    from bonus_her.study.layout import checkpoint_name
    from bonus_her.study.tasks import check_env_id
    from bonus_her.training.train import train_cell

    cell = Cell.parse(args.cell)
    config = load_config(args.config).with_overrides(episodes=args.episodes, env_id=args.env, device=args.device)
    check_env_id(config.env_id)
    checkpoint = (args.checkpoint_dir or args.out / ".checkpoint") / checkpoint_name(cell, args.seed, config)
    summary = train_cell(cell, config, args.seed, TrainOutputs.in_directory(args.out), checkpoint,
                         threads=args.threads, tensorboard=args.tensorboard, keep_finished=not args.force)
    if summary is None:
        print(f"{cell.label} seed {args.seed}: {args.out} already holds this finished training; nothing to do "
              "(--force trains it again)", file=sys.stderr)
        return
    print(
        f"{cell.label}: train_reward {summary['train_reward']:.3f} "
        f"train_success_rate {summary['train_success_rate']:.3f} in {summary['seconds']:.1f} s",
        file=sys.stderr,
    )


def check_evaluation_out(out: Path, model: Path) -> None:
    """The result file may replace an earlier result, never the model or anything else."""
    if out.is_dir():
        raise UserError(f"--out {str(out)!r} is a directory; pass the path of the JSON file to write")
    if out.exists() and model.exists() and out.resolve() == model.resolve():
        raise UserError(f"--out {str(out)!r} is the model file itself; pass another path for the result")
    if out.exists():
        try:
            earlier = json.loads(out.read_text())
            is_result = isinstance(earlier, dict) and {"test_success_rate", "successes"} <= set(earlier)
        except (OSError, UnicodeDecodeError, ValueError):
            is_result = False
        if not is_result:
            raise UserError(f"--out {str(out)!r} exists and is not an evaluation result; it is left alone: pass another path")


def _retrain_hint(model: Path) -> str:
    """The command that rebuilds a damaged model, from the train.json beside it when readable."""
    try:
        summary = json.loads((model.parent / "train.json").read_text())
        cell, seed = summary["cell"], summary["seed"]
    except (OSError, ValueError, KeyError, TypeError):
        return "retrain its cell with `bonus-her train ... --force`"
    return (f"retrain that cell: bonus-her train --cell {cell} --seed {seed} --out {model.parent} --force "
            "(and the --config it was trained with)")


def _evaluate(args: argparse.Namespace) -> None:
    from bonus_her.files.model import ModelFileError
    from bonus_her.training.evaluate import evaluate_to_file

    check_evaluation_out(args.out, args.model)
    try:
        result = evaluate_to_file(args.model, args.seed, args.episodes, args.out, args.threads, args.env)
    except ModelFileError as error:
        raise error.with_remedy(_retrain_hint(error.path)) from None
    print(
        f"{result['cell']} seed {args.seed}: test_reward {result['test_reward']:.3f} "
        f"test_success_rate {result['test_success_rate']:.3f} over {args.episodes} episodes",
        file=sys.stderr,
    )


def _status(args: argparse.Namespace) -> None:
    from bonus_her.study.status import print_status

    print_status(args.root, args.run, args.configfile, args.cores, summary=args.summary)


def _archive(args: argparse.Namespace) -> None:
    from bonus_her.study.archive import ARCHIVE, archive
    from bonus_her.study.integrity import MANIFEST

    count = archive(args.root, args.run)
    print(f"archived the new files of {count} finished training{'s' if count != 1 else ''} of results/{args.run} into "
          f"{ARCHIVE / args.run}, every archived file checked and listed in {ARCHIVE / args.run / MANIFEST} "
          "(commit them to keep them)", file=sys.stderr)


def _restore(args: argparse.Namespace) -> None:
    from bonus_her.study.archive import ARCHIVE, restore

    count = restore(args.root, args.run)
    print(f"restored {count} file{'s' if count != 1 else ''} of {ARCHIVE / args.run} into results/{args.run}; "
          "every file checked against its manifest; a dry run of its snakemake command now plans none of those "
          "trainings", file=sys.stderr)


def _mechanism(args: argparse.Namespace) -> None:
    import pandas as pd

    from bonus_her.analysis.mechanism import RUNS, hypothesis_tests, logit_table
    from bonus_her.common.frames import write_csv
    from bonus_her.study.layout import results_dir

    frames = {}
    for role, run in RUNS.items():
        path = args.root / results_dir(run) / "seeds.csv"
        if not path.is_file():
            raise UserError(f"{path} does not exist: run {run!r} has not been aggregated (its snakemake command is "
                            "in config/mechanism.yaml)")
        frames[role] = pd.read_csv(path)
    tests = hypothesis_tests(logit_table(frames), n_flips=args.flips)
    out = args.root / results_dir("mechanism") / "hypotheses.csv"
    write_csv(tests, out)
    print(tests.to_string(index=False, float_format=lambda value: f"{value:.3f}"))
    print(f"written to {out}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as stop:  # --help, or a usage error already printed in one line
        return int(stop.code or 0)
    handlers = {"train": _train, "evaluate": _evaluate, "status": _status, "archive": _archive, "restore": _restore,
                "mechanism": _mechanism}
    try:
        handlers[args.command](args)
    except UserError as error:
        print(f"bonus-her {args.command}: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"bonus-her {args.command}: error: {os_error_line(error)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"bonus-her {args.command}: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
