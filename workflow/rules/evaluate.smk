rule evaluate:
    input:
        model=f"{CELL_DIR}/model.safetensors",
    output:
        f"{CELL_DIR}/eval/test-seed{{test_seed}}.json",
    log:
        f"{RESULTS}/logs/evaluate/{{cell}}/seed{{seed}}-test{{test_seed}}.log",
    benchmark:
        f"{RESULTS}/benchmarks/evaluate/{{cell}}/seed{{seed}}-test{{test_seed}}.tsv"
    conda:
        "../../envs/bonus-her.yaml"
    threads: STUDY.threads
    resources:
        mem_mb=RESOURCES.get("evaluate_mem_mb", 1000),
        runtime=RESOURCES.get("evaluate_runtime", 30),
    params:
        episodes=STUDY.test_episodes,
    script:
        "../scripts/evaluate.py"
