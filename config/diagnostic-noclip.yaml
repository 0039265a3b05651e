# A diagnostic of the pilot (config/pilot.yaml), not part of any study: two of the pilot's
# bonus cells on training seed 0 with both bounds of the critic's target removed. In the pilot
# neither learned. 0:-10:NG had 89% of its critic's targets on original-goal transitions at the
# lower clip -1/(1-gamma); 50:+1:B's targets can exceed the upper clip, 0, by up to its bonus
# (docs/VALIDATION.md, "What their critics say"). Baselines has two switches: clip_return (the
# lower bound; --clip_return, on by default) and clip_pos_returns (the upper bound, always on in
# its her/experiment/config.py). No baselines run turns both off, as this one does, so it is
# not baselines' clip switched off: it removes every bound, to ask whether the clip is what
# stops the cells learning. The study keeps both. Its trainings are committed under
# validation/study/study-pilot-noclip/ (`bonus-her restore study-pilot-noclip`); they were
# trained when one setting, clip_target: false, removed both bounds, which their records still
# say (docs/CONFIGURATION.md, "Records of the clip").
run: study-pilot-noclip
series:
  - {bonus: -10, stage: NG, probabilities: [0]}
  - {bonus: 1, stage: B, probabilities: [50]}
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
  clip_pos_returns: false
