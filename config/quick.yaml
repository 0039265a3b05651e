# Quick preset: the whole pipeline, PDF included, on 2 cores (its measured time: docs/CLUSTER.md,
# "Where the quick preset's time goes").
# FetchReach-v4 instead of FetchSlide-v4: plain HER learns it within a hundred episodes,
# so the reference cell shows real learning at this budget (FetchSlide needs thousands).
run: quick
series:
  - {bonus: -10, stage: NG, probabilities: [0, 50]}
  - {bonus: -5, stage: NG, probabilities: [0, 50]}
  - {bonus: -1, stage: B, probabilities: [0, 50]}
  - {bonus: 0, stage: REF, probabilities: [100]}
  - {bonus: 1, stage: B, probabilities: [0, 50]}
train_seeds: [0, 1]
test_seeds: [1001, 1002, 1003, 1004, 1005]
test_episodes: 50
resources:
  train_mem_mb: 1500
  train_runtime: 15
  evaluate_mem_mb: 1000
  evaluate_runtime: 5
training:
  env_id: FetchReach-v4
  horizon: 50
  episodes: 120
  n_cycles: 10
