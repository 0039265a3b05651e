from bonus_her.pipeline import run_episode_example

run_episode_example(snakemake)  # noqa: F821 - Snakemake provides `snakemake`
