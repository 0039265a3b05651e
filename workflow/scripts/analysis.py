from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.report.analysis_tables import analyse
    from bonus_her.study.config import config_from_record

    analyse(dict(snakemake.input.items()), dict(snakemake.output.items()),  # noqa: F821
            config_from_record(snakemake.params.training), snakemake.params.design)  # noqa: F821
