# Snakemake 9 profile: run every job of bonus-her as its own SLURM job.
#
#   snakemake --profile profiles/slurm
#
# Needs snakemake-executor-plugin-slurm (tested with 2.8.0, Snakemake 9.27.1,
# SLURM 22.05). Run it on a login node, inside tmux/screen: the snakemake process
# submits the jobs and polls them until the workflow is done. Anything given on
# the command line overrides this file, e.g. `--jobs 20`.
#
# WHAT TO CHANGE FOR YOUR SITE
#  1. Partition: replace `main` below with your site's partition (`sinfo -s`).
#  2. Account: most clusters need one. Delete the `slurm-no-account: true` line
#     and add `slurm_account: <your-account>` under default-resources
#     (`sacctmgr show assoc user=$USER format=account` lists yours).
#  3. Accounting: if your site runs slurmdbd (`sacct` works), you may delete the
#     `slurm-status-command: squeue` and `slurm-init-seconds-before-status-checks`
#     lines and let the plugin use sacct (more robust on big, busy clusters).
#     Without slurmdbd keep them: the plugin otherwise polls sacct forever.
#     squeue only sees finished jobs for MinJobAge seconds
#     (`scontrol show config | grep MinJobAge`); it must be well above the
#     polling interval (3 x the init seconds; 300 s is plenty).
#  4. GPUs: to train on GPUs, give `train` a GPU partition and a GPU request:
#         set-resources:
#           train:
#             slurm_partition: gpu
#             gres: "gpu:1"        # or: gpu: 1  (-> sbatch --gpus=1); not both
#             cpus_per_task: 4
#     (`gpu_model: a100` together with `gpu: 1` gives --gpus=a100:1.)
#  5. Time limits: `runtime` is in minutes. The `train` value below fits one
#     paper-budget cell (~8.6 core-hours measured on a recent Xeon; slower cores
#     need more). Quick/smoke budgets need minutes: lower it (e.g. 30) so the
#     jobs start sooner. Expressions work too, e.g. runtime: "600 * attempt"
#     doubles the limit on the retry after a TIMEOUT.
#  6. Shared filesystem: raise `latency-wait` if outputs written on compute nodes
#     show up late on the login node (slow NFS).
#
# Logs: each SLURM job writes .snakemake/slurm_logs/rule_<rule>/<wildcards>/<jobid>.log
# in the working directory; logs of successful jobs are deleted, failed ones kept
# (add `slurm-keep-successful-logs: true` to keep all). Rule `log:` files are
# written as usual.

executor: slurm
jobs: 100                  # max. jobs queued/running at once
retries: 1                 # resubmit a failed job once, then give up
rerun-incomplete: true
keep-going: true           # a failed cell does not stop the other cells
latency-wait: 60           # seconds to wait for outputs to appear on the shared FS
printshellcmds: true

# --- snakemake-executor-plugin-slurm settings ---
slurm-no-account: true                        # test cluster has no accounts; see 2.
slurm-status-command: squeue                  # no slurmdbd -> sacct fails; see 3.
slurm-init-seconds-before-status-checks: 1    # first status check after 1 s (default 40)

default-resources:
  slurm_partition: main
  mem_mb: 1000
  runtime: 30              # minutes
  cpus_per_task: 1

set-resources:
  train:                   # one training cell: one thread, torch CPU
    cpus_per_task: 1
    mem_mb: 4000
    runtime: 600           # minutes (10 h) for a paper-budget cell; see 5.
  evaluate:
    cpus_per_task: 1
    mem_mb: 2000
    runtime: 60
  aggregate:
    cpus_per_task: 1
    mem_mb: 2000
    runtime: 30
  figures:
    cpus_per_task: 1
    mem_mb: 2000
    runtime: 30
  paper:
    cpus_per_task: 1
    mem_mb: 2000
    runtime: 30
