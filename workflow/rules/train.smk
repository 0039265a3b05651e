rule train:
    output:
        model=report(
            f"{CELL_DIR}/model.safetensors",
            caption="../report/model.rst",
            category="Cells",
            subcategory="{cell}",
        ),
        curve=f"{CELL_DIR}/curve.csv",
        summary=f"{CELL_DIR}/train.json",
        timing=f"{CELL_DIR}/timing.csv",
    log:
        f"{RESULTS}/logs/train/{{cell}}/seed{{seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/train/{{cell}}/seed{{seed}}.tsv"
    conda:
        "../../envs/bonus-her.yaml"
    threads: STUDY.threads
    resources:
        mem_mb=RESOURCES.get("train_mem_mb", 3000),
        runtime=RESOURCES.get("train_runtime", 600),
        gpu=train_gpus(),
    params:
        # Every training setting is a param, so changing any of them retrains every cell.
        training=STUDY.training.to_dict(),
        checkpoint_dir=str(checkpoint_dir(RESULTS)),
    script:
        "../scripts/train.py"
