from bonus_her.pipeline import run_paper

run_paper(snakemake)  # noqa: F821 - Snakemake provides `snakemake`
