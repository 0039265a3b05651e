rule train:
    output:
        model=report(
            CELL_DIR + "/model.pt",
            caption="../report/model.rst",
            category="Cells",
            subcategory="{cell}",
        ),
        curve=CELL_DIR + "/curve.csv",
        summary=CELL_DIR + "/train.json",
        timing=CELL_DIR + "/timing.csv",
    params:
        # Every training setting is a param, so changing any of them retrains every cell.
        training=STUDY.training.to_dict(),
        checkpoint_dir=str(checkpoint_dir(RESULTS)),
    log:
        RESULTS + "/logs/train/{cell}/seed{seed}.log",
    benchmark:
        RESULTS + "/benchmarks/train/{cell}/seed{seed}.tsv"
    threads: STUDY.threads
    resources:
        mem_mb=RESOURCES.get("train_mem_mb", 3000),
        runtime=RESOURCES.get("train_runtime", 600),
        gpu=train_gpus(),
    script:
        "../scripts/train.py"
