from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.analysis.aggregate import aggregate_run

    aggregate_run(snakemake.input.runs, dict(snakemake.output.items()), snakemake.params.level_seeds)  # noqa: F821
