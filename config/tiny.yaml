# Tiny preset for the test suite: every job of the pipeline on real physics in about a
# minute. It shows no learning; it checks the plumbing, caching and determinism.
run: tiny
series:
  - {bonus: -1, stage: B, probabilities: [50]}
  - {bonus: 0, stage: REF, probabilities: [100]}
  - {bonus: 1, stage: B, probabilities: [0]}
train_seeds: [0]
test_seeds: [1001, 1002]
test_episodes: 4
resources:
  train_mem_mb: 1000
  train_runtime: 5
  evaluate_mem_mb: 1000
  evaluate_runtime: 5
training:
  env_id: FetchReach-v4
  horizon: 50
  episodes: 16
  n_cycles: 2
  n_batches: 4
  batch_size: 64
  n_test_rollouts: 1
  hidden_units: 64
  buffer_size: 5000
