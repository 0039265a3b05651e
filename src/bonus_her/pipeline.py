"""What the Snakemake `script:` files call: one function per rule, plus logging to the rule's log.

Each function imports what its rule needs, so a train or evaluate job, of which a grid has
hundreds, does not pay for importing the plotting and LaTeX stack.
"""

from __future__ import annotations

import contextlib
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TextIO

from bonus_her.study import Study, load_study


@contextlib.contextmanager
def job_log(smk) -> Iterator[TextIO]:
    """Send the job's stdout and stderr (warnings, progress lines, errors) to its log file."""
    Path(smk.log[0]).parent.mkdir(parents=True, exist_ok=True)
    with open(smk.log[0], "w") as log, contextlib.redirect_stderr(log), contextlib.redirect_stdout(log):
        yield log


def study_of(smk) -> Study:
    return load_study(smk.config, Path(smk.scriptdir).parent / "schemas" / "config.schema.yaml")


def run_train(smk) -> None:
    from bonus_her.cells import Cell
    from bonus_her.config import config_from_mapping
    from bonus_her.train import train_cell

    with job_log(smk) as log:
        train_cell(
            Cell.from_dirname(smk.wildcards.cell),
            config_from_mapping(smk.params.training),
            int(smk.wildcards.seed),
            out_dir=Path(smk.output.model).parent,
            checkpoint_dir=Path(smk.params.checkpoint_dir),
            threads=smk.threads,
            log=log,
        )


def run_evaluate(smk) -> None:
    from bonus_her.atomic import write_json_atomic
    from bonus_her.evaluate import evaluate_model

    with job_log(smk):
        result = evaluate_model(Path(smk.input.model), int(smk.wildcards.test_seed), smk.params.episodes, threads=smk.threads)
        write_json_atomic(Path(smk.output[0]), result)
        print(f"test_reward {result['test_reward']:.3f} test_success_rate {result['test_success_rate']:.3f}")


def run_aggregate(smk) -> None:
    from bonus_her import aggregate

    with job_log(smk):
        study = study_of(smk)
        results = Path(smk.output.table).parent
        summaries = aggregate.read_summaries(study, results)
        curves = aggregate.collect_curves(study, results)
        evaluations = aggregate.collect_evaluations(study, results)
        seeds = aggregate.build_seeds(study, summaries, curves, evaluations)
        aggregate.write_csv(curves, Path(smk.output.curves))
        aggregate.write_csv(evaluations, Path(smk.output.evaluations))
        aggregate.write_csv(seeds, Path(smk.output.seeds))
        aggregate.write_csv(aggregate.collect_stage_rewards(study, summaries), Path(smk.output.stage_rewards))
        aggregate.write_csv(aggregate.build_table(study, summaries, seeds, evaluations), Path(smk.output.table))
        aggregate.write_csv(aggregate.collect_timing(study, summaries), Path(smk.output.timing))


def run_analysis(smk) -> None:
    """Paper vs reproduction, the abstract's claims, and the analytic check of the bonus rule."""
    import pandas as pd

    from bonus_her import latex
    from bonus_her.aggregate import write_csv
    from bonus_her.claims import check_claims
    from bonus_her.compare import build_comparison, protocol_differences
    from bonus_her.reward_check import build_reward_check

    with job_log(smk):
        table, seeds = pd.read_csv(smk.input.table), pd.read_csv(smk.input.seeds)
        comparison = build_comparison(table, seeds)
        claims = check_claims(seeds, pd.read_csv(smk.input.curves))
        check = build_reward_check(pd.read_csv(smk.input.stage_rewards))
        differences = protocol_differences(table)
        for frame, name, render in (
            (comparison, "comparison", lambda frame: latex.render_comparison_table(frame, differences)),
            (claims, "claims", latex.render_claims_table),
            (check, "reward_check", latex.render_reward_check_table),
        ):
            write_csv(frame, Path(getattr(smk.output, name)))
            latex.write_tex(render(frame), Path(getattr(smk.output, f"{name}_tex")))
        flagged = check[check["flagged"]]
        print(f"reward check: {len(flagged)} of {len(check)} rows (cell, source, goal, stage) flagged")


def run_episode_example(smk) -> None:
    from bonus_her.aggregate import write_csv
    from bonus_her.example import episode_example

    with job_log(smk):
        write_csv(episode_example(Path(smk.input.model), smk.params.seed), Path(smk.output[0]))


def run_figures(smk) -> None:
    import pandas as pd

    from bonus_her import figures

    with job_log(smk):
        outdir = Path(smk.output[0]).parent
        table = pd.read_csv(smk.input.table)
        figures.make_all(table, pd.read_csv(smk.input.curves), pd.read_csv(smk.input.example), outdir)
        figures.make_extra(table, pd.read_csv(smk.input.reward_check), outdir)


def run_macros(params: Any) -> str:
    """run.tex: what was run, for the report's text."""
    from bonus_her import latex

    values = {
        "RunName": params.run,
        "EnvId": params.env_id,
        "TrainEpisodes": f"{params.train_episodes:,}",
        "TrainSeeds": ", ".join(map(str, params.train_seeds)),
        "TestSeeds": ", ".join(map(str, params.test_seeds)),
        "TestEpisodes": f"{params.test_episodes:,}",
        "CellCount": str(sum(len(entry["probabilities"]) for entry in params.series)),
    }
    return "".join(f"\\newcommand{{\\{name}}}{{{latex.tex_escape(value)}}}\n" for name, value in values.items())


def run_tables(smk) -> None:
    import pandas as pd

    from bonus_her import latex

    with job_log(smk):
        table = pd.read_csv(smk.input.table)
        latex.write_tex(latex.render_results_table(table), Path(smk.output.table))
        latex.write_tex(latex.render_experiments_table(smk.params.series), Path(smk.output.experiments))
        latex.write_tex(run_macros(smk.params), Path(smk.output.run))


def run_paper(smk) -> None:
    from bonus_her import latex

    with job_log(smk):
        build = Path(smk.params.build_dir)
        if build.exists():
            shutil.rmtree(build)
        (build / "figures").mkdir(parents=True)
        for name in ("table", "experiments", "run", "comparison", "claims", "reward_check"):
            shutil.copy(getattr(smk.input, name), build)
        for path in smk.input.figures:
            shutil.copy(path, build / "figures")
        latex.build_pdf(Path(smk.input.report_tex), build, Path(smk.output[0]))
        print(f"built {smk.output[0]}", file=sys.stderr)
