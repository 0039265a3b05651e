from pathlib import Path

from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.analysis.expected import StudyPlan
    from bonus_her.analysis.results import check_run_records
    from bonus_her.study.cells import Cell

    params = snakemake.params  # noqa: F821
    check_run_records(
        [(Path(path), Cell.parse(label), seed)
         for path, (label, seed) in zip(snakemake.input.runs, params.runs)],  # noqa: F821
        StudyPlan.of(params.training, params.test_seeds, params.test_episodes),
        Path(snakemake.output[0]),  # noqa: F821
    )
