from dataclasses import fields
from pathlib import Path

from bonus_her.common.jobs import logged_job

with logged_job(snakemake.log[0]) as log:  # noqa: F821 - Snakemake provides `snakemake`
    from bonus_her.files.run_files import TrainOutputs
    from bonus_her.study.cells import Cell
    from bonus_her.study.config import config_from_record
    from bonus_her.study.preset import Study
    from bonus_her.training.train import train_cell

    # Whether events are written is not a param: switching it must not retrain anything.
    events = snakemake.config.get("tensorboard", Study.tensorboard)  # noqa: F821
    train_cell(
        Cell.from_dirname(snakemake.wildcards.cell),  # noqa: F821
        config_from_record(snakemake.params.training),  # noqa: F821
        int(snakemake.wildcards.seed),  # noqa: F821
        TrainOutputs(**{field.name: Path(snakemake.output[field.name]) for field in fields(TrainOutputs)}),  # noqa: F821
        checkpoint=Path(snakemake.params.checkpoint),  # noqa: F821
        threads=snakemake.threads,  # noqa: F821
        log=log,
        tensorboard=Path(snakemake.params.tensorboard) if events else None,  # noqa: F821
    )
