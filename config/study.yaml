# Study preset: the study that decides the abstract's claims, run in blocks of training seeds
# with a look at the claims after each (docs/STATISTICS.md, "The study's sequential design").
# FetchPush-v4 with baselines' 8 workers, for 10 epochs (8,000 episodes): the plain-HER
# reference is then in the middle of its rise (the pilot: 0.26 to 0.91 test success), where
# the speed of learning differs between rules. The cells, each with the role it has in the
# claims:
#   0:-10:NG and 50:-10:NG  the negative-bonus series (claims 1-4; in the paper's table 0.52
#                           and 0.63, a peak before the most adverse cell)
#   100:0:REF               plain HER, the reference of every comparison (paper: 0.39)
#   50:+1:B                 a random positive bonus (claim 5; paper: 0.20)
# The design was chosen from the pilot (config/pilot.yaml, seeds 0-3, which do not count here;
# docs/VALIDATION.md, "The study") by a rule fixed in bench/design.py, on all 16 of its
# trainings, and is final, fixed before any of these seeds trains: blocks of 16 seeds, at most
# 3, the level 0.05 spent evenly (1/60 a look), the study stopping once claims 2, 4 and 5 are
# decided. A block is 64 trainings of about 0.68 core-hours each with their evaluations: 44
# core-hours; the study expects 97 at the pilot's spread, at most 131. train_seeds lists the
# blocks run so far (the first, not trained yet); `bonus-her status` says, once a look's
# claims are tested, whether the study stops or which seeds the next block trains.
# bonus_her.analysis.simulate's "study" shape is one block of this preset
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
  spending: [0.016666666666666666, 0.016666666666666666, 0.016666666666666666]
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
