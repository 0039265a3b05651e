from pathlib import Path

from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.analysis.results import check_run_records

    check_run_records(snakemake.input.runs, Path(snakemake.output[0]))  # noqa: F821
