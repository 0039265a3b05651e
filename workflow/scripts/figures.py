from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.report.figures import draw_figures

    draw_figures(dict(snakemake.input.items()), dict(snakemake.output.items()))  # noqa: F821
