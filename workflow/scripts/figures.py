from bonus_her.pipeline import run_figures

run_figures(snakemake)  # noqa: F821 - Snakemake provides `snakemake`
