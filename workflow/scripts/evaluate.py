from pathlib import Path

from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.analysis.results import retrain_hint
    from bonus_her.files.model import ModelFileError
    from bonus_her.training.evaluate import evaluate_to_file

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
