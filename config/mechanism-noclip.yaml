# The mechanism study's arm without the lower clip (config/mechanism.yaml, which this file is
# merged over): every cell with clip_return: false and the upper bound kept, as baselines'
# --clip_return 0 trains. Designed, not run.
#   snakemake --profile profiles/local --configfile config/mechanism.yaml config/mechanism-noclip.yaml
run: mechanism-noclip
training:
  clip_return: false
