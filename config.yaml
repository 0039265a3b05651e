# The paper's experiment (docs/SEMANTICS.md sections 2-5): 11 series, 76 cells on FetchSlide-v4.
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

# Scheduler resources of the heavy rules default to bonus_her.study.preset.Resources (sized for a
# paper cell, README "Scaling out"); a preset or site config may set any of them under `resources:`.

# The paper's protocol (docs/SEMANTICS.md section 2). Every other training setting is OpenAI baselines'
# `her` default, defined and documented once in bonus_her.study.config.TrainConfig; set one here
# to change it. What a changed training setting does to finished cells: README, "Partial reruns
# and caching".
training:
  env_id: FetchSlide-v4
  horizon: 60
  episodes: 96000
  n_workers: 2
  rollouts_per_worker: 2
