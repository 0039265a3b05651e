# Study preset: a grid that can decide the abstract's claims, sized to one night on an
# 8-core workstation. FetchPush-v4 with baselines' 8 workers, for 10 epochs (8,000 episodes):
# the plain-HER reference is then in the middle of its rise (README "Validation": 0.5 to 0.9
# test success at epoch 10), where the speed of learning differs between rules. 11 cells x
# 5 training seeds = 55 trainings of about 35 core-minutes each on a 2-core Xeon (32
# core-hours, about 4 hours on 8 cores). A learning-curve point every 10 cycles (160
# episodes) instead of baselines' 50, on 80 test episodes: training is the same (a cycle does
# not depend on where the epochs end), and the time to reach a level is known to 160
# episodes instead of 800, which the speed tests of claims 2 and 5 need. bonus_her.analysis.simulate's
# "study" shape is this preset (tests/test_calibration.py): the README's power table is this
# study's.
run: study
series:
  - {bonus: -10, stage: NG, probabilities: [0, 50]}
  - {bonus: -5, stage: NG, probabilities: [0, 50, 90]}
  - {bonus: -1, stage: B, probabilities: [0, 50, 90]}
  - {bonus: 0, stage: REF, probabilities: [100]}
  - {bonus: 1, stage: B, probabilities: [0, 50]}
train_seeds: [0, 1, 2, 3, 4]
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
