# Snakemake 9 profile: bonus-her on SLURM. The train, evaluate and collect_run jobs of one
# (cell, training seed) form the Snakemake group `cell` and go out as ONE SLURM job; every
# other job (check_runs, aggregate, analysis, figures, tables, paper) is a SLURM job of its own.
#
#   snakemake --profile profiles/slurm                       # paper budget
#   snakemake --profile profiles/slurm --configfile config/quick.yaml
#
# Needs snakemake-executor-plugin-slurm (tested: plugin 2.8.0, Snakemake 9.27.1,
# SLURM 22.05). Run it on a login node inside tmux/screen: this snakemake process
# submits the jobs and polls them until the workflow is done. The command line
# overrides this file (e.g. `--jobs 20`).
#
# Memory, time limit and threads of `train` and `evaluate` come from the
# workflow config (`resources: train_mem_mb / train_runtime / evaluate_*`, and
# `threads`), sized per budget: the paper budget asks 3000 MB and 600 min per
# training (one cell is ~6.5 core-hours in fp32 on this project's 2-core Xeon VM,
# README 'Reproducing the full paper'), the quick budget 15 min. Change them in your config
# file. `set-resources` below would OVERRIDE them for every budget, so use it only for what
# the config cannot say. What each SLURM job then asks for (a cell's job: its training,
# evaluations and collect_run one after another, in the memory of the largest):
# docs/CLUSTER.md, 'What each SLURM job asks for'.
# `cores` below is the CPUs of each SLURM job: keep it equal to the config's `threads` (1 by
# default). Snakemake fits a cell's jobs into that width, so it runs the evaluations one
# after another on the one CPU the training used; a larger value would request CPUs for
# evaluations side by side that the training never uses, a smaller one caps `threads`.
# The disk a training needs (`disk_mb`,
# its checkpoint twice over while it is replaced: ~0.7 GB at the paper budget) is computed by
# the workflow from the settings; the plugin does not pass it to sbatch, so it matters only
# where a site maps it (e.g. to --tmp) or to Snakemake's own scheduling.
#
# WHAT TO CHANGE FOR YOUR SITE
#  1. Partition: replace `main` below with your partition (`sinfo -s`).
#  2. Account: most clusters need one. Delete `slurm-no-account: true` and add
#     `slurm_account: <account>` under default-resources
#     (`sacctmgr show assoc user=$USER format=account` lists yours).
#  3. Status polling: without slurmdbd (`sacct` fails) keep
#     `slurm-status-command: squeue`, otherwise the plugin polls sacct forever.
#     squeue sees finished jobs only for MinJobAge seconds
#     (`scontrol show config | grep MinJobAge`): it must be >= 3 x
#     slurm-init-seconds-before-status-checks, or the plugin switches back to sacct.
#     If `sacct` works at your site, you may delete both lines (default: sacct,
#     first check after 40 s).
#  4. GPUs: set `training: {device: cuda}` in the config: `train` then requests
#     the `gpu` resource (1), which the plugin turns into `sbatch --gpus=1`.
#     Send the cells to your GPU partition: a cell's train, evaluate and collect_run
#     jobs are ONE SLURM job, so all three name the partition (Snakemake refuses a
#     group whose jobs ask for different ones). Add under `set-resources:` below:
#         set-resources:
#           train:
#             slurm_partition: gpu
#           evaluate:
#             slurm_partition: gpu
#           collect_run:
#             slurm_partition: gpu
#     The later rules keep `default-resources`' partition.
#     Sites that want GRES syntax instead use `gres: "gpu:1"` (then set the
#     config so that `gpu` is 0, not both); `gpu_model: a100` gives --gpus=a100:1.
#  5. Slow compute nodes: raise `resources: train_runtime` in the config; or
#     here, e.g. `train: {runtime: "900 * attempt"}` (minutes; the retry after a
#     TIMEOUT gets twice as long) -- this overrides the config for all budgets.
#  6. Shared filesystem: raise `latency-wait` if outputs written on compute
#     nodes appear late on the login node.
#
# Logs: each SLURM job writes <workdir>/.snakemake/slurm_logs/rule_<rule>/<wildcards>/<jobid>.log;
# logs of successful jobs are deleted, failed ones kept (add
# `slurm-keep-successful-logs: true` to keep all). Rule `log:` files as usual.

executor: slurm
jobs: 100                  # max. jobs queued/running at once
cores: 1                   # CPUs of each SLURM job: the config's `threads` (see top)
retries: 1                 # resubmit a failed job once, then give up
rerun-incomplete: true
keep-going: true           # a failed cell does not stop the other cells
latency-wait: 60           # seconds to wait for outputs to show up on the shared FS
printshellcmds: true

# --- snakemake-executor-plugin-slurm ---
slurm-no-account: true                        # no accounts here; see 2.
slurm-status-command: squeue                  # no slurmdbd -> no sacct; see 3.
slurm-init-seconds-before-status-checks: 1    # first status check 1 s after submission

default-resources:
  slurm_partition: main    # see 1.
  mem_mb: 1000             # rules without their own value
  runtime: 30              # minutes

set-resources:
  # train / evaluate: sized by the config (see top); site overrides go here, e.g.
  # train:
  #   runtime: 900
  # and a GPU partition for the three rules of a cell (see 4.).
  aggregate:
    mem_mb: 2000
    runtime: 30
  figures:
    mem_mb: 2000
    runtime: 30
  paper:
    mem_mb: 2000
    runtime: 30
