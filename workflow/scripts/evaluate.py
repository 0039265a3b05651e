from pathlib import Path

from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]):  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.analysis.results import retrain_hint
    from bonus_her.files.model import ModelFileError, ModelIdentity
    from bonus_her.study.cells import Cell
    from bonus_her.training.evaluate import evaluate_to_file

    wildcards = snakemake.wildcards  # noqa: F821
    try:
        evaluate_to_file(
            Path(snakemake.input.model),  # noqa: F821
            int(wildcards.test_seed),
            snakemake.params.episodes,  # noqa: F821
            Path(snakemake.output[0]),  # noqa: F821
            threads=snakemake.threads,  # noqa: F821
            # The model must be the training of this folder's cell and seed, with the study's settings.
            trained_as=ModelIdentity(Cell.from_dirname(wildcards.cell), int(wildcards.seed),
                                     snakemake.params.settings_sha256),  # noqa: F821
        )
    except ModelFileError as error:
        raise error.with_remedy(retrain_hint(error.path)) from None
