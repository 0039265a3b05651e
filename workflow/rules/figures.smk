rule figures:
    input:
        **figure_inputs(),
        # The plotting code is an input, so editing it redraws the figures (and only them).
        code=module_files(
            "report.figures",
            "report.figures_results",
            "report.figures_curves",
            "report.figures_checks",
            "report.figures_scatter",
            "report.figure_style",
            "report.figure_specs",
        ),
    output:
        **figure_outputs(),
    log:
        result("logs/figures.log"),
    benchmark:
        result("benchmarks/figures.tsv")
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/figures.py"
