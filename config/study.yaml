# Study preset: a grid sized so that the claim tests can decide the abstract's claims at the
# paper's own effect sizes, at a night on an 8-core workstation. FetchPush-v4 with baselines'
# 8 workers, for 10 epochs (8,000 episodes): the plain-HER reference is then in the middle of
# its rise (docs/VALIDATION.md: 0.45 to 0.91 test success at epoch 10), where the speed of
# learning differs between rules. Fewer cells, more seeds: the claim tests pair the cells of
# each training seed, and their power grows with seeds, not cells. 4 cells x 13 training
# seeds = 52 trainings of about 35 core-minutes each on a 2-core Xeon (30 core-hours, about
# 4 hours on 8 cores). The cells, each with the role it has in the claims:
#   0:-10:NG and 50:-10:NG  the negative-bonus series (claims 1-4; in the paper's table 0.52
#                           and 0.63, a peak before the most adverse cell)
#   100:0:REF               plain HER, the reference of every comparison (paper: 0.39)
#   50:+1:B                 a random positive bonus (claim 5; paper: 0.20)
# bonus_her.analysis.simulate's "study" shape is this preset (tests/test_calibration.py): the
# power table of docs/STATISTICS.md is this study's. A learning-curve point every 10 cycles
# (160 episodes) instead of baselines' 50, on 80 test episodes: training is the same (a cycle
# does not depend on where the epochs end), and the time to reach a level is known to 160
# episodes instead of 800, which the speed tests of claims 2 and 5 need.
run: study
series:
  - {bonus: -10, stage: NG, probabilities: [0, 50]}
  - {bonus: 0, stage: REF, probabilities: [100]}
  - {bonus: 1, stage: B, probabilities: [50]}
train_seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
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
