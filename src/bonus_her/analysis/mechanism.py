"""The mechanism study's hypotheses (config/mechanism.yaml), tested on its four runs' per-seed
tables.

The study trains each cell under baselines' default clip (run `mechanism`) and with the lower
bound removed (`mechanism-noclip`), and the reference with every reward times 11 under both
(`mechanism-scale`, `mechanism-scale-noclip`), on the same training seeds. Each hypothesis is
a contrast per training seed of y, the empirical logit of the seed's final test success,
log((k + 1/2) / (n - k + 1/2)) over its n test episodes (finite at 0 and n successes):

* H1-H5, cell x clip, for each bonus cell c:
  I_c = [y(c, free) - y(REF, free)] - [y(c, clip) - y(REF, clip)]
* H6, scale x clip: I_s = [y(REFx11, free) - y(REF, free)] - [y(REFx11, clip) - y(REF, clip)]
* H7, the scale without the clip: S = y(REFx11, free) - y(REF, free)

Each is tested two-sided by a sign flip over the training seeds (stats.sign_flip_greater both
ways, doubled), Holm's adjustment over the seven, family-wise level ALPHA. A contrast needs
every one of its runs on a seed; a seed missing from any of them adds nothing to that test.
A hypothesis not rejected is "not shown", never "no effect"; each contrast's mean is given
with its 95% t interval over seeds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from bonus_her.analysis import stats
from bonus_her.common.errors import UserError
from bonus_her.common.frames import require_columns
from bonus_her.study.cells import REFERENCE

ALPHA = 0.05
# The four runs, named by their role: config/mechanism.yaml and the three files merged over it.
CLIP, FREE, SCALE_CLIP, SCALE_FREE = "clip", "free", "scale-clip", "scale-free"
RUNS = {CLIP: "mechanism", FREE: "mechanism-noclip", SCALE_CLIP: "mechanism-scale",
        SCALE_FREE: "mechanism-scale-noclip"}
BONUS_CELLS = ("0:-10:NG", "50:-10:NG", "0:-1:B", "0:-1:G", "50:+1:B")
REF = REFERENCE.label
SEED_COLUMNS = ("cell", "train_seed", "test_successes", "test_episodes")


@dataclass(frozen=True)
class Hypothesis:
    """A contrast per training seed: the sum of sign x y(cell, run) over its terms."""
    name: str
    says: str
    terms: tuple[tuple[int, str, str], ...]  # (sign, cell, run)


HYPOTHESES = (
    *(Hypothesis(f"H{index}", f"{cell} x clip",
                 ((1, cell, FREE), (-1, REF, FREE), (-1, cell, CLIP), (1, REF, CLIP)))
      for index, cell in enumerate(BONUS_CELLS, start=1)),
    Hypothesis("H6", "scale x clip", ((1, REF, SCALE_FREE), (-1, REF, FREE), (-1, REF, SCALE_CLIP), (1, REF, CLIP))),
    Hypothesis("H7", "scale without the clip", ((1, REF, SCALE_FREE), (-1, REF, FREE))),
)


def empirical_logit(successes: np.ndarray, episodes: np.ndarray) -> np.ndarray:
    k, n = np.asarray(successes, float), np.asarray(episodes, float)
    return np.log((k + 0.5) / (n - k + 0.5))


def logit_table(seeds_by_run: dict[str, pd.DataFrame]) -> pd.Series:
    """y indexed by (run role, cell, train_seed) from each run's seeds.csv."""
    missing_runs = sorted(set(RUNS) - set(seeds_by_run))
    if missing_runs:
        raise UserError(f"the mechanism study's tests need all four runs; missing: {', '.join(missing_runs)}")
    parts = []
    for role, frame in seeds_by_run.items():
        if role not in RUNS:
            raise UserError(f"unknown run role {role!r}; the roles are {', '.join(RUNS)}")
        require_columns(frame, SEED_COLUMNS, f"the {RUNS[role]} run's seeds table")
        successes = frame["test_successes"].to_numpy(float)
        episodes = frame["test_episodes"].to_numpy(float)
        impossible = ~((episodes >= 1) & (successes >= 0) & (successes <= episodes))
        if impossible.any():
            row = frame.iloc[int(np.argmax(impossible))]
            raise UserError(f"the {RUNS[role]} run's seeds table gives {row['cell']} seed {row['train_seed']} "
                            f"{row['test_successes']} successes in {row['test_episodes']} test episodes; "
                            "a count from 0 to the episodes is needed")
        logits = empirical_logit(successes, episodes)
        parts.append(pd.Series(logits, index=pd.MultiIndex.from_arrays(
            [[role] * len(frame), frame["cell"].astype(str), frame["train_seed"].astype(int)],
            names=("run", "cell", "train_seed"))))
    table = pd.concat(parts)
    duplicated = table.index[table.index.duplicated()]
    if len(duplicated):
        role, cell, seed = duplicated[0]
        raise UserError(f"the {RUNS[role]} run's seeds table lists {cell} seed {seed} more than once")
    return table


def contrasts(table: pd.Series, seeds: list[int]) -> np.ndarray:
    """(hypothesis, seed) contrasts; NaN where a seed lacks one of a contrast's runs."""
    out = np.zeros((len(HYPOTHESES), len(seeds)))
    for row, hypothesis in enumerate(HYPOTHESES):
        for sign, cell, run in hypothesis.terms:
            out[row] += sign * np.array([table.get((run, cell, seed), np.nan) for seed in seeds])
    return out


def two_sided_sign_flip(differences: np.ndarray, n_flips: int, seed: int) -> np.ndarray:
    greater = stats.sign_flip_greater(differences, n_flips=n_flips, seed=seed)
    less = stats.sign_flip_greater(-differences, n_flips=n_flips, seed=seed)
    return np.minimum(1.0, 2.0 * np.minimum(greater, less))


def hypothesis_tests(table: pd.Series, n_flips: int = 9999, seed: int = 0) -> pd.DataFrame:
    """One row per hypothesis: seeds used, the contrast's mean and 95% t interval, the
    two-sided sign-flip p, Holm's adjusted p and the verdict at ALPHA."""
    seeds = sorted({int(s) for s in table.index.get_level_values("train_seed")})
    values = contrasts(table, seeds)
    p = two_sided_sign_flip(values, n_flips, seed)
    adjusted = stats.holm(p)
    low, high = stats.t_interval(values)
    mean = stats.seed_mean(values)
    rows = []
    for index, hypothesis in enumerate(HYPOTHESES):
        rejected = bool(np.isfinite(adjusted[index]) and adjusted[index] <= ALPHA)
        verdict = ("not tested" if not np.isfinite(p[index]) else
                   f"shown {'> 0' if mean[index] > 0 else '< 0'}" if rejected else "not shown")
        rows.append({"hypothesis": hypothesis.name, "contrast": hypothesis.says,
                     "seeds": int(stats.seed_count(values[index])), "mean": mean[index],
                     "ci_low": low[index], "ci_high": high[index], "p": p[index],
                     "p_holm": adjusted[index], "verdict": verdict})
    return pd.DataFrame(rows)
