# The mechanism study: DESIGNED, NOT RUN. It runs after the confirmatory study
# (config/study.yaml) has stopped, never beside it. It asks why the pilot's bonus cells do not
# learn under baselines' target clip (docs/VALIDATION.md, "The study"): one noclip run of
# 0:-10:NG (both bounds off) learned, which fits two readings that no committed run tells
# apart. (a) Ranking: the lower clip -1/(1-gamma) flattens the bonus cells' returns, so their
# targets stop ranking the states an action leads to. (b) Scale: at P = 0 with NG the bonus
# multiplies the original-goal reward by 11; without the clip Q grows with it and the fixed
# action_l2 penalty weighs less. The paper's rows speak against the clip as the whole story:
# 0:-1:B (0.731) and 0:-1:G (0.484) beat its reference (0.394) with every original-goal
# target at the clip.
#
# Arms: each cell with baselines' default clip (this file, run mechanism) and with the lower
# bound removed, clip_return: false, the upper bound kept, as baselines' --clip_return 0 runs
# (config/mechanism-noclip.yaml); and a reward-scale control, the reference with every reward
# times 11 (reward_scale: 11, relabelled rewards included), under both clips
# (config/mechanism-scale.yaml, config/mechanism-scale-noclip.yaml). The pipeline's study has
# one set of training settings and each cell once, so "each cell twice with different clip
# settings" is four runs, each arm's file merged over this one, on the same training seeds:
#   snakemake --profile profiles/local --configfile config/mechanism.yaml
#   snakemake --profile profiles/local --configfile config/mechanism.yaml config/mechanism-noclip.yaml
#   snakemake --profile profiles/local --configfile config/mechanism.yaml config/mechanism-scale.yaml
#   snakemake --profile profiles/local --configfile config/mechanism.yaml config/mechanism-scale-noclip.yaml
# (A per-series training override in one run would need a cell's identity to carry its
# settings: results paths, run records, the settings checks and the tables; four runs need no
# change.) Each run's seeds.csv gives every training seed's final test success; the tests
# below pair the runs by training seed and are computed from those four tables by
# `bonus-her mechanism` (bonus_her.analysis.mechanism, tests/test_mechanism.py), which writes
# results/mechanism/hypotheses.csv.
#
# Hypotheses, fixed before any of these seeds trains. y(cell, arm): the empirical logit
# log((k + 1/2)/(n - k + 1/2)) of a training seed's k successes in n = 5 x 100 test episodes; clip = this
# file, free = clip_return: false; REFx11 the scale control. Per training seed:
#   H1-H5  cell x clip, for c in 0:-10:NG, 50:-10:NG, 0:-1:B, 0:-1:G, 50:+1:B:
#          I_c = [y(c, free) - y(REF, free)] - [y(c, clip) - y(REF, clip)]
#          The clip reading predicts I_c > 0 for the four negative cells (their original-goal
#          returns reach or pass -1/(1-gamma)), I_c = 0 for 50:+1:B (its returns never fall
#          below -1/(1-gamma), and its upper bound stays). I_c = 0 for 0:-1:B and 0:-1:G
#          with both learning under the clip would say the lower clip does not stop a cell
#          whose targets all sit at it.
#   H6     scale x clip: I_s = [y(REFx11, free) - y(REF, free)] - [y(REFx11, clip) - y(REF, clip)]
#          Both readings predict I_s > 0 (scaled returns fall below the fixed bound too).
#   H7     the scale without the clip: S = y(REFx11, free) - y(REF, free)
#          The one that separates the readings: (b) predicts S > 0 (the penalty weighs less
#          against values 11 times larger), (a) S = 0 (a scale changes no ranking).
# Each is tested by a two-sided sign-flip test over the training seeds (exact over all
# sign patterns up to 13 seeds, 9,999 random ones beyond), Holm's adjustment over the seven,
# family-wise level 0.05. A hypothesis not rejected is reported as not shown, never as
# "no effect"; the interactions' sizes are given with 95% t intervals over seeds.
#
# Size and cost: 24 training seeds (200-223: not the pilot's 0-3, not the study's 100 and
# up), the fewest of 8, 12, 16, 20 and 24 at which an interaction of the noclip diagnostic's
# size, 2.2 on the logit scale, is rejected with power 0.8 or more even at the first Holm
# step (alpha/7): 0.809 there, 0.958 at alpha (H7, a contrast of two runs: 0.990 and 0.999
# at 2.2, 0.780 and 0.951 at 1.5). Sized by bench/mechanism_design.py at the pilot's spread
# (the reference's logit sd 1.38, validation/study/study-pilot-spread.json; bench/design.py
# sizes the confirmatory claims only: it has no clip factor and no contrast of contrasts);
# its command and the table it printed are in docs/STATISTICS.md, "The mechanism study's
# size", its JSON in validation/study/mechanism-design.json. 14 trainings a seed (6 cells x
# 2 clips, REFx11 x 2): 336 trainings of about 0.681 core-hours each with their evaluations
# (the pilot's measured cost): about 229 core-hours; on this project's 2-core VM, two
# trainings at a time at the pilot's 1.21 wall-hours a training, about 203 hours.
# The diagnostic with clip_return: false alone, trained since (0.304 against 0.092, 1.46
# logits), suggests a smaller interaction than 2.2: at 1.5 these 24 seeds have power 0.40 at
# the first Holm step, 0.73 at alpha. Look at the size again before the first training.
run: mechanism
series:
  - {bonus: 0, stage: REF, probabilities: [100]}
  - {bonus: -1, stage: B, probabilities: [0]}
  - {bonus: -1, stage: G, probabilities: [0]}
  - {bonus: -10, stage: NG, probabilities: [0, 50]}
  - {bonus: 1, stage: B, probabilities: [50]}
train_seeds: [200, 201, 202, 203, 204, 205, 206, 207, 208, 209, 210, 211, 212, 213, 214, 215, 216, 217, 218, 219, 220,
              221, 222, 223]
test_seeds: [1001, 1002, 1003, 1004, 1005]
test_episodes: 100
resources:
  train_mem_mb: 3000
  train_runtime: 120
training:
  env_id: FetchPush-v4
  horizon: 50
  episodes: 8000
  n_workers: 8
  n_cycles: 10
  n_test_rollouts: 5
  clip_return: true
  clip_pos_returns: true
