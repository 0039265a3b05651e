from pathlib import Path

from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.analysis.benchmark import write_benchmark

    write_benchmark(Path(snakemake.input.curves), snakemake.params.published, Path(snakemake.output[0]))  # noqa: F821
