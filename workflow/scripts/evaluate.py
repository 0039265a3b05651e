from pathlib import Path

from bonus_her.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.evaluate import evaluate_to_file
    from bonus_her.model import ModelFileError
    from bonus_her.results import retrain_hint

    try:
        evaluate_to_file(
            Path(snakemake.input.model),  # noqa: F821
            int(snakemake.wildcards.test_seed),  # noqa: F821
            snakemake.params.episodes,  # noqa: F821
            Path(snakemake.output[0]),  # noqa: F821
            threads=snakemake.threads,  # noqa: F821
        )
    except ModelFileError as error:
        raise error.with_remedy(retrain_hint(error.path)) from None
