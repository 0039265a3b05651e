rule tables:
    input:
        table=f"{RESULTS}/table.csv",
        code=module_file("latex"),
    output:
        table=report(
            f"{RESULTS}/table.tex",
            caption="../report/table_tex.rst",
            category="Results",
        ),
        experiments=f"{RESULTS}/experiments.tex",
        run=f"{RESULTS}/run.tex",
    log:
        f"{RESULTS}/logs/tables.log",
    benchmark:
        f"{RESULTS}/benchmarks/tables.tsv"
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    params:
        series=list(STUDY.series),
        run=STUDY.run,
        env_id=STUDY.training.env_id,
        train_episodes=STUDY.training.episodes,
        train_seeds=list(STUDY.train_seeds),
        test_seeds=list(STUDY.test_seeds),
        test_episodes=STUDY.test_episodes,
    script:
        "../scripts/tables.py"


rule paper:
    input:
        report_tex="paper/report.tex",
        table=f"{RESULTS}/table.tex",
        experiments=f"{RESULTS}/experiments.tex",
        run=f"{RESULTS}/run.tex",
        comparison=f"{RESULTS}/comparison.tex",
        claims=f"{RESULTS}/claims.tex",
        reward_check=f"{RESULTS}/reward_check.tex",
        figures=FIGURES,
    output:
        report(f"{RESULTS}/paper.pdf", caption="../report/paper.rst", category="Report"),
    log:
        f"{RESULTS}/logs/paper.log",
    benchmark:
        f"{RESULTS}/benchmarks/paper.tsv"
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        build_dir=f"{RESULTS}/paper_build",
    script:
        "../scripts/paper.py"
