rule tables:
    input:
        table=RESULTS + "/table.csv",
        code=LATEX_CODE,
    output:
        table=report(
            RESULTS + "/table.tex",
            caption="../report/table_tex.rst",
            category="Results",
        ),
        experiments=RESULTS + "/experiments.tex",
        run=RESULTS + "/run.tex",
    params:
        series=list(STUDY.series),
        run=STUDY.run,
        env_id=STUDY.training.env_id,
        train_episodes=STUDY.training.episodes,
        train_seeds=list(STUDY.train_seeds),
        test_seeds=list(STUDY.test_seeds),
        test_episodes=STUDY.test_episodes,
    log:
        RESULTS + "/logs/tables.log",
    benchmark:
        RESULTS + "/benchmarks/tables.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    script:
        "../scripts/tables.py"


rule paper:
    input:
        report_tex="paper/report.tex",
        table=RESULTS + "/table.tex",
        experiments=RESULTS + "/experiments.tex",
        run=RESULTS + "/run.tex",
        figures=FIGURES,
    output:
        report(RESULTS + "/paper.pdf", caption="../report/paper.rst", category="Report"),
    params:
        build_dir=RESULTS + "/paper_build",
    log:
        RESULTS + "/logs/paper.log",
    benchmark:
        RESULTS + "/benchmarks/paper.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    script:
        "../scripts/paper.py"
