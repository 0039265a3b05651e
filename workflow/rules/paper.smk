rule tables:
    input:
        table=result("table.csv"),
        provenance=result("provenance.csv"),
        code=module_files(
            "report.latex", "report.pdf", "report.figure_specs", "analysis.aggregate"
        ),
    output:
        table=report(
            update(result("table.tex")),
            caption="../report/table_tex.rst",
            category="Results",
        ),
        experiments=update(result("experiments.tex")),
        run=update(result("run.tex")),
        provenance=update(result("provenance.tex")),
    log:
        result("logs/tables.log"),
    benchmark:
        result("benchmarks/tables.tsv")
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
        horizon=STUDY.training.horizon,
        agent={name: getattr(STUDY.training, name) for name in REPORTED_AGENT_SETTINGS},
    script:
        "../scripts/tables.py"


rule paper:
    input:
        report_tex="paper/report.tex",
        parts=[
            result(f"{name}.tex")
            for name in (
                "table",
                "experiments",
                "run",
                "provenance",
                "findings",
                *ANALYSES,
            )
        ],
        figures=[result(f"figures/{spec.name}") for spec in FIGURES],
        code=module_files("report.pdf"),
    output:
        report(
            update(result("paper.pdf")),
            caption="../report/paper.rst",
            category="Report",
        ),
    log:
        result("logs/paper.log"),
    benchmark:
        result("benchmarks/paper.tsv")
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        build_dir=result("paper_build"),
    script:
        "../scripts/paper.py"
