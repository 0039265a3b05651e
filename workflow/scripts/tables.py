from bonus_her.pipeline import run_tables

run_tables(snakemake)  # noqa: F821 - Snakemake provides `snakemake`
