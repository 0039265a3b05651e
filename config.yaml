# The paper's experiment (shared SPEC sections 2-5): 11 series, 76 cells on FetchSlide-v4.
# Overrides layer on top with `--configfile`, e.g. config/quick.yaml.
run: paper

# Table 1 of the paper, in its order. P is the percent of steps that keep the original
# reward, B the bonus, N the stage (NG: goal not reached, G: reached, B: both).
series:
  - {bonus: -15, stage: NG, probabilities: [0, 10, 30, 50, 70, 90]}
  - {bonus: -10, stage: NG, probabilities: [0, 10, 30, 50, 70, 90]}
  - {bonus: -5, stage: NG, probabilities: [0, 10, 30, 50, 70, 90]}
  - {bonus: -1, stage: B, probabilities: [0, 10, 20, 30, 50, 60, 70, 80, 90]}
  - {bonus: -1, stage: G, probabilities: [0, 10, 30, 50, 60, 70, 80, 90]}
  - {bonus: -1, stage: NG, probabilities: [0, 10, 30, 50, 60, 70, 80, 90]}
  - {bonus: 0, stage: REF, probabilities: [100]}
  - {bonus: 1, stage: B, probabilities: [0, 10, 20, 30, 40, 50, 60, 70, 80, 90]}
  - {bonus: 1, stage: G, probabilities: [0, 10, 30, 50, 60, 70, 80, 90]}
  - {bonus: 1, stage: NG, probabilities: [0, 10, 30, 50, 60, 70, 80, 90]}
  - {bonus: 10, stage: G, probabilities: [0, 10, 30, 50, 70, 90]}

# All cells share one training seed (the paper's protocol); list more to measure
# seed-to-seed spread. Test seeds are never used for training.
train_seeds: [0]
test_seeds: [1001, 1002, 1003, 1004, 1005]
test_episodes: 1000

# torch threads per job; two one-thread jobs side by side do not slow each other here.
threads: 1

# Scheduler resources of the heavy rules (memory in MB, runtime in minutes), sized from
# bench/throughput.py and the benchmark files (README, "Cost").
resources:
  train_mem_mb: 3000
  train_runtime: 600
  evaluate_mem_mb: 1000
  evaluate_runtime: 30

# DDPG + HER exactly as OpenAI baselines' `her` defaults (bonus_her.config.TrainConfig
# documents each one). Changing any of these retrains every cell.
training:
  env_id: FetchSlide-v4
  horizon: 60
  episodes: 96000
  n_workers: 2
  rollouts_per_worker: 2
  n_cycles: 50
  n_batches: 40
  batch_size: 256
  n_test_rollouts: 10
  hidden_layers: 3
  hidden_units: 256
  actor_lr: 0.001
  critic_lr: 0.001
  polyak: 0.95
  action_l2: 1.0
  max_u: 1.0
  clip_target: true
  buffer_size: 1000000
  replay_k: 4
  clip_obs: 200.0
  norm_eps: 0.01
  norm_clip: 5.0
  noise_eps: 0.2
  random_eps: 0.3
  device: cpu
  precision: fp32
