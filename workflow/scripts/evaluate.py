from bonus_her.pipeline import run_evaluate

run_evaluate(snakemake)  # noqa: F821 - Snakemake provides `snakemake`
