rule evaluate:
    input:
        model=CELL_DIR + "/model.pt",
    output:
        CELL_DIR + "/eval/test-seed{test_seed}.json",
    params:
        episodes=STUDY.test_episodes,
    log:
        RESULTS + "/logs/evaluate/{cell}/seed{seed}-test{test_seed}.log",
    benchmark:
        RESULTS + "/benchmarks/evaluate/{cell}/seed{seed}-test{test_seed}.tsv"
    threads: STUDY.threads
    resources:
        mem_mb=RESOURCES.get("evaluate_mem_mb", 1000),
        runtime=RESOURCES.get("evaluate_runtime", 30),
    script:
        "../scripts/evaluate.py"
