# Learning benchmark (README "Validation"): FetchSlide-v4, 2 seeds to epoch 25.
# Plain HER (the reference cell) with baselines' setup for the Fetch tasks, 8 workers x 2
# rollouts, T = 50, an epoch of 800 episodes, beside the published median of the PyTorch
# port of baselines' HER (bonus_her.analysis.benchmark): results/benchmark-slide/benchmark.csv and
# figures/benchmark.pdf. Its cost: docs/VALIDATION.md, "Validation: learning like baselines' HER"
# (validation/benchmark/slide: two seeds side by side).
run: benchmark-slide
series:
  - {bonus: 0, stage: REF, probabilities: [100]}
train_seeds: [0, 1]
test_seeds: [1001]
test_episodes: 100
published_curve: her-pytorch/FetchSlide-v1
resources:
  train_mem_mb: 4000
  train_runtime: 240
training:
  env_id: FetchSlide-v4
  horizon: 50
  episodes: 20000
  n_workers: 8

