# A diagnostic of the pilot (config/pilot.yaml), not part of any study: the pilot's most adverse
# cell, 0:-10:NG, on training seed 0 with baselines' --clip_return switched off (clip_return:
# false: no lower bound -1/(1-gamma) on the critic's target) and the upper bound kept
# (clip_pos_returns: true, as it always is in baselines' her/experiment/config.py). This is the
# run baselines itself could make; config/diagnostic-noclip.yaml removed both bounds, which no
# baselines run can. One training: a single run, compared with the pilot's clipped seed 0 (0.092
# test success) and its unclipped one (0.48), never a test of a mechanism. Trained from a clean
# clone of a committed main; committed under validation/study/study-pilot-noclipreturn/
# (`bonus-her restore study-pilot-noclipreturn`).
run: study-pilot-noclipreturn
series:
  - {bonus: -10, stage: NG, probabilities: [0]}
train_seeds: [0]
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
  clip_return: false
