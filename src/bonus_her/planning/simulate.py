"""Synthetic studies for calibrating the claim tests: error rates under no effect, power under one.

A synthetic study has the shape of a real one (its cells, training seeds, test episodes and
learning-curve points) and draws every (cell, training seed) run from a model with a family
of variants (Scenario), so that the tests are checked against more than one idea of how
training seeds vary:

* the run's final success (plateau): expit(eta_cell + sigma_cell z) with z standard normal
  (the seed-to-seed variation on the logit scale, shrinking at the 0 and 1 bounds), or z
  Student t with 2 degrees of freedom (heavy tails), or a Beta law with the same median
  logit (skewed); a run may fail outright (final success 0.02), alone or with every other
  run of its training seed;
* z (and the speed draw w below) may be partly shared by all cells of one training seed,
  which train from the same initialisation and are tested on the same goals;
* its learning curve: a rise 1 - exp(-e / tau) at evaluation point e, or a logistic rise
  expit(4 (e - tau) / tau) that starts late, scaled so that it ends at the plateau p at the
  last point, with a time constant tau = tau_cell exp(omega w), w standard normal: seeds also
  learn at different speeds, and a scenario's success is its median final success whatever
  the speeds (a shift of a cell's plateau is the same shift of its final success);
* per-epoch test success Binomial(m, curve) / m on fresh goals, and a final evaluation
  Binomial(n, p) / n over all test episodes;
* the speed: episodes until the running mean of the curve stays at or above half the
  reference's mean final success (bonus_her.analysis.stats.episodes_to_reach, as the pipeline
  does), over a sequential study's first block of seeds when one is given (draw_studies).

Under a null scenario every cell is drawn like the reference, so no claim is true and any
supported or contradicted verdict is false. An effect scenario makes one claim true and
leaves the rest as in the null; the "paper" effect gives every cell the logit shift of its
success over the reference's in the paper's table, a "pattern" effect measured shifts. `calibrate` runs the package's own claim
tests (bonus_her.analysis.claims) on many such studies at once and counts the verdicts.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, replace
from importlib import resources

import numpy as np
from scipy import stats as scipy_stats
from scipy.special import expit, logit

from bonus_her.analysis import claim_data, claim_tests, claims, stats
from bonus_her.common.errors import UserError
from bonus_her.study.cells import Cell


def _paper_rows() -> list[dict[str, str]]:
    return list(csv.DictReader(resources.files("bonus_her").joinpath("data/paper_results.csv").read_text().splitlines()))


def paper_cells() -> tuple[Cell, ...]:
    text = resources.files("bonus_her").joinpath("data/paper_grid.csv").read_text()
    return tuple(Cell(int(p), int(row["bonus"]), row["stage"])
                 for row in csv.DictReader(text.splitlines()) for p in row["probabilities"].split())


def paper_shifts() -> dict[Cell, float]:
    """Per cell of the paper's results table, logit(its test success) - logit(the reference's)."""
    success = {Cell(int(row["probability"]), int(row["bonus"]), row["stage"]): float(row["test_success_rate"])
               for row in _paper_rows()}
    reference = float(logit(success[Cell(100, 0, "REF")]))
    return {cell: float(logit(value)) - reference for cell, value in success.items()}


_PAPER_SHIFTS = paper_shifts()  # read once: every synthetic study of the paper scenario asks


def paper_shift(cell: Cell) -> float:
    """The paper's shift for a cell, or for a cell it did not report, the mean of its series'."""
    if cell in _PAPER_SHIFTS:
        return _PAPER_SHIFTS[cell]
    series = [shift for other, shift in _PAPER_SHIFTS.items() if other.series == cell.series]
    if not series:
        raise UserError(f"the paper reports no cell of series {cell.series}; cannot give {cell.label} its effect")
    return float(np.mean(series))


# The paper's own effect size: the median over its negative-bonus cells of their logit shift
# over the reference (0.71: 0.60 test success against 0.39 at the median).
PAPER_SIZE = round(float(np.median([shift for cell, shift in _PAPER_SHIFTS.items() if cell.bonus < 0])), 2)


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
    test_seeds: int = 5  # the final evaluation's test seeds, test_episodes / test_seeds episodes each


# config/quick.yaml (2 seeds, 5 x 50 test episodes, 3 epochs of 40 episodes), config/study.yaml
# (4 cells, its first block of 8 seeds, 5 x 100 test episodes, 50 epochs of 160 episodes with
# 80 test episodes each; with_seeds gives its later looks) and config.yaml's paper grid with
# its one seed; tests keep each in step with its file.
# The paper's 480 epochs of 40 test episodes are drawn as 48 points of 400 (10 epochs pooled):
# the area under the curve, the only curve statistic a one-seed study can test, has the same
# distribution, at a tenth of the draws.
QUICK_CELLS = _cells("0:-10:NG", "50:-10:NG", "0:-5:NG", "50:-5:NG", "0:-1:B", "50:-1:B", "100:0:REF",
                     "0:+1:B", "50:+1:B")
SHAPES = {
    "quick": Shape("quick", QUICK_CELLS, 2, 250, 3, 40, 40),
    "study": Shape("study", _cells("0:-10:NG", "50:-10:NG", "100:0:REF", "50:+1:B"), 16, 500, 50, 160, 80),
    "paper": Shape("paper", paper_cells(), 1, 5000, 48, 2000, 400),
}


PLATEAU_LAWS = ("logit-normal", "heavy-tailed", "beta")
CURVES = ("exponential", "logistic")
FAILED_SUCCESS = 0.02
TAIL_DF = 2  # Student t degrees of freedom of the heavy-tailed law: no finite variance
BETA_CONCENTRATION = 5.0  # a + b of the Beta law at the scenario's seed_sd (Beta(3, 2) at 0.6)


@dataclass(frozen=True)
class Scenario:
    """Per-cell parameters of the run model, as functions of the cell (see the module docstring)."""

    name: str
    success: float = 0.6  # the reference's success plateau, median over seeds
    seed_sd: float = 0.4  # sigma, logit scale
    speed_sd: float = 0.3  # omega, log scale
    time_constant: float = 0.25  # tau of the reference, as a fraction of the epochs
    plateau_law: str = "logit-normal"  # one of PLATEAU_LAWS
    curve: str = "exponential"  # one of CURVES
    fail_rate: float = 0.0  # chance that a run fails outright, alone
    seed_fail_rate: float = 0.0  # chance that a training seed fails in every cell
    shared: float = 0.0  # share of the variance of z and w common to all cells of one training seed
    negative_shared: float = 0.0  # a further share common to the negative-bonus cells of a seed only
    reference_sd: float | None = None  # the reference's own sigma (None: seed_sd)
    test_seed_sd: float = 0.0  # logit sd of a test seed's success around its run's: beyond binomial
    effect: str = ""  # which claim the scenario makes true: "" (none), "claim1".."claim5", "paper" or "pattern"
    size: float = 1.0  # effect size: logit shift of success, or log factor of speed
    # The "pattern" effect's logit shift of median final success per cell label (unlisted: 0).
    shifts: tuple[tuple[str, float], ...] = ()
    # Verdicts (claim, +1 supported / -1 contradicted) that are right in this scenario although
    # it makes no claim true by design (a reference with its own spread makes claim 3 true).
    right_verdicts: tuple[tuple[int, int], ...] = ()

    def __post_init__(self) -> None:
        shares = (self.shared, self.negative_shared, self.shared + self.negative_shared)
        if self.plateau_law not in PLATEAU_LAWS or self.curve not in CURVES or not all(0 <= v <= 1 for v in shares):
            raise UserError(f"scenario {self.name!r}: plateau_law must be one of {PLATEAU_LAWS}, curve one of "
                            f"{CURVES}, shared and negative_shared in [0, 1] with a sum of at most 1; got "
                            f"{self.plateau_law!r}, {self.curve!r}, {self.shared}, {self.negative_shared}")

    def cell_parameters(self, cell: Cell, cells: tuple[Cell, ...]) -> tuple[float, float, float]:
        """(eta, sigma, tau factor) of a cell."""
        eta, sigma, tau = float(logit(self.success)), self.seed_sd, 1.0
        if cell.is_reference and self.reference_sd is not None:
            sigma = self.reference_sd
        most_adverse = {series: min(c.probability for c in cells if c.series == series and c.bonus < 0)
                        for series in {c.series for c in cells if c.bonus < 0}}
        if self.effect == "claim1" and (cell.bonus < 0):
            top = np.log1p(max(claim_tests.pressure(c) for c in cells))
            tau = float(np.exp(-self.size * np.log1p(claim_tests.pressure(cell)) / top))
        elif self.effect == "claim2" and cell.bonus < 0:
            eta, tau = eta + self.size, float(np.exp(-self.size / 2))
        elif self.effect == "claim3" and cell.bonus < 0:
            sigma = self.seed_sd / (1 + 2 * self.size)
        elif self.effect == "claim4" and cell.bonus < 0 and cell.probability != most_adverse[cell.series]:
            eta = eta + self.size
        elif self.effect == "claim5" and cell.bonus > 0:
            eta, tau = eta - self.size, float(np.exp(self.size / 2))
        elif self.effect == "paper" and not cell.is_reference:
            eta = eta + paper_shift(cell)
        elif self.effect == "pattern":
            eta = eta + dict(self.shifts).get(cell.label, 0.0)
        return eta, sigma, tau


NULL_SCENARIOS = (
    Scenario("null, mid-range success"),
    Scenario("null, near the ceiling", success=0.97, seed_sd=0.8),
    Scenario("null, Beta plateaus", plateau_law="beta"),
    Scenario("null, heavy tails near the ceiling", success=0.9, seed_sd=0.5, plateau_law="heavy-tailed"),
    Scenario("null, 1 run in 10 fails", fail_rate=0.1),
    Scenario("null, 1 training seed in 10 fails in every cell", seed_fail_rate=0.1),
    Scenario("null, late learners", curve="logistic", speed_sd=0.6),
    Scenario("null, a shared seed effect", shared=0.7),
    Scenario("null, negative cells 95% correlated within a seed", negative_shared=0.95),
    # At 0.5 a logit-normal plateau has mean and median 0.5 whatever its sigma: the reference
    # differs in spread only. Claim 3 is then true; and a wide reference has more runs that
    # never reach half its mean success, so it is slower, and the positive cell faster (claim
    # 5 contradicted).
    Scenario("null, the reference with twice the seed spread", success=0.5, seed_sd=0.5, reference_sd=1.0,
             right_verdicts=((3, 1), (5, -1))),
    Scenario("null, 1 run in 4 fails", fail_rate=0.25),
    Scenario("null, overdispersed test seeds", test_seed_sd=0.5),
    Scenario("null, heavily censored time to level", seed_sd=1.5, curve="logistic", speed_sd=0.6,
             time_constant=0.5),
)
# An effect of size s shifts the logit of final success by s (claim 2: every negative-bonus cell;
# claim 4: each negative series but its most adverse cell; claim 5: the positive cells, down),
# makes a cell learn e^(s/2) times faster (claim 2) or slower (claim 5), makes the most
# adverse cells learn e^s times faster (claim 1, less pressure less), and divides the
# negative-bonus cells' seed spread by 1 + 2s (claim 3). At s = PAPER_SIZE (0.71): 0.60 ->
# 0.75 (or 0.43) test success, 1.4x faster or slower.
EFFECT_SIZES = (PAPER_SIZE, 1.0, 2.0)


def effect_scenario(claim: int, size: float, base: Scenario = NULL_SCENARIOS[0]) -> Scenario:
    return replace(base, name=f"claim {claim} true, size {size:g}" + ("" if base == NULL_SCENARIOS[0] else
                                                                     f" ({base.name.removeprefix('null, ')})"),
                   effect=f"claim{claim}", size=size)


def paper_scenario(base: Scenario = NULL_SCENARIOS[0]) -> Scenario:
    """Every cell's median final success as far from the reference's (logit) as in the paper's
    table, at the reference's speeds: claims 1, 2, 4 and 5 are true there for the study's cells
    (its -10:NG series peaks at P = 50), claim 3 is false."""
    return replace(base, name="the paper's table", effect="paper", right_verdicts=((1, 1), (2, 1), (4, 1), (5, 1)))


def pattern_scenario(base: Scenario, name: str, shifts: dict[str, float], scale: float = 1.0) -> Scenario:
    """Listed cells' median final success shifted (logit) by `scale` times their shifts, at the
    reference's speeds and spread (scale 0.5: halfway to no effect); no verdict listed right."""
    if not (np.isfinite(scale) and scale >= 0) or not all(np.isfinite(v) for v in shifts.values()):
        raise UserError(f"scenario {name!r}: shifts must be finite and scale finite >= 0; got {shifts}, {scale}")
    return replace(base, name=name, effect="pattern", right_verdicts=(),
                   shifts=tuple((label, scale * float(shift)) for label, shift in sorted(shifts.items())))


def _draws(size: tuple[int, int, int], shared: float, rng: np.random.Generator, negative: np.ndarray,
           negative_shared: float = 0.0) -> np.ndarray:
    """Standard normal draws for runs (.., cells, seeds): a share of the variance common to a
    seed, and a further share common to a seed's negative-bonus cells (`negative`: a mask)."""
    common = rng.standard_normal((size[0], 1, size[2]))
    common_negative = rng.standard_normal((size[0], 1, size[2]))
    among = np.where(negative[None, :, None], negative_shared, 0.0)
    return (np.sqrt(shared) * common + np.sqrt(among) * common_negative
            + np.sqrt(1 - shared - among) * rng.standard_normal(size))


def _runs(shape: Shape, scenario: Scenario, size: tuple[int, int, int],
          rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Each run's success plateau and learning time constant, for runs (.., cells, seeds)."""
    params = np.array([scenario.cell_parameters(cell, shape.cells) for cell in shape.cells])
    eta, sigma, tau_factor = (params[:, i][None, :, None] for i in range(3))
    negative = np.array([cell.bonus < 0 for cell in shape.cells])
    z = _draws(size, scenario.shared, rng, negative, scenario.negative_shared)
    if scenario.plateau_law == "heavy-tailed":
        plateau = expit(eta + sigma * z / np.sqrt(rng.chisquare(TAIL_DF, size) / TAIL_DF))
    elif scenario.plateau_law == "beta":
        # Its median at expit(eta), its concentration shrinking the spread as sigma does.
        concentration = BETA_CONCENTRATION * (scenario.seed_sd / sigma) ** 2
        median = expit(eta)
        a = 1 / 3 + median * (concentration - 2 / 3)  # a Beta(a, b) has median ~ (a - 1/3) / (a + b - 2/3)
        plateau = scipy_stats.beta.ppf(scipy_stats.norm.cdf(z), a, concentration - a)
    else:
        plateau = expit(eta + sigma * z)
    failed = (rng.random(size) < scenario.fail_rate) | (rng.random((size[0], 1, size[2])) < scenario.seed_fail_rate)
    plateau = np.where(failed, FAILED_SUCCESS, plateau)
    speed = np.exp(scenario.speed_sd * _draws(size, scenario.shared, rng, negative, scenario.negative_shared))
    tau = scenario.time_constant * shape.epochs * tau_factor * speed
    return plateau, tau


def _rise(tau: np.ndarray, points: np.ndarray, curve: str) -> np.ndarray:
    t = tau[..., None]
    return expit(4 * (points - t) / t) if curve == "logistic" else -np.expm1(-points / t)


def _curve(plateau: np.ndarray, tau: np.ndarray, points: np.ndarray, curve: str = "exponential") -> np.ndarray:
    """True success at the evaluation points (1-based epochs), ending at the plateau at the last."""
    return plateau[..., None] * _rise(tau, points, curve) / _rise(tau, points[-1:], curve)


def _final_successes(shape: Shape, scenario: Scenario, final: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A run's test successes over its test seeds: binomial per test seed, each test seed's
    rate off the run's by a logit-normal amount (test_seed_sd; 0 is one binomial draw)."""
    if scenario.test_seed_sd == 0:
        return rng.binomial(shape.test_episodes, final).astype(float)
    per_seed = shape.test_episodes // shape.test_seeds
    shifted = expit(logit(final)[..., None] + scenario.test_seed_sd * rng.standard_normal((*final.shape, shape.test_seeds)))
    return rng.binomial(per_seed, shifted).sum(axis=-1).astype(float)


def draw_studies(shape: Shape, scenario: Scenario, replications: int, rng: np.random.Generator,
                 level_seeds: int | None = None) -> claim_data.StudyArrays:
    """`replications` synthetic studies of this shape: arrays (replications, cells, seeds); the speed
    level from the reference's first `level_seeds` seeds (all if None), as the pipeline's first block."""
    if replications < 1:
        raise UserError(f"replications must be 1 or more; got {replications}")
    size = (replications, len(shape.cells), shape.seeds)
    plateau, tau = _runs(shape, scenario, size, rng)
    curve = _curve(plateau, tau, np.arange(1, shape.epochs + 1), scenario.curve)
    per_epoch = rng.binomial(shape.epoch_test_episodes, curve) / shape.epoch_test_episodes
    successes = _final_successes(shape, scenario, curve[..., -1], rng)
    trials = np.full(size, float(shape.test_episodes))
    reference = shape.cells.index(Cell(100, 0, "REF"))
    threshold = stats.SPEED_FRACTION * (successes / trials)[:, reference, :level_seeds].mean(axis=-1)
    episodes = np.arange(1, shape.epochs + 1) * shape.epoch_episodes
    time, _ = stats.episodes_to_reach(per_epoch, episodes, threshold[:, None, None], stats.RUNNING_WINDOW)
    return claim_data.StudyArrays(cells=shape.cells, successes=successes, trials=trials, auc=per_epoch.mean(axis=-1),
                                  time=time)


@dataclass(frozen=True)
class Coverage:
    """How often each 95% interval over a cell's training seeds covers what it claims to."""

    t_interval: float  # the t interval (with the evaluation-noise floor): the mean over all seeds
    prediction: float  # the prediction interval: the success of one new seed
    median: float  # the order-statistic interval: the median over all seeds (NaN below 6 seeds)


def interval_coverage(shape: Shape, scenario: Scenario, replications: int, rng: np.random.Generator,
                      truth_runs: int = 1_000_000) -> Coverage:
    """Coverage of the reference cell's intervals, each computed whatever the seed count (the
    t and prediction intervals from 2 seeds), so that the minimums can be judged. The truths
    (mean and median over seeds) come from `truth_runs` draws with the same evaluation."""
    single = replace(shape, cells=(Cell(100, 0, "REF"),))
    last = np.array([shape.epochs])

    def observed_success(runs: int, seeds: int) -> np.ndarray:
        final = _curve(*_runs(single, scenario, (runs, 1, seeds), rng), last, scenario.curve)[..., 0]
        return rng.binomial(shape.test_episodes, final).astype(float)

    population = observed_success(truth_runs, 1) / shape.test_episodes
    mean, median = float(population.mean()), float(np.median(population))
    successes = observed_success(replications, shape.seeds + 1)
    observed, new = successes[..., :-1] / shape.test_episodes, successes[..., -1] / shape.test_episodes
    floor = stats.seed_mean(stats.evaluation_variance(successes[..., :-1], shape.test_episodes))
    low, high = stats.t_interval(observed, floor, min_seeds=2)
    predicted_low, predicted_high = stats.prediction_interval(observed, min_seeds=2)
    median_low, median_high = stats.median_interval(observed)
    return Coverage(
        t_interval=float(np.mean((low <= mean) & (mean <= high))),
        prediction=float(np.mean((predicted_low <= new) & (new <= predicted_high))),
        median=float(np.mean((median_low <= median) & (median <= median_high))) if shape.seeds >= stats.MIN_SEEDS_MEDIAN
        else float("nan"),
    )


@dataclass(frozen=True)
class Rates:
    """Verdict counts per claim over `replications` synthetic studies."""

    shape: str
    scenario: str
    replications: int
    supported: np.ndarray  # (claims,)
    contradicted: np.ndarray
    false: np.ndarray  # supported or contradicted where the scenario makes that verdict wrong
    not_run: np.ndarray  # the test could not run at this shape (needs more seeds or cells)
    any_false: int  # studies with at least one false verdict

    def as_dict(self) -> dict:
        return {
            "shape": self.shape, "scenario": self.scenario, "replications": self.replications,
            "supported": self.supported.tolist(), "contradicted": self.contradicted.tolist(),
            "false": self.false.tolist(), "not_run": self.not_run.tolist(), "any_false": self.any_false,
        }


def false_verdicts(codes: np.ndarray, scenario: Scenario) -> np.ndarray:
    """Which verdict codes (..., claims) are false in a scenario: every verdict of a claim it
    does not make true, but those it lists as right."""
    wrong = codes != 0
    truth = {f"claim{claim}": claim for claim in range(1, claim_data.CLAIM_COUNT + 1)}.get(scenario.effect)
    for claim, code in (*scenario.right_verdicts, *([(truth, 1)] if truth else [])):
        wrong[..., claim - 1] &= codes[..., claim - 1] != code
    return wrong


def calibrate(shape: Shape, scenario: Scenario, replications: int, seed: int, n_permutations: int,
              block: int = 250) -> Rates:
    """Run the claim tests on `replications` synthetic studies, `block` at a time."""
    rng = np.random.default_rng(seed)
    supported, contradicted, false, not_run = (np.zeros(claim_data.CLAIM_COUNT, int) for _ in range(4))
    any_false = 0
    done = 0
    while done < replications:
        count = min(block, replications - done)
        results = claim_tests.run_tests(draw_studies(shape, scenario, count, rng), n_permutations, seed + done)
        _, _, codes = claims.verdict_codes(results)
        supported += np.sum(codes == 1, axis=0)
        contradicted += np.sum(codes == -1, axis=0)
        wrong = false_verdicts(codes, scenario)
        false += np.sum(wrong, axis=0)
        not_run += np.array([count if result.needs_seeds or result.missing else 0 for result in results])
        any_false += int(np.sum(np.any(wrong, axis=-1)))
        done += count
    return Rates(shape.name, scenario.name, replications, supported, contradicted, false, not_run, any_false)


def with_seeds(shape: Shape, seeds: int) -> Shape:
    return replace(shape, name=f"{shape.name} ({seeds} seeds)", seeds=seeds)
