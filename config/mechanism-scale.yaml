# The mechanism study's reward-scale control with baselines' clip (config/mechanism.yaml,
# which this file is merged over): the reference with every training reward times 11,
# relabelled ones included, the size by which 0:-10:NG's bonus multiplies its original-goal
# reward. Designed, not run.
#   snakemake --profile profiles/local --configfile config/mechanism.yaml config/mechanism-scale.yaml
run: mechanism-scale
series:
  - {bonus: 0, stage: REF, probabilities: [100]}
training:
  reward_scale: 11
