rule figures:
    input:
        table=RESULTS + "/table.csv",
        curves=RESULTS + "/curves.csv",
        example=RESULTS + "/episode_example.csv",
        # The plotting code is an input, so editing it redraws the figures (and only them).
        code=PLOTTING_CODE,
    output:
        [
            report(path, caption="../report/figure.rst", category="Figures")
            for path in FIGURES
        ],
    log:
        RESULTS + "/logs/figures.log",
    benchmark:
        RESULTS + "/benchmarks/figures.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/figures.py"
