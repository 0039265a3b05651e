# Learning benchmark (README "Validation"): FetchPush-v4 with the update's matrix products in bfloat16, 2 seeds to epoch 12
# (9,600 episodes), as the committed run validation/benchmark/push-bf16/ trained.
# Plain HER (the reference cell) with baselines' setup for the Fetch tasks, 8 workers x 2
# rollouts, T = 50, an epoch of 800 episodes, beside the published median of the PyTorch
# port of baselines' HER (bonus_her.analysis.benchmark): results/benchmark-push-bf16/benchmark.csv and
# figures/benchmark.pdf. Its cost: docs/VALIDATION.md, "Validation: learning like baselines' HER".
run: benchmark-push-bf16
series:
  - {bonus: 0, stage: REF, probabilities: [100]}
train_seeds: [0, 1]
test_seeds: [1001]
test_episodes: 100
published_curve: her-pytorch/FetchPush-v1
resources:
  train_mem_mb: 4000
  train_runtime: 240
training:
  env_id: FetchPush-v4
  horizon: 50
  episodes: 9600
  n_workers: 8
  precision: bf16

