from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.report.analysis_tables import analyse

    analyse(dict(snakemake.input.items()), dict(snakemake.output.items()), snakemake.params.design)  # noqa: F821
