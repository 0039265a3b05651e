from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.report.analysis_tables import analyse
    from bonus_her.study.config import TrainConfig

    analyse(dict(snakemake.input.items()), dict(snakemake.output.items()),  # noqa: F821
            TrainConfig(**snakemake.params.training), snakemake.params.design)  # noqa: F821
