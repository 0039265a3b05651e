rule figures:
    input:
        table=f"{RESULTS}/table.csv",
        curves=f"{RESULTS}/curves.csv",
        example=f"{RESULTS}/episode_example.csv",
        reward_check=f"{RESULTS}/reward_check.csv",
        # The plotting code is an input, so editing it redraws the figures (and only them).
        code=module_file("figures"),
    output:
        [
            report(path, caption=figure_caption(path), category="Figures")
            for path in FIGURES
        ],
    log:
        f"{RESULTS}/logs/figures.log",
    benchmark:
        f"{RESULTS}/benchmarks/figures.tsv"
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/figures.py"
