# The mechanism study's reward-scale control without the lower clip (config/mechanism.yaml,
# which this file is merged over): the reference with every training reward times 11 and
# clip_return: false, the upper bound kept. Designed, not run.
#   snakemake --profile profiles/local --configfile config/mechanism.yaml config/mechanism-scale-noclip.yaml
run: mechanism-scale-noclip
series:
  - {bonus: 0, stage: REF, probabilities: [100]}
training:
  reward_scale: 11
  clip_return: false
