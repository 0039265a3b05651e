"""Builds validation/benchmark/: the committed learning benchmark, from the trainings' files.

For each task it copies every seed's curve.csv and train.json, and writes benchmark.csv and
benchmark.pdf with the package's own functions (bonus_her.analysis.benchmark.benchmark_table and
bonus_her.report.figures_curves.plot_benchmark, the same ones the pipeline's benchmark presets run).
Then it writes, per task investigated, comparison.csv and .pdf (and .png) for FetchPush and
comparison-slide.* for FetchSlide: every curve of the investigation per epoch: this trainer
(Xavier initialisation, baselines'), this trainer with PyTorch's default initialisation
(validation/init_ablation.py), this trainer with bf16 updates (FetchPush), the PyTorch port
run here on -v4 (its log), and the published median. Run from the repository root:

    .venv/bin/python validation/make_benchmark.py RUNS_DIR

RUNS_DIR holds <task>/seed<S>/ training directories (bonus-her train --out), with tasks
push, push-bf16, slide, init-ablation (FetchPush), slide-init-ablation, and the port's logs
port/seed<S>.log (FetchPush) and port-slide/seed<S>.log.
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import pandas as pd
from matplotlib.figure import Figure

from bonus_her.analysis.benchmark import benchmark_table, largest_gap
from bonus_her.common.atomic import write_atomic, write_bytes_atomic
from bonus_her.common.frames import write_csv
from bonus_her.report.figure_style import PDF_METADATA, STYLE
from bonus_her.report.figures_curves import plot_benchmark

TASKS = {"push": "her-pytorch/FetchPush-v1", "push-bf16": "her-pytorch/FetchPush-v1",
         "slide": "her-pytorch/FetchSlide-v1"}
ABLATIONS = ("init-ablation", "slide-init-ablation")
PORT_LOGS = ("port", "port-slide")


@dataclass(frozen=True)
class Comparison:
    """One task's investigation: the trainer's runs, its ablations (folder: label) and the port's logs."""

    task: str
    title: str
    ablations: dict[str, str]
    port_logs: str
    out: str


COMPARISONS = (
    Comparison("push", "FetchPush: where the curves part", {"init-ablation": "default_init", "push-bf16": "bf16"},
               "port", "comparison"),
    Comparison("slide", "FetchSlide: where the curves part", {"slide-init-ablation": "default_init"},
               "port-slide", "comparison-slide"),
)
OUT = Path(__file__).resolve().parent / "benchmark"


def finished_runs(directory: Path) -> list[Path]:
    """The seed directories of finished trainings (a running one has no curve.csv yet)."""
    return [path for path in sorted(directory.glob("seed*")) if (path / "curve.csv").exists()]


def curves_of(directory: Path) -> pd.DataFrame:
    frames = []
    for seed_dir in finished_runs(directory):
        curve = pd.read_csv(seed_dir / "curve.csv")
        curve.insert(0, "train_seed", int(seed_dir.name.removeprefix("seed")))
        curve.insert(0, "cell", "100:0:REF")
        frames.append(curve)
    return pd.concat(frames, ignore_index=True)


def copy_runs(source: Path, target: Path) -> None:
    for seed_dir in finished_runs(source):
        (target / seed_dir.name).mkdir(parents=True, exist_ok=True)
        for name in ("curve.csv", "train.json", "timing.csv"):
            if (seed_dir / name).exists():
                write_bytes_atomic(target / seed_dir.name / name, (seed_dir / name).read_bytes())


def port_curve(log: Path) -> pd.DataFrame:
    """The port prints 'epoch is: E, eval success rate is: S' after epoch E (0-based)."""
    points = re.findall(r"epoch is: (\d+), eval success rate is: ([0-9.]+)", log.read_text())
    return pd.DataFrame({"epochs_trained": [int(e) + 1 for e, _ in points], "port": [float(s) for _, s in points]})


def comparison(runs: Path, investigation: Comparison) -> pd.DataFrame:
    published = TASKS[investigation.task]
    ours = benchmark_table(curves_of(runs / investigation.task), published)
    table = ours[["epochs_trained", "median", "low", "high", "published"]].rename(
        columns={"median": "xavier_median", "low": "xavier_low", "high": "xavier_high"})
    for task, label in investigation.ablations.items():
        if (runs / task).exists() and finished_runs(runs / task):
            other = benchmark_table(curves_of(runs / task), published)
            table = table.merge(other[["epochs_trained", "median", "low", "high"]].rename(
                columns={"median": f"{label}_median", "low": f"{label}_low", "high": f"{label}_high"}),
                on="epochs_trained", how="left")
    for log in sorted((runs / investigation.port_logs).glob("seed*.log")):
        table = table.merge(port_curve(log).rename(columns={"port": f"port_{log.stem}"}), on="epochs_trained",
                            how="left")
    return table


def plot_comparison(table: pd.DataFrame, path: Path, title: str) -> None:
    with matplotlib.rc_context(STYLE):
        figure = Figure(figsize=(4.6, 3.0), layout="constrained")
        axes = figure.subplots()
        epochs = table["epochs_trained"]
        axes.fill_between(epochs, table["xavier_low"], table["xavier_high"], color="#4c72b0", alpha=0.2, linewidth=0)
        axes.plot(epochs, table["xavier_median"], color="#4c72b0", label="this trainer (Xavier init, as baselines)")
        for label, color, text in (("default_init", "#dd8452", "this trainer, PyTorch default init"),
                                   ("bf16", "#8172b3", "this trainer, bf16 updates")):
            if f"{label}_median" in table:
                rows = table.dropna(subset=[f"{label}_median"])
                axes.fill_between(rows["epochs_trained"], rows[f"{label}_low"], rows[f"{label}_high"],
                                  color=color, alpha=0.2, linewidth=0)
                axes.plot(rows["epochs_trained"], rows[f"{label}_median"], color=color, label=text)
        for column in [name for name in table if name.startswith("port_")]:
            rows = table.dropna(subset=[column])
            axes.plot(rows["epochs_trained"], rows[column], color="#55a868", marker=".",
                      label=f"PyTorch port on -v4, {column.removeprefix('port_')}")
        published = table.dropna(subset=["published"])
        axes.plot(published["epochs_trained"], published["published"], color="black", linestyle="--", marker="o",
                  markersize=3, label="published median (port, -v1)")
        axes.set_xlabel("epochs trained (800 episodes each)")
        axes.set_ylabel("test success rate")
        axes.set_title(title)
        axes.legend(loc="upper left", frameon=False)  # the curves rise to the right
        write_atomic(path, lambda file: figure.savefig(file, format="pdf", metadata=PDF_METADATA), mode="wb")
        # A PNG beside it for the README, which cannot show a PDF inline.
        write_atomic(path.with_suffix(".png"), lambda file: figure.savefig(file, format="png", dpi=160), mode="wb")


def main(runs: Path) -> None:
    OUT.mkdir(exist_ok=True)
    for task, name in TASKS.items():
        if not (runs / task).exists() or not finished_runs(runs / task):
            continue
        target = OUT / task
        copy_runs(runs / task, target)
        table = benchmark_table(curves_of(runs / task), name)
        write_csv(table, target / "benchmark.csv")
        plot_benchmark(table, target / "benchmark.pdf")
        last = int(table["epochs_trained"].max())
        print(f"{task}: {table['seeds'].max()} seeds, {last} epochs; largest gap to the published median at "
              f"epochs 10-20: {largest_gap(table, 10, 20):.3f}, at epochs 10-{last}: {largest_gap(table, 10, last):.3f}")
    for task in ABLATIONS:
        if (runs / task).exists() and finished_runs(runs / task):
            copy_runs(runs / task, OUT / task)
    for folder in PORT_LOGS:
        for log in sorted((runs / folder).glob("seed*.log")):
            (OUT / folder).mkdir(exist_ok=True)
            write_bytes_atomic(OUT / folder / log.name, log.read_bytes())
    for investigation in COMPARISONS:
        if not (runs / investigation.task).exists() or not finished_runs(runs / investigation.task):
            continue
        table = comparison(runs, investigation)
        write_csv(table, OUT / f"{investigation.out}.csv")
        plot_comparison(table, OUT / f"{investigation.out}.pdf", investigation.title)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
