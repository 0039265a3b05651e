# The study's pilot block: the study preset's four cells and training settings
# (config/study.yaml) with training seeds 0-3, trained to measure the seed-to-seed spread, the
# correlation between cells of one training seed and the spread between test seeds that the
# sequential design of config/study.yaml is sized from (docs/VALIDATION.md, "The study").
# Its own run name: the pilot sized the design, so it is not part of the confirmatory
# analysis, whose training seeds start at 100. Its finished trainings are committed under
# validation/study/study-pilot/ and restored with `bonus-her restore study-pilot`.
run: study-pilot
series:
  - {bonus: -10, stage: NG, probabilities: [0, 50]}
  - {bonus: 0, stage: REF, probabilities: [100]}
  - {bonus: 1, stage: B, probabilities: [50]}
train_seeds: [0, 1, 2, 3]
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
