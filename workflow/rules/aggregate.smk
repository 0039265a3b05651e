# Reads and checks every run record before the tables are replaced: Snakemake deletes a
# job's outputs when it starts, so a bad record must stop a job of its own, not aggregate.
rule check_runs:
    input:
        runs=run_records(),
        code=module_files("analysis.results", "analysis.expected", "analysis.checker"),
    output:
        update(result("runs.checked.json")),
    log:
        result("logs/check_runs.log"),
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        # The (cell, training seed) of each run record, in run_records() order.
        runs=[[cell.label, seed] for cell in STUDY.cells for seed in STUDY.train_seeds],
        training=STUDY.training.to_dict(),
        test_seeds=STUDY.test_seeds,
        test_episodes=STUDY.test_episodes,
    script:
        "../scripts/check_runs.py"


rule aggregate:
    input:
        runs=run_records(),
        checked=result("runs.checked.json"),
        code=module_files(
            "analysis.aggregate",
            "analysis.stats",
            "analysis.results",
            "analysis.checker",
            "analysis.reward_check",
        ),
    output:
        table=report(
            update(result("table.csv")),
            caption="../report/table.rst",
            category="Results",
        ),
        curves=update(result("curves.csv")),
        evaluations=update(result("evaluations.csv")),
        seeds=report(
            update(result("seeds.csv")),
            caption="../report/seeds.rst",
            category="Results",
        ),
        stage_rewards=update(result("stage_rewards.csv")),
        timing=update(result("timing.csv")),
        provenance=update(result("provenance.csv")),
    log:
        result("logs/aggregate.log"),
    benchmark:
        result("benchmarks/aggregate.tsv")
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        # A sequential study's speed levels come from its first block alone, so that a later
        # block leaves the earlier looks' verdicts as they were taken.
        level_seeds=speed_level_seeds(),
    script:
        "../scripts/aggregate.py"


rule episode_example:
    input:
        model=example_model(),
        code=module_files("training.example"),
    output:
        update(result("episode_example.csv")),
    log:
        result("logs/episode_example.log"),
    benchmark:
        result("benchmarks/episode_example.tsv")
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


rule benchmark:
    input:
        curves=result("curves.csv"),
        code=module_files("analysis.benchmark"),
    output:
        report(
            update(result("benchmark.csv")),
            caption="../report/benchmark.rst",
            category="Results",
        ),
    log:
        result("logs/benchmark.log"),
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        published=STUDY.published_curve,
    script:
        "../scripts/benchmark.py"
