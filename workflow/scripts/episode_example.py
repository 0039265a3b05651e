from pathlib import Path

from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.training.example import write_episode_example

    write_episode_example(Path(snakemake.input.model[0]), snakemake.params.seed, Path(snakemake.output[0]))  # noqa: F821
