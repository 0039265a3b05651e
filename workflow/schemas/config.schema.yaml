$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  A bonus-her study: the grid of (P, B, N) cells, the seeds, the test budget and the
  DDPG + HER training settings (names as in bonus_her.config.TrainConfig).
type: object
additionalProperties: false
required: [run, series, train_seeds, test_seeds, test_episodes, training]
properties:
  run:
    description: run name; every output goes under results/<run>/
    type: string
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
  series:
    description: the experiment grid, one entry per (bonus, stage) series, in table order
    type: array
    minItems: 1
    items:
      type: object
      additionalProperties: false
      required: [bonus, stage, probabilities]
      properties:
        bonus:
          description: B, the integer added to the reward when the bonus applies
          type: integer
        stage:
          description: N, where the bonus may apply (REF is the plain-HER reference)
          enum: [NG, G, B, REF]
        probabilities:
          description: P values, percent of steps that keep the original reward
          type: array
          minItems: 1
          uniqueItems: true
          items: {type: integer, minimum: 0, maximum: 100}
  train_seeds:
    description: training seeds; every cell is trained once per seed
    type: array
    minItems: 1
    uniqueItems: true
    items: {type: integer, minimum: 0}
  test_seeds:
    description: test seeds (initial states and goals), none of them a training seed
    type: array
    minItems: 1
    uniqueItems: true
    items: {type: integer, minimum: 0}
  test_episodes:
    description: deterministic test episodes per test seed
    type: integer
    minimum: 1
  threads:
    description: torch threads per training or evaluation job
    type: integer
    minimum: 1
  resources:
    description: per-rule scheduler resources (memory in MB, runtime in minutes)
    type: object
    additionalProperties: false
    properties:
      train_mem_mb: {type: integer, minimum: 1}
      train_runtime: {type: integer, minimum: 1}
      evaluate_mem_mb: {type: integer, minimum: 1}
      evaluate_runtime: {type: integer, minimum: 1}
  training:
    description: DDPG + HER settings (see bonus_her.config.TrainConfig for each one's meaning)
    type: object
    additionalProperties: false
    properties:
      env_id: {type: string}
      horizon: {type: integer, minimum: 1}
      episodes: {type: integer, minimum: 1}
      n_workers: {type: integer, minimum: 1}
      rollouts_per_worker: {type: integer, minimum: 1}
      n_cycles: {type: integer, minimum: 1}
      n_batches: {type: integer, minimum: 1}
      batch_size: {type: integer, minimum: 1}
      n_test_rollouts: {type: integer, minimum: 1}
      hidden_layers: {type: integer, minimum: 1}
      hidden_units: {type: integer, minimum: 1}
      actor_lr: {type: number, exclusiveMinimum: 0}
      critic_lr: {type: number, exclusiveMinimum: 0}
      polyak: {type: number, minimum: 0, maximum: 1}
      action_l2: {type: number, minimum: 0}
      max_u: {type: number, exclusiveMinimum: 0}
      clip_target: {type: boolean}
      buffer_size: {type: integer, minimum: 1}
      replay_k: {type: integer, minimum: 0}
      clip_obs: {type: number, exclusiveMinimum: 0}
      norm_eps: {type: number, exclusiveMinimum: 0}
      norm_clip: {type: number, exclusiveMinimum: 0}
      noise_eps: {type: number, minimum: 0}
      random_eps: {type: number, minimum: 0, maximum: 1}
      device: {enum: [auto, cpu, cuda]}
      precision: {enum: [fp32, bf16]}
