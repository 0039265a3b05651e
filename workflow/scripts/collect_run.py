from pathlib import Path

from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.analysis.expected import StudyPlan
    from bonus_her.analysis.results import run_record, write_run_record
    from bonus_her.study.cells import Cell

    inputs, params = snakemake.input, snakemake.params  # noqa: F821
    record = run_record(
        Cell.from_dirname(snakemake.wildcards.cell),  # noqa: F821
        int(snakemake.wildcards.seed),  # noqa: F821
        summary=Path(inputs.summary),
        curve=Path(inputs.curve),
        model=Path(inputs.model),
        evaluations=dict(zip(params.test_seeds, map(Path, inputs.evaluations))),
        plan=StudyPlan.of(params.training, params.test_seeds, params.test_episodes),
    )
    write_run_record(record, Path(snakemake.output[0]))  # noqa: F821
