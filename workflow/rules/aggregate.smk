rule aggregate:
    input:
        summaries=cell_seed_files("train.json"),
        curves=cell_seed_files("curve.csv"),
        evaluations=evaluation_files(),
    output:
        table=report(
            f"{RESULTS}/table.csv",
            caption="../report/table.rst",
            category="Results",
        ),
        curves=f"{RESULTS}/curves.csv",
        evaluations=f"{RESULTS}/evaluations.csv",
        seeds=report(
            f"{RESULTS}/seeds.csv",
            caption="../report/seeds.rst",
            category="Results",
        ),
        stage_rewards=f"{RESULTS}/stage_rewards.csv",
        timing=f"{RESULTS}/timing.csv",
    log:
        f"{RESULTS}/logs/aggregate.log",
    benchmark:
        f"{RESULTS}/benchmarks/aggregate.tsv"
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        cells=[cell.label for cell in STUDY.cells],
    script:
        "../scripts/aggregate.py"


rule episode_example:
    input:
        model=example_model(),
    output:
        f"{RESULTS}/episode_example.csv",
    log:
        f"{RESULTS}/logs/episode_example.log",
    benchmark:
        f"{RESULTS}/benchmarks/episode_example.tsv"
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        seed=STUDY.test_seeds[0],
    script:
        "../scripts/episode_example.py"
