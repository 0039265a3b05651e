$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  A bonus-her study: the grid of (P, B, N) cells, the seeds, the test budget and the
  DDPG + HER training settings (names as in bonus_her.study.config.TrainConfig).
type: object
additionalProperties: false
required: [run, series, train_seeds, test_seeds, test_episodes]
properties:
  run:
    description: run name (at most 100 characters); every output goes under results/<run>/
    type: string
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.-]*$"
    maxLength: 100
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
          description: N, where the bonus may apply (bonus_her.study.cells.STAGES; REF is the plain-HER reference)
          type: string
        probabilities:
          description: P values, percent of steps that keep the original reward (0..100, checked by bonus_her.study.cells.Cell)
          type: array
          minItems: 1
          uniqueItems: true
          items: {type: integer}
  # The seeds' maximum is filled in from bonus_her.common.errors.MAX_SEED.
  train_seeds:
    description: training seeds (32-bit); every cell is trained once per seed
    type: array
    minItems: 1
    uniqueItems: true
    items: {type: integer, minimum: 0}
  design:
    description: >-
      a sequential design (bonus_her.analysis.sequential): train_seeds come in blocks of
      block_seeds, in increasing order, and the claims are tested after each block (a look)
      at that look's level in spending; list the next block's seeds to run the next look
    type: object
    additionalProperties: false
    required: [block_seeds, spending, stop_when_decided]
    properties:
      block_seeds:
        description: training seeds per block
        type: integer
        minimum: 1
        maximum: 100000
      spending:
        description: the significance level of each look, one per block (their number caps the blocks); they sum to 0.05 at most
        type: array
        minItems: 1
        maxItems: 100
        items: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1}
      stop_when_decided:
        description: the claims (1-5) whose decision ends the study before its last block
        type: array
        minItems: 1
        uniqueItems: true
        items: {type: integer, minimum: 1, maximum: 5}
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
    maximum: 10000000
  threads:
    description: torch threads per training or evaluation job
    type: integer
    minimum: 1
    maximum: 1024
  tensorboard:
    description: write TensorBoard events per training under results/<run>/tensorboard/ (not a rerun trigger)
    type: boolean
  published_curve:
    description: a learning benchmark compares the reference cell with this published curve (bonus_her.analysis.benchmark)
    type: string
  replace_finished:
    description: >-
      retrain cells whose finished trainings in results/<run>/ used other training settings,
      replacing them (without it such a run stops and says what changed); usually given as
      --config replace_finished=true (true, True or 1)
    type: boolean
  resources:
    description: per-rule scheduler resources (memory in MB, runtime in minutes)
    type: object
    additionalProperties: false
    # x-each-key: the schema of every key of bonus_her.study.preset.Resources, which fills in the
    # properties (names and defaults) from that dataclass.
    x-each-key: {type: integer, minimum: 1, maximum: 100000000}
  training:
    # Its properties (names, types, defaults, ranges, descriptions) are generated from
    # bonus_her.study.config.TrainConfig by bonus_her.study.preset.study_schema: one definition of each setting.
    description: DDPG + HER settings (see bonus_her.study.config.TrainConfig for each one's meaning)
    type: object
