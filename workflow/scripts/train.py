from bonus_her.pipeline import run_train

run_train(snakemake)  # noqa: F821 - Snakemake provides `snakemake`
