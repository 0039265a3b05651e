# bonus-her: random bonus rewards in DDPG + HER, from the grid of cells to the paper PDF.
#   snakemake --cores 2                                  the paper's 76-cell experiment
#   snakemake --cores 2 --configfile config/quick.yaml   the quick preset (its time: docs/CLUSTER.md)


configfile: "config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/train.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/aggregate.smk"
include: "workflow/rules/analysis.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/paper.smk"


localrules:
    all,


rule all:
    default_target: True
    input:
        final_outputs(),


onstart:
    # Checked when jobs are about to run (not in a dry run), before any of them fails on it.
    if blocked := unwritable_results():
        sys.exit(f"bonus-her: {unwritable_line(blocked)}")


onsuccess:
    print(f"bonus-her: {finished_line()}", file=sys.stderr)
