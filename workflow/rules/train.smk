rule train:
    output:
        model=update(result(layout.MODEL)),
        curve=update(result(layout.CURVE)),
        summary=update(result(layout.SUMMARY)),
        timing=update(result(layout.TIMING)),
    log:
        result("logs/train/{cell}/seed{seed}.log"),
    benchmark:
        result(layout.TRAIN_BENCHMARK)
    group:
        "cell"
    conda:
        "../../envs/bonus-her.yaml"
    threads: STUDY.threads
    resources:
        mem_mb=STUDY.resources.train_mem_mb,
        runtime=STUDY.resources.train_runtime,
        gpu=train_gpus(),
        disk_mb=train_disk_mb(),
    params:
        # Every training setting is a param: a changed one would retrain every cell, so
        # common.smk stops first (README, "Partial reruns and caching").
        training=STUDY.training.to_dict(),
        checkpoint=checkpoint_of,
        # Not a rerun trigger in effect: the path never changes, and whether events are
        # written (config `tensorboard`) is read by the job itself.
        tensorboard=result(layout.TENSORBOARD),
    script:
        "../scripts/train.py"
