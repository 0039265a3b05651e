rule aggregate:
    input:
        summaries=cell_seed_files("train.json"),
        curves=cell_seed_files("curve.csv"),
        evaluations=evaluation_files(),
    output:
        table=report(
            RESULTS + "/table.csv",
            caption="../report/table.rst",
            category="Results",
        ),
        curves=RESULTS + "/curves.csv",
        timing=RESULTS + "/timing.csv",
    params:
        cells=[cell.label for cell in STUDY.cells],
    log:
        RESULTS + "/logs/aggregate.log",
    benchmark:
        RESULTS + "/benchmarks/aggregate.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    script:
        "../scripts/aggregate.py"


rule episode_example:
    input:
        model=example_model(),
    output:
        RESULTS + "/episode_example.csv",
    params:
        seed=STUDY.test_seeds[0],
    log:
        RESULTS + "/logs/episode_example.log",
    benchmark:
        RESULTS + "/benchmarks/episode_example.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    script:
        "../scripts/episode_example.py"
