from bonus_her.pipeline import run_analysis

run_analysis(snakemake)  # noqa: F821 - Snakemake provides `snakemake`
