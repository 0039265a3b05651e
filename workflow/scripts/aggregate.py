from bonus_her.pipeline import run_aggregate

run_aggregate(snakemake)  # noqa: F821 - Snakemake provides `snakemake`
