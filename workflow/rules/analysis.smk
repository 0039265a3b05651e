rule analysis:
    input:
        table=result("table.csv"),
        seeds=result("seeds.csv"),
        stage_rewards=result("stage_rewards.csv"),
        code=module_files(
            "report.analysis_tables",
            "analysis.compare",
            "analysis.claims",
            "analysis.claim_tests",
            "analysis.claim_data",
            "analysis.sequential",
            "analysis.reward_check",
            "analysis.stats",
            "report.latex",
            "report.findings",
        ),
    output:
        comparison=report(
            update(result("comparison.csv")),
            caption="../report/comparison.rst",
            category="Analysis",
        ),
        comparison_tex=update(result("comparison.tex")),
        claims=report(
            update(result("claims.csv")),
            caption="../report/claims.rst",
            category="Analysis",
        ),
        claims_tex=update(result("claims.tex")),
        reward_check=report(
            update(result("reward_check.csv")),
            caption="../report/reward_check.rst",
            category="Analysis",
        ),
        reward_check_tex=update(result("reward_check.tex")),
        # The Results section's opening: what the run found (bonus_her.report.findings).
        findings_tex=update(result("findings.tex")),
    log:
        result("logs/analysis.log"),
    benchmark:
        result("benchmarks/analysis.tsv")
    conda:
        "../../envs/bonus-her.yaml"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        # The sequential design decides at which level each look's claims are tested.
        design=analysis_design(),
        # The reward check bounds how often one rollout step is replayed from the schedule.
        training=STUDY.training.to_dict(),
    script:
        "../scripts/analysis.py"
