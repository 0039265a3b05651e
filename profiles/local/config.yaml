# Snakemake 9 profile for one workstation (no cluster):
#
#   snakemake --profile profiles/local
#   snakemake --profile profiles/local --configfile config/quick.yaml
#
# The command line overrides this file, e.g. `--cores 4`.
#
# Each training cell is one process using `threads` cores (1 by default), so
# `cores` is also how many cells train at the same time. Two one-thread
# trainings side by side do not slow each other down; on a machine shared with
# other work, set `cores` to what you can spare.

cores: all                 # every CPU core; or a number, e.g. 8

# Totals the scheduler respects when it runs jobs in parallel.
# mem_mb: memory (MB) the running jobs may claim together; set it a bit under
# your RAM (`free -m`). Each job asks for its rule's mem_mb (train: 3000 at the
# paper budget, from the config's `resources: train_mem_mb`), so 16000 allows
# 5 trainings at once even when more cores are free.
resources:
  mem_mb: 16000
  # gpu: 1                 # with `training: {device: cuda}`: GPUs on this machine
  #                        # (each train job then takes one; without this line
  #                        #  GPU jobs are not limited)

default-resources:
  mem_mb: 1000             # rules without their own value

rerun-incomplete: true     # redo jobs that were interrupted (killed, power loss)
keep-going: true           # a failed cell does not stop the independent ones
printshellcmds: true       # show the command of each shell job
show-failed-logs: true     # print the log of a failed job at the end
latency-wait: 5            # seconds to wait for outputs (local disk: small)
# retries: 1               # rerun a failed job once
