from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.report.pdf import build_report

    inputs = snakemake.input  # noqa: F821
    build_report(inputs.report_tex, inputs.parts, inputs.figures, snakemake.params.build_dir, snakemake.output[0])  # noqa: F821
