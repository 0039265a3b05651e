# Study preset: the study that decides the abstract's claims, run in blocks of training seeds
# with a look at the claims after each (docs/STATISTICS.md, "The study's sequential design").
# FetchPush-v4 with baselines' 8 workers, for 8,000 episodes (10 of baselines' 50-cycle epochs,
# 50 of this preset's 10-cycle ones, as the run records say): the plain-HER
# reference is then in the middle of its rise (the pilot: 0.26 to 0.91 test success), where
# the speed of learning differs between rules. The cells, each with the role it has in the
# claims:
#   0:-10:NG and 50:-10:NG  the negative-bonus series (claims 1-4; in the paper's table 0.52
#                           and 0.63, a peak before the most adverse cell)
#   100:0:REF               plain HER, the reference of every comparison (paper: 0.39)
#   50:+1:B                 a random positive bonus (claim 5; paper: 0.20)
# The design was chosen from the pilot (config/pilot.yaml, seeds 0-3, which do not count here;
# docs/VALIDATION.md, "The study") by the rule written in bench/design.py before it ran: the
# lowest expected cost, with at most 4 blocks, that decides claims 2, 4 and 5 (supported or
# contradicted) with probability 0.9 or more under the pilot's pattern shrunk halfway to no
# effect, with any false verdict 0.05 or less under every null. Chosen (2026-12-25, before any
# of these seeds finished): blocks of 16 seeds, at most 4, the level 0.05 spent evenly (0.0125
# a look), the study stopping once claims 2, 4 and 5 are decided. It decides them in 0.91 of
# synthetic studies under the pilot's pattern shrunk halfway (expected 120 core-hours, at most
# 174), in 0.83 at look 1 under the pilot's pattern as measured (expected 51); under the
# paper's shifts it supports all three by look 4 in only 0.21 (docs/STATISTICS.md). A block is
# 64 trainings of about 0.68 core-hours each with their evaluations: 44 core-hours.
# Pre-registered before the first look (docs/STATISTICS.md, "What a verdict is about"):
#   - a verdict is about the bonus rule as trained here with baselines' defaults, the critic's
#     target clipped to [-1/(1-gamma), 0] included, on FetchPush-v4 at 8,000 episodes; it says
#     nothing about the rule under another clip, task or budget;
#   - claim 3 is not tested at look 1: at 0.0125 its test over pairs of seeds needs 20 seeds;
#   - claim 3 "supported" while the negative-bonus cells sit near the floor says that cells
#     which hardly learn vary little, not that the bonus steadies learning.
# train_seeds lists the blocks run so far (the first: 100-115); `bonus-her status` says, once
# a look's claims are tested, whether the study stops or which seeds the next block trains.
# Each look's verdicts stay as they were taken: the speed levels come from block 1's reference.
# bonus_her.planning.simulate's "study" shape is one block of this preset
# (tests/test_calibration.py). A learning-curve point every 10 cycles (160 episodes) instead
# of baselines' 50, on 80 test episodes: training is the same (a cycle does not depend on
# where the epochs end), and the time to reach a level is known to 160 episodes instead of
# 800, which the speed tests of claims 2 and 5 need.
run: study
series:
  - {bonus: -10, stage: NG, probabilities: [0, 50]}
  - {bonus: 0, stage: REF, probabilities: [100]}
  - {bonus: 1, stage: B, probabilities: [50]}
train_seeds: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109, 110, 111, 112, 113, 114, 115]
design:
  block_seeds: 16
  spending: [0.0125, 0.0125, 0.0125, 0.0125]
  stop_when_decided: [2, 4, 5]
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
