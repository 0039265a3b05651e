"""Synthetic studies for calibrating the claim tests: error rates under no effect, power under one.

A synthetic study has the shape of a real one (its cells, training seeds, test episodes and
learning-curve points) and draws every (cell, training seed) run from a simple model:

* the run's final success p = expit(eta_cell + sigma_cell z), z standard normal: the
  seed-to-seed variation, on the logit scale so that it shrinks at the 0 and 1 bounds;
* its learning curve p (1 - exp(-(e + 1) / tau)) at evaluation point e, with a time
  constant tau = tau_cell exp(omega w), w standard normal: seeds also learn at different speeds;
* per-epoch test success Binomial(m, curve) / m on fresh goals, and a final evaluation
  Binomial(n, p) / n over all test episodes;
* the speed: episodes until the running mean of the curve stays at or above half the
  reference's mean final success (bonus_her.analysis.stats.episodes_to_reach, as the pipeline does).

Under a null scenario every cell is drawn like the reference, so no claim is true and any
supported or contradicted verdict is false. An effect scenario makes one claim true and
leaves the rest as in the null. `calibrate` runs the package's own claim tests
(bonus_her.analysis.claims) on many such studies at once and counts the verdicts.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, replace
from importlib import resources

import numpy as np
from scipy.special import expit, logit

from bonus_her.analysis import claim_data, claim_tests, claims, stats
from bonus_her.common.errors import UserError
from bonus_her.study.cells import Cell


def paper_cells() -> tuple[Cell, ...]:
    text = resources.files("bonus_her").joinpath("data/paper_grid.csv").read_text()
    return tuple(Cell(int(p), int(row["bonus"]), row["stage"])
                 for row in csv.DictReader(text.splitlines()) for p in row["probabilities"].split())


def _cells(*labels: str) -> tuple[Cell, ...]:
    return tuple(Cell.parse(label) for label in labels)


@dataclass(frozen=True)
class Shape:
    """What a study is made of: cells, training seeds, test episodes per seed (pooled over
    the test seeds), and the learning curve's evaluation points."""

    name: str
    cells: tuple[Cell, ...]
    seeds: int
    test_episodes: int
    epochs: int  # evaluation points of a learning curve
    epoch_episodes: int  # training episodes per evaluation point
    epoch_test_episodes: int  # test episodes per evaluation point


# config/quick.yaml (2 seeds, 5 x 50 test episodes, 3 epochs of 40 episodes), config/study.yaml
# (11 cells, 5 seeds, 5 x 100 test episodes, 50 epochs of 160 episodes with 80 test
# episodes each) and config.yaml's paper grid with its one seed; tests keep each in step
# with its file. The paper's 480
# epochs of 40 test episodes are drawn as 48 points of 400 (10 epochs pooled): the area
# under the curve, the only curve statistic a one-seed study can test, has the same
# distribution, at a tenth of the draws.
QUICK_CELLS = _cells("0:-10:NG", "50:-10:NG", "0:-5:NG", "50:-5:NG", "0:-1:B", "50:-1:B", "100:0:REF",
                     "0:+1:B", "50:+1:B")
SHAPES = {
    "quick": Shape("quick", QUICK_CELLS, 2, 250, 3, 40, 40),
    "study": Shape("study", _cells("0:-10:NG", "50:-10:NG", "0:-5:NG", "50:-5:NG", "90:-5:NG", "0:-1:B",
                                   "50:-1:B", "90:-1:B", "100:0:REF", "0:+1:B", "50:+1:B"), 5, 500, 50, 160, 80),
    "paper": Shape("paper", paper_cells(), 1, 5000, 48, 2000, 400),
}


@dataclass(frozen=True)
class Scenario:
    """Per-cell parameters of the run model, as functions of the cell (see the module docstring)."""

    name: str
    success: float = 0.6  # the reference's success plateau, median over seeds
    seed_sd: float = 0.4  # sigma, logit scale
    speed_sd: float = 0.3  # omega, log scale
    time_constant: float = 0.25  # tau of the reference, as a fraction of the epochs
    fail_rate: float = 0.0  # chance that a run fails outright (final success ~0.02)
    effect: str = ""  # which claim the scenario makes true: "" (none) or "claim1".."claim5"
    size: float = 1.0  # effect size: logit shift of success, or log factor of speed

    def cell_parameters(self, cell: Cell, cells: tuple[Cell, ...]) -> tuple[float, float, float]:
        """(eta, sigma, tau factor) of a cell."""
        eta, sigma, tau = float(logit(self.success)), self.seed_sd, 1.0
        most_adverse = {series: min(c.probability for c in cells if c.series == series and c.bonus < 0)
                        for series in {c.series for c in cells if c.bonus < 0}}
        if self.effect == "claim1" and (cell.bonus < 0):
            top = np.log1p(max(claim_tests.pressure(c) for c in cells))
            tau = float(np.exp(-self.size * np.log1p(claim_tests.pressure(cell)) / top))
        elif self.effect == "claim2" and cell == Cell(50, -5, "NG"):
            eta, tau = eta + self.size, float(np.exp(-self.size / 2))
        elif self.effect == "claim3" and cell.bonus < 0:
            sigma = self.seed_sd / (1 + 2 * self.size)
        elif self.effect == "claim4" and cell.bonus < 0 and cell.probability != most_adverse[cell.series]:
            eta = eta + self.size
        elif self.effect == "claim5" and cell.bonus > 0:
            eta, tau = eta - self.size, float(np.exp(self.size / 2))
        return eta, sigma, tau


NULL_SCENARIOS = (
    Scenario("null, mid-range success"),
    Scenario("null, near the ceiling", success=0.97, seed_sd=0.8),
)
# Outside the model the tests assume (seeds that vary smoothly): reported, not asserted.
STRESS_SCENARIOS = (Scenario("null, 1 run in 10 fails", fail_rate=0.1),)
# An effect of size s shifts the logit of success by s (claims 2 and 4: 0.60 -> 0.80 at
# s = 1, 0.92 at s = 2; claim 5: 0.35, 0.17), makes a cell learn e^(s/2) times faster
# (claim 2) or slower (claim 5) (1.6x, 2.7x), makes the most adverse cells learn e^s times
# faster (claim 1: 2.7x, 7.4x, less pressure less), and divides the negative-bonus cells'
# seed spread by 1 + 2s (claim 3: 3, 5).
EFFECT_SIZES = (1.0, 2.0)


def effect_scenario(claim: int, size: float) -> Scenario:
    return Scenario(f"claim {claim} true, size {size:g}", effect=f"claim{claim}", size=size)


def _runs(shape: Shape, scenario: Scenario, size: tuple[int, int, int],
          rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Each run's success plateau and learning time constant, for runs (.., cells, seeds)."""
    params = np.array([scenario.cell_parameters(cell, shape.cells) for cell in shape.cells])
    eta, sigma, tau_factor = (params[:, i][None, :, None] for i in range(3))
    plateau = expit(eta + sigma * rng.standard_normal(size))
    plateau = np.where(rng.random(size) < scenario.fail_rate, 0.02, plateau)
    tau = scenario.time_constant * shape.epochs * tau_factor * np.exp(scenario.speed_sd * rng.standard_normal(size))
    return plateau, tau


def _curve(plateau: np.ndarray, tau: np.ndarray, points: np.ndarray) -> np.ndarray:
    """True success at the given evaluation points (1-based epochs): the last one is the final policy's."""
    return plateau[..., None] * (1 - np.exp(-points / tau[..., None]))


def draw_studies(shape: Shape, scenario: Scenario, replications: int, rng: np.random.Generator) -> claim_data.StudyArrays:
    """`replications` synthetic studies of this shape: arrays (replications, cells, seeds)."""
    if replications < 1:
        raise UserError(f"replications must be 1 or more; got {replications}")
    size = (replications, len(shape.cells), shape.seeds)
    plateau, tau = _runs(shape, scenario, size, rng)
    curve = _curve(plateau, tau, np.arange(1, shape.epochs + 1))
    per_epoch = rng.binomial(shape.epoch_test_episodes, curve) / shape.epoch_test_episodes
    final = curve[..., -1]
    successes = rng.binomial(shape.test_episodes, final).astype(float)
    trials = np.full(size, float(shape.test_episodes))
    reference = shape.cells.index(Cell(100, 0, "REF"))
    threshold = stats.SPEED_FRACTION * (successes / trials)[:, reference, :].mean(axis=-1)
    episodes = np.arange(1, shape.epochs + 1) * shape.epoch_episodes
    time, _ = stats.episodes_to_reach(per_epoch, episodes, threshold[:, None, None], stats.RUNNING_WINDOW)
    return claim_data.StudyArrays(
        cells=shape.cells, successes=successes, trials=trials, auc=per_epoch.mean(axis=-1), time=time,
        resolution=float(shape.epoch_episodes),
    )


def interval_coverage(shape: Shape, scenario: Scenario, replications: int, rng: np.random.Generator,
                      truth_runs: int = 1_000_000) -> tuple[float, float]:
    """How often the reference's t interval over its seeds (with the evaluation-noise floor)
    covers the mean success of all its possible seeds, and how often its prediction interval
    covers the success of one new seed: (t coverage, prediction coverage). Both intervals
    are computed whatever the seed count, so that the minimums can be judged."""
    single = replace(shape, cells=(Cell(100, 0, "REF"),))
    last = np.array([shape.epochs])
    truth = float(_curve(*_runs(single, scenario, (truth_runs, 1, 1), rng), last).mean())
    final = _curve(*_runs(single, scenario, (replications, 1, shape.seeds + 1), rng), last)[..., 0]
    successes = rng.binomial(shape.test_episodes, final).astype(float)
    observed, new = successes[..., :-1] / shape.test_episodes, successes[..., -1] / shape.test_episodes
    floor = stats.seed_mean(stats.evaluation_variance(successes[..., :-1], shape.test_episodes))
    low, high = stats.t_interval(observed, floor, min_seeds=2)
    predicted_low, predicted_high = stats.prediction_interval(observed, min_seeds=2)
    covered = (low <= truth) & (truth <= high)
    predicted = (predicted_low <= new) & (new <= predicted_high)
    return float(np.mean(covered)), float(np.mean(predicted))


@dataclass(frozen=True)
class Rates:
    """Verdict counts per claim over `replications` synthetic studies."""

    shape: str
    scenario: str
    replications: int
    supported: np.ndarray  # (claims,)
    contradicted: np.ndarray
    not_run: np.ndarray  # the test could not run at this shape (needs more seeds or cells)
    any_false: int  # studies with at least one supported or contradicted verdict

    def as_dict(self) -> dict:
        return {
            "shape": self.shape, "scenario": self.scenario, "replications": self.replications,
            "supported": self.supported.tolist(), "contradicted": self.contradicted.tolist(),
            "not_run": self.not_run.tolist(), "any_verdict": self.any_false,
        }


def calibrate(shape: Shape, scenario: Scenario, replications: int, seed: int, n_permutations: int,
              block: int = 250) -> Rates:
    """Run the claim tests on `replications` synthetic studies, `block` at a time."""
    rng = np.random.default_rng(seed)
    supported = np.zeros(claim_data.CLAIM_COUNT, int)
    contradicted = np.zeros(claim_data.CLAIM_COUNT, int)
    not_run = np.zeros(claim_data.CLAIM_COUNT, int)
    any_verdict = 0
    done = 0
    while done < replications:
        count = min(block, replications - done)
        results = claim_tests.run_tests(draw_studies(shape, scenario, count, rng), n_permutations, seed + done)
        _, _, codes = claims.verdict_codes(results)
        supported += np.sum(codes == 1, axis=0)
        contradicted += np.sum(codes == -1, axis=0)
        not_run += np.array([count if result.needs_seeds or result.missing else 0 for result in results])
        any_verdict += int(np.sum(np.any(codes != 0, axis=-1)))
        done += count
    return Rates(shape.name, scenario.name, replications, supported, contradicted, not_run, any_verdict)


def with_seeds(shape: Shape, seeds: int) -> Shape:
    return replace(shape, name=f"{shape.name} ({seeds} seeds)", seeds=seeds)
