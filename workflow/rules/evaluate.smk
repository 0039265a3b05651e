rule evaluate:
    input:
        model=result(layout.MODEL),
    output:
        update(result(layout.EVALUATION)),
    log:
        result("logs/evaluate/{cell}/seed{seed}-test{test_seed}.log"),
    benchmark:
        result("benchmarks/evaluate/{cell}/seed{seed}-test{test_seed}.tsv")
    group:
        "cell"
    conda:
        "../../envs/bonus-her.yaml"
    threads: STUDY.threads
    resources:
        mem_mb=STUDY.resources.evaluate_mem_mb,
        runtime=STUDY.resources.evaluate_runtime,
    params:
        episodes=STUDY.test_episodes,
        settings_sha256=STUDY.training.sha256(),
    script:
        "../scripts/evaluate.py"


# Checks one training seed's files and condenses them, so that a damaged one stops here,
# naming itself, before the run's tables are deleted for rewriting.
rule collect_run:
    input:
        summary=result(layout.SUMMARY),
        curve=result(layout.CURVE),
        model=result(layout.MODEL),
        evaluations=evaluations_of_run,
        code=module_files("analysis.results", "analysis.expected", "analysis.checker"),
    output:
        update(result(layout.RUN_RECORD)),
    log:
        result("logs/collect_run/{cell}/seed{seed}.log"),
    group:
        "cell"
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    # Its own small request: the default would add its minutes to the cell's SLURM job.
    resources:
        mem_mb=500,
        runtime=5,
    params:
        training=STUDY.training.to_dict(),
        test_seeds=STUDY.test_seeds,
        test_episodes=STUDY.test_episodes,
    script:
        "../scripts/collect_run.py"
