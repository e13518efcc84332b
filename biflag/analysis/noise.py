"""Thermal noise (notebook 08): how learned strokes fare under noise, and whether the flagella stay in sync.

* `flagellum_phases`: a phase for each flagellum bead from its loop in the swimmer's
  own frame (bead 3 mirrored, so that synchronous, mirror-symmetric beating gives equal
  phases), advancing 2 pi per stroke.
* `synchrony`: stroke frequency from the phases, the phase-locking index
  |<exp(i (phi2 - phi3))>| and the rate of phase slips (the difference moving by a
  whole turn, counted with hysteresis so that jitter about a half turn is no slip).
* `robustness`: a policy under thermal noise at several kT, over many realizations:
  fitness, stroke-averaged speed, frequency and synchrony, mean and standard error, and
  how often and how deep its beads overlapped (`stroke_gone`, `slips_begin`, `sync_lost`,
  `speed_halved` read the levels off its rows).
* `phase_diffusion`: the diffusion coefficient of the phase difference, from long realizations.
* `time_step_check`: the mean fitness at dt, dt/2 and dt/4 (is a level's answer Euler's?).
* `head_to_head`: several policies in the same realizations (paired), e.g. one trained
  under noise against the noise-free one.

Beads that overlap under noise move with the generalized Rotne-Prager-Yamakawa
mobility and their arms' springs push them apart (`biflag.model.kernel`): nothing stops.

The realizations used here come from `thermal_kicks([EVALUATION, r])`, a stream of
their own, so that a policy is never evaluated in the noise it was trained in.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple, TypeVar

import numpy as np

from biflag.analysis.policy_maps import fit_analytic
from biflag.data import results
from biflag.data.results import DATA
from biflag.model import metrics, rewards
from biflag.model.hydro import overlap_depth
from biflag.model.kernel import population_integrals, simulate
from biflag.model.params import ANALYSIS_STEPS, ROOM_KT, TRAINING_STEPS, TRANSIENT, Params, thermal_kicks
from biflag.model.policies import Policy
from biflag.model.trajectory import Trajectory
from biflag.storage import read_csv

#: Entropy tag of the evaluation realizations (not a training seed).
EVALUATION = 0xE7A1

#: Noise levels kT / (f_max R_f) of the robustness study: room temperature, then log-spaced by
#: quarter decades up to 0.737 (1800 times room temperature), where every learned stroke is gone
#: (`stroke_gone`; at 0.414 five of the twelve were not). Whether the answers at a level depend on
#: the time step: `time_step_check`.
KT_LEVELS = tuple(float(f"{ROOM_KT * 10 ** (k / 4):.3g}") for k in range(14))

#: A stroke is gone where its mean fitness falls below this fraction of the noise-free one.
GONE = 0.25

#: A phase slip: the (stroke-averaged) phase difference has moved this many turns (below 1, so that a slip from
#: one locked state to the next, exactly a turn, is not missed for its jitter).
SLIP_TURNS = 0.75


class Verdict(enum.Enum):
    """The noise study's verdicts, in the words its tables print."""

    FASTER = "faster"  # a paired gain above 2 s.e. (`verdict`)
    SLOWER = "slower"
    SAME = "same"
    UNTESTED = "untested"  # no standard error: nothing decided
    BEFORE = "before"  # synchrony lost before the speed halves (`Robustness.verdict`)
    AFTER = "after"
    TOGETHER = "together"
    NOT_LOST = "not lost"  # synchrony kept while the speed halves
    NEITHER = "neither"
    AGREES = "agrees"  # the time step's refinements agree (`TimeStep.verdict`)
    DEPENDS_ON_DT = "depends on dt"
    DIFFUSES = "D > 0"  # the phase difference diffuses (`Diffusion.verdict`)
    NO_DIFFUSION = "D ~ 0"


#: The noise study's tables under the old contact model, where a swimmer stopped as its beads touched: written
#: by biflag 0.5.0 (commit 81c1372, notebook 08's noise_robustness.csv and noise_training.csv) from the
#: noise-trained runs it shipped, which were then retrained on this model. Kept to show what the contact model
#: changes (`stop_rule_tables`); its "collisions" and "*_collided" columns count realizations that stopped.
STOP_RULE = DATA / "noise_stop_rule"


def stop_rule_tables(data: Path = STOP_RULE) -> tuple[list[dict], list[dict]]:
    """(robustness rows, noise-training rows) of the old contact model, each file checked against its manifest."""
    return tuple(read_csv(results.checked(Path(data) / name, data))
                 for name in ("noise_robustness.csv", "noise_training.csv"))


def evaluation_kicks(realizations: int, steps: int, first: int = 0) -> np.ndarray:
    """The evaluation realizations first, ..., first + realizations - 1: (realizations, steps, 6)."""
    return np.stack([thermal_kicks([EVALUATION, r], steps) for r in range(first, first + realizations)])


def _running_mean(x: np.ndarray, window: int) -> np.ndarray:
    """Centred running mean along axis 0 over `window` samples (shorter at the ends)."""
    c = np.cumsum(np.concatenate([np.zeros((1, *x.shape[1:])), x]), axis=0)
    n = len(x)
    lo = np.arange(n) - window // 2
    lo, hi = np.clip(lo, 0, n), np.clip(lo + window, 0, n)
    return (c[hi] - c[lo]) / (hi - lo)[:, None]


def flagellum_phases(traj: Trajectory, period_steps: int, transient: int = TRANSIENT) -> tuple[np.ndarray, np.ndarray]:
    """Unwrapped phases (steps - transient + 1,) of flagellum beads 2 and 3 after the transient.

    The swimmer's frame: x along the direction from the body to the flagella's
    midpoint, averaged over one stroke period (`period_steps`) so that the frame turns
    with the swimmer, not with its stroke. Each bead's position relative to the body
    (bead 3 mirrored) traces a loop per stroke; its phase is the angle about the loop's
    centre, each coordinate scaled by its spread.
    """
    r = traj.positions[transient:]
    axis = _running_mean((r[:, 1] + r[:, 2]) / 2 - r[:, 0], period_steps)
    e = axis / np.linalg.norm(axis, axis=1)[:, None]
    n = np.stack([-e[:, 1], e[:, 0]], axis=1)
    phases = []
    for bead, mirror in ((1, 1.0), (2, -1.0)):
        rel = r[:, bead] - r[:, 0]
        a, p = np.einsum("nd,nd->n", rel, e), mirror * np.einsum("nd,nd->n", rel, n)
        phases.append(np.unwrap(np.arctan2((p - p.mean()) / p.std(), (a - a.mean()) / a.std())))
    return phases[0], phases[1]


def count_slips(difference: np.ndarray, window: int = 1) -> int:
    """Phase slips in a phase difference (radians): each time its running mean over `window` samples (a stroke
    period in `synchrony`, so that noise within a stroke averages out) has moved SLIP_TURNS from where the start
    or the last slip left it, which then moves by a whole turn. A wander of half a turn and back is no slip,
    jitter about a slip's end no second."""
    turns = _running_mean(difference[:, None] / (2 * np.pi), window)[:, 0]
    level, slips = turns[0], 0
    for t in turns:
        if abs(t - level) >= SLIP_TURNS:
            level, slips = level + np.sign(t - level), slips + 1
    return slips


def synchrony(traj: Trajectory, period_steps: int, transient: int = TRANSIENT) -> dict[str, float]:
    """Frequency, phase-locking index, slips per stroke and the phase differences of a noisy stroke."""
    phi2, phi3 = flagellum_phases(traj, period_steps, transient)
    duration = (traj.steps - transient) * traj.params.dt
    strokes = (phi2[-1] - phi2[0] + phi3[-1] - phi3[0]) / (4 * np.pi)
    difference = phi2 - phi3
    slips = count_slips(difference, period_steps)
    return {
        "frequency": strokes / duration,
        "locking": float(np.abs(np.mean(np.exp(1j * difference)))),
        "slips_per_stroke": slips / max(strokes, 1.0),
        "difference": np.angle(np.exp(1j * difference)),
    }


def _mean_se(values: list[float]) -> tuple[float, float]:
    """Mean and standard error (NaN for no values; the error NaN for one: one value says nothing of its spread)."""
    x = np.asarray(values, dtype=float)
    if not len(x):
        return float("nan"), float("nan")
    return float(x.mean()), float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")


@dataclass(frozen=True)
class Level:
    """`robustness` at one kT: means and standard errors over its realizations (errors 0 without noise: one
    exact value)."""

    kT: float
    realizations: int
    fitness: float  # the training fitness over the first 10^4 steps
    fitness_se: float
    speed: float  # x1's mean velocity after the transient
    speed_se: float
    frequency: float  # `synchrony`'s, in the frame of the noise-free stroke's period
    frequency_se: float
    locking: float
    locking_se: float
    slips_per_stroke: float
    slips_per_stroke_se: float
    overlapping: int  # realizations in which two beads overlapped at some step
    overlap_fraction: float  # the mean fraction of steps that began with an overlap
    deepest_overlap: float  # R_i + R_j - r_ij of any realization, R_f (0 if none)
    differences: np.ndarray = field(repr=False)  # the phase differences, pooled (for histograms)


def robustness(
    policy: Policy, params: Params, pos0: np.ndarray, kTs: tuple[float, ...] = (0.0, *KT_LEVELS),
    realizations: int = 32, steps: int = ANALYSIS_STEPS, transient: int = TRANSIENT,
) -> list[Level]:
    """The policy from pos0 under each kT: one `Level` per kT, over `realizations` realizations."""
    quiet = simulate(policy, replace(params, kT=0.0), steps, pos0)
    period_steps = max(int(round(1 / synchrony(quiet, 200, transient)["frequency"] / params.dt)), 1)
    kicks = evaluation_kicks(realizations, steps)
    rows = []
    for kT in kTs:
        noisy, n = replace(params, kT=kT), realizations if kT else 1
        samples = {"fitness": [], "speed": [], "frequency": [], "locking": [], "slips_per_stroke": []}
        differences, depths = [np.zeros(0)], []
        for r in range(n):
            traj = simulate(policy, noisy, steps, pos0, kicks=kicks[r] if kT else None)
            s = synchrony(traj, period_steps, transient)
            x = traj.positions[:, 0, 0]
            samples["fitness"].append(metrics.fitness(traj, TRAINING_STEPS))  # the window's, as the kernel sums it
            samples["speed"].append((x[-1] - x[transient]) / ((steps - transient) * params.dt))
            for key in ("frequency", "locking", "slips_per_stroke"):
                samples[key].append(s[key])
            differences.append(s["difference"])
            depths.append(overlap_depth(traj.positions[:-1], params.radii))
        means = {}
        for key, values in samples.items():
            mean, se = _mean_se(values)
            means |= {key: mean, f"{key}_se": se if kT else 0.0}
        rows.append(Level(kT=kT, realizations=n, **means, overlapping=int(sum(d.max() > 0 for d in depths)),
                          overlap_fraction=float(np.mean([np.mean(d > 0) for d in depths])),
                          deepest_overlap=float(max(max(d.max() for d in depths), 0.0)),
                          differences=np.concatenate(differences)))
    return rows


def stroke_gone(rows: Sequence[Level]) -> float | None:
    """The lowest kT at which the stroke is gone: mean fitness below GONE of the noise-free one (rows[0], kT = 0),
    or no stroke to measure (frequency not positive beyond 2 s.e.); None if it survives every level."""
    f0 = rows[0].fitness
    gone = [r.kT for r in rows[1:] if r.fitness < GONE * f0 or not r.frequency > 2 * np.nan_to_num(r.frequency_se)]
    return min(gone) if gone else None


def slips_begin(rows: Sequence[Level]) -> float | None:
    """The lowest kT at which phase slips appear: a slip rate above zero by more than 2 s.e.; None if never."""
    slipping = [r.kT for r in rows[1:] if r.slips_per_stroke > 2 * np.nan_to_num(r.slips_per_stroke_se)]
    return min(slipping) if slipping else None


def sync_lost(rows: Sequence[Level], max_slips: float = 0.01, min_locking: float = 0.5) -> float | None:
    """The lowest kT at which synchrony is lost (more than max_slips slips per stroke or locking below
    min_locking), among the levels where the stroke is not gone; None if it holds at all of them."""
    gone = stroke_gone(rows)
    lost = [r.kT for r in rows if (gone is None or r.kT < gone)
            and not (r.slips_per_stroke <= max_slips and r.locking >= min_locking)]
    return min(lost) if lost else None


def speed_halved(rows: Sequence[Level]) -> float | None:
    """The lowest kT at which the mean fitness is below half the noise-free one; None if never."""
    half = [r.kT for r in rows[1:] if r.fitness < 0.5 * rows[0].fitness]
    return min(half) if half else None


@dataclass(frozen=True)
class Robustness:
    """A noise-free policy under noise (`summary` of its `robustness`): per level, relative to the noise-free
    fitness, and the levels at which each change first shows (None: not in the range studied)."""

    rb: float
    mode: str
    realizations: int
    levels: tuple[float, ...]  # kT, the first 0 (noise-free)
    fitness: tuple[float, ...]  # mean fitness over the noise-free one
    fitness_se: tuple[float, ...]
    locking: tuple[float, ...]
    slips: tuple[float, ...]  # slips per stroke
    deepest_overlap: tuple[float, ...]  # R_f
    slips_begin: float | None
    sync_lost: float | None
    speed_halved: float | None
    stroke_gone: float | None

    def at(self, kT: float) -> int | None:
        """The index of level kT (to the 3 significant figures the levels have), None if it was not studied."""
        return next((i for i, k in enumerate(self.levels) if math.isclose(k, kT, rel_tol=5e-3)), None)

    @property
    def verdict(self) -> Verdict:
        """Is synchrony lost before the speed halves? before, after, together; "not lost" while the speed
        halves, "neither" if neither happens (in the range studied)."""
        lost, half = self.sync_lost, self.speed_halved
        if lost is None:
            return Verdict.NEITHER if half is None else Verdict.NOT_LOST
        if half is None or lost < half:
            return Verdict.BEFORE
        return Verdict.AFTER if lost > half else Verdict.TOGETHER


def summary(rb: float, mode: str, levels: Sequence[Level]) -> Robustness:
    """The `Robustness` of (R_b, mode) from its `robustness` levels (kT = 0 among them)."""
    levels = sorted(levels, key=lambda r: r.kT)
    f0 = levels[0].fitness
    return Robustness(rb, mode, levels[-1].realizations, tuple(r.kT for r in levels),
                      tuple(r.fitness / f0 for r in levels), tuple(r.fitness_se / f0 for r in levels),
                      tuple(r.locking for r in levels), tuple(r.slips_per_stroke for r in levels),
                      tuple(r.deepest_overlap for r in levels), slips_begin(levels), sync_lost(levels),
                      speed_halved(levels), stroke_gone(levels))


@dataclass(frozen=True)
class Diffusion:
    """The phase difference's diffusion coefficient at one level (`phase_diffusion`), rad² per unit time."""

    rb: float
    mode: str
    kT: float
    realizations: int
    steps: int
    D: float
    D_se: float

    @property
    def verdict(self) -> Verdict:
        """D > 0 (above 2 s.e.: the phase difference diffuses), D ~ 0 (consistent with zero: no diffusion seen,
        which is not proof of locking at this resolution), or untested (no spread between the blocks)."""
        return Verdict.UNTESTED if not self.D_se > 0 else Verdict.DIFFUSES if self.D > 2 * self.D_se \
            else Verdict.NO_DIFFUSION


def phase_diffusion(
    policy: Policy, params: Params, pos0: np.ndarray, kTs: Sequence[float], realizations: int = 16,
    steps: int = 100_000, transient: int = TRANSIENT, mode: str = "S",
) -> list[Diffusion]:
    """The diffusion coefficient D of the phase difference phi2 - phi3 at each kT (rad^2 per unit time), of the
    policy of `mode` at params.R_b.

    Var(phi2 - phi3)(t) over realizations grows as 2 D t once the phases wander freely; D is half the slope of
    a least-squares line through the variance over the second half of the record, where the start's transient
    no longer counts. Its standard error: from the spread of D over 4 blocks of the realizations.
    """
    quiet = simulate(policy, replace(params, kT=0.0), ANALYSIS_STEPS, pos0)
    period_steps = max(int(round(1 / synchrony(quiet, 200, transient)["frequency"] / params.dt)), 1)
    kicks = evaluation_kicks(realizations, steps, first=1000)  # realizations of their own, long
    rows = []
    for kT in kTs:
        noisy = replace(params, kT=kT)
        diffs = []
        for r in range(realizations):
            phi2, phi3 = flagellum_phases(simulate(policy, noisy, steps, pos0, kicks=kicks[r]), period_steps,
                                          transient)
            diffs.append(phi2 - phi3)
        diffs = np.array(diffs)
        t = np.arange(diffs.shape[1]) * params.dt
        late = slice(diffs.shape[1] // 2, None)

        def coefficient(block: np.ndarray) -> float:
            return float(np.polyfit(t[late], block.var(axis=0)[late], 1)[0] / 2)

        blocks = [coefficient(b) for b in np.array_split(diffs, 4)]
        rows.append(Diffusion(params.R_b, mode, kT, realizations, steps, coefficient(diffs),
                              float(np.std(blocks, ddof=1) / np.sqrt(len(blocks)))))
    return rows


@dataclass(frozen=True)
class TimeStep:
    """The mean fitness at one level with dt, dt/2, dt/4 (`time_step_check`)."""

    rb: float
    mode: str
    kT: float
    refinements: tuple[int, ...]
    fitness: tuple[float, ...]
    fitness_se: tuple[float, ...]

    @property
    def verdict(self) -> Verdict:
        """Whether every refinement's mean fitness agrees with the coarsest one's within 2 combined s.e."""
        f, se = self.fitness, self.fitness_se
        agrees = all(abs(f[i] - f[0]) <= 2 * np.hypot(se[i], se[0]) for i in range(1, len(f)))
        return Verdict.AGREES if agrees else Verdict.DEPENDS_ON_DT


def time_step_check(
    policy: Policy, params: Params, kT: float, realizations: int = 64, refinements: Sequence[int] = (1, 2, 4),
    mode: str = "S",
) -> TimeStep:
    """The mean training fitness at kT with the time step dt / n (n in refinements, over the same window T_T), of
    the policy of `mode` at params.R_b.

    Each refinement draws its own realizations (its steps are other random numbers), so the means are
    independent: they agree where their difference is within 2 combined standard errors.
    """
    rows = []
    for n in refinements:
        fine = replace(params, kT=kT, dt_over_tau=params.dt_over_tau / n)
        steps = TRAINING_STEPS * n
        kicks = np.stack([thermal_kicks([EVALUATION, n, r], steps) for r in range(realizations)])
        w = population_integrals([policy] * realizations, fine, fine.initial_positions(), steps, kicks=kicks,
                                 realization=np.arange(realizations))
        rows.append(_mean_se(list(rewards.fitness("speed", w))))
    return TimeStep(params.R_b, mode, kT, tuple(refinements), *(tuple(c) for c in zip(*rows)))


class Contest(NamedTuple):
    """A contender's result in each realization of `head_to_head`."""

    fitness: np.ndarray  # the training fitness, shape (realizations,)
    overlapped: np.ndarray  # whether two of its beads overlapped at some step, shape (realizations,)


#: A contender's name in `head_to_head`.
Name = TypeVar("Name", bound=Hashable)


def head_to_head(
    contenders: dict[Name, Policy], params: Params, realizations: int = 32, steps: int = TRAINING_STEPS,
    first: int = 0, pos0: np.ndarray | None = None,
) -> dict[Name, Contest]:
    """Each contender in the same realizations at params.kT, from the same start.

    Common random numbers: contender c's r-th swimmer meets evaluation realization
    first + r, as every other contender's does, and all start from pos0 (default the
    paper's shape, without jitter), so differences between contenders are paired.
    """
    kicks = evaluation_kicks(realizations, steps, first) if params.kT else None
    names = list(contenders)
    policies = [contenders[n] for n in names for _ in range(realizations)]
    start = params.initial_positions() if pos0 is None else np.asarray(pos0, dtype=float)
    realization = np.tile(np.arange(realizations), len(names)) if params.kT else None
    w = population_integrals(policies, params, np.array([start] * len(policies)), steps, kicks=kicks,
                             realization=realization)
    fit = rewards.fitness("speed", w)
    block = [slice(i * realizations, (i + 1) * realizations) for i in range(len(names))]
    overlapped = w.overlap_steps > 0 if params.kT else np.zeros(len(policies), dtype=bool)
    return {n: Contest(fit[b], overlapped[b]) for n, b in zip(names, block)}


def verdict(gain: float, se: float) -> Verdict:
    """A paired difference: faster, slower, same (within 2 s.e.), or untested (no standard error).

    The one decision rule for paired gains: `noise_training` counts seeds with it, `analysis.answers` words with it.
    """
    return Verdict.UNTESTED if np.isnan(se) else Verdict.FASTER if gain > 2 * se else Verdict.SLOWER \
        if gain < -2 * se else Verdict.SAME


def paired_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Mean and standard error of a - b over paired realizations."""
    return _mean_se(list(a - b))


def trained_levels(data: Path, rb: float, mode: str) -> list[float]:
    """The kT > 0 that speed-trained runs of (R_b, mode) in data/ were trained at (none if nothing is shipped there
    yet)."""
    rows = results.study_index(data)
    return sorted({float(r["kT"]) for r in rows if float(r["rb"]) == rb and r["mode"] == mode
                   and r.get("reward", "speed") == "speed" and float(r["kT"]) > 0})


#: The numbers of the fitted analytic policy in a `NoiseTraining` row (`fit`, `quiet_fit`), in this order.
FIT_KEYS = ("l_a", "l_b", "c_a", "l23_at_l_b", "agreement_f12", "agreement_f13", "agreement_f23")


@dataclass(frozen=True)
class NoiseTraining:
    """Runs trained under noise against their noise-free twins at the kT they were trained at (`noise_training`):
    the bests, their paired gain, and the typical (seed-paired) gain."""

    rb: float
    mode: str
    kT: float
    runs: int
    ended_early: int  # runs neat-python stopped before their last generation
    realizations: int
    seed: int
    quiet_seed: int
    trained: float
    trained_se: float
    quiet: float
    quiet_se: float
    gain: float
    gain_se: float
    seeds_gain: float
    seeds_gain_se: float
    seeds_faster: int
    seeds_slower: int
    trained_overlapped: int
    quiet_overlapped: int
    fit: tuple[float, ...]  # FIT_KEYS of the analytic policy fitted to the noise-trained best
    quiet_fit: tuple[float, ...]  # the same for the noise-free twin

    @property
    def ratio(self) -> float:
        """The best noise-trained fitness over the best twin's (NaN where the twin's is not positive)."""
        return self.trained / self.quiet if self.quiet > 0 else math.nan

    @property
    def best_verdict(self) -> Verdict:
        """`verdict` of the bests' paired gain."""
        return verdict(self.gain, self.gain_se)

    @property
    def verdict(self) -> Verdict:
        """`verdict` of the typical gain: does training under noise pay for a typical run?"""
        return verdict(self.seeds_gain, self.seeds_gain_se)


def noise_training(
    noise_data: Path, rbs: Sequence[float], modes: Sequence[str], realizations: int = 32, quiet_data: Path = DATA,
) -> list[NoiseTraining]:
    """Per (R_b, mode, kT trained at): the runs trained under noise against their noise-free twins, under that kT.

    A twin is the run of the paper's sweep with the same seed: the same initial NEAT
    population and start jitter, trained without noise. Every policy swims from the
    paper's start in the evaluation realizations 0 .. n-1 (`head_to_head`, n =
    `realizations`), so every difference is paired. The best of each side is chosen
    the same way, in realizations n .. 2n-1 held out from the comparison: chosen in
    the same realizations, the best of ten would be credited with the luck of its pick
    (and a recorded fitness is one lucky draw too). Columns:

    * ended_early: how many of the runs neat-python stopped before their last generation;
    * trained, quiet (seed, quiet_seed): the best noise-trained and the best noise-free
      twin, mean and standard error over realizations; gain: their paired difference;
    * seeds_gain: the mean over seeds of (noise-trained - its twin), its standard error
      over seeds: what training under noise gives a typical run, not its best pick;
    * seeds_faster, seeds_slower: in how many seeds the noise-trained run is faster
      (slower) than its twin by more than two standard errors (a sign test: with no
      effect, as many either way);
    * trained_overlapped, quiet_overlapped: in how many realizations the beads of each best overlapped;
    * fit, quiet_fit (FIT_KEYS): the paper's analytic policy fitted to each best along its
      noise-free stroke (`fit_analytic`: l_a, l_b, c_a, the f12 boundary's l23 at
      l12 = l_b, where the stroke meets it, since l_a alone is its intercept at l12 = 0,
      far outside the stroke, and trades off against c_a; and the agreements of f12, f13, f23).
    """
    out = []
    for rb in rbs:
        for mode in modes:
            levels = trained_levels(noise_data, rb, mode)
            twins = {r.spec.seed: r.policy() for r in results.runs(rb, mode, quiet_data)} if levels else {}
            for kT in levels:
                params = Params(R_b=rb, kT=kT)
                runs = results.runs(rb, mode, noise_data, kT=kT)
                trained = {r.spec.seed: r.policy() for r in runs}
                if missing := sorted(set(trained) - set(twins)):
                    raise results.MissingResult(f"{quiet_data}/runs has no noise-free run of R_b = {rb:g}, mode {mode},"
                                                f" seeds {missing}: the twins of the runs trained at kT = {kT:g}")
                contenders = {**{("trained", s): p for s, p in trained.items()},
                              **{("quiet", s): twins[s] for s in trained}}
                held_out = head_to_head(contenders, params, realizations, first=realizations)
                best = {side: max((k for k in contenders if k[0] == side), key=lambda k: held_out[k].fitness.mean())
                        for side in ("trained", "quiet")}
                contests = head_to_head(contenders, params, realizations)
                fits = {k: c.fitness for k, c in contests.items()}
                (trained_mean, trained_se), (quiet_mean, quiet_se) = (_mean_se(list(fits[best[side]]))
                                                                      for side in ("trained", "quiet"))
                seeds = [verdict(*paired_difference(fits["trained", s], fits["quiet", s])) for s in trained]
                fitted = {side: fit_analytic(contenders[best[side]], Params(R_b=rb)) for side in best}
                out.append(NoiseTraining(
                    rb, mode, kT, len(trained), sum(r.ended_early is not None for r in runs), realizations,
                    best["trained"][1], best["quiet"][1], trained_mean, trained_se, quiet_mean, quiet_se,
                    *paired_difference(fits[best["trained"]], fits[best["quiet"]]),
                    *_mean_se([fits["trained", s].mean() - fits["quiet", s].mean() for s in trained]),
                    seeds.count(Verdict.FASTER), seeds.count(Verdict.SLOWER),
                    int(contests[best["trained"]].overlapped.sum()), int(contests[best["quiet"]].overlapped.sum()),
                    *(tuple(float(getattr(fitted[side], k)) for k in FIT_KEYS) for side in ("trained", "quiet"))))
    return out


@dataclass(frozen=True)
class SelectionNoise:
    """How much one generation's draw decides a selection under noise, at a (R_b, mode, kT) trained at.

    Each of the runs' best policies swims in the same held-out realizations (`head_to_head`): between_realizations
    is one policy's spread of fitness over the realizations (root mean square over the policies), between_policies
    the policies' spread in one realization (root mean square over the realizations). Where the first is the
    larger, a generation scored on one draw ranks its genomes mostly by the draw's luck.
    """

    rb: float
    mode: str
    kT: float
    policies: int
    realizations: int
    between_realizations: float
    between_policies: float

    @property
    def ratio(self) -> float:
        return self.between_realizations / self.between_policies

    @property
    def draws_needed(self) -> float:
        """Realizations per generation whose mean has the policies' spread as its own noise: ratio squared."""
        return self.ratio ** 2


#: First realization of `selection_noise`'s stream, apart from `noise_training`'s (0 .. 2 x its realizations).
SELECTION_REALIZATIONS = 10_000


def selection_noise(noise_data: Path, rbs: Sequence[float], modes: Sequence[str], realizations: int = 64,
                    ) -> list[SelectionNoise]:
    """`SelectionNoise` at every (R_b, mode, kT) that noise-trained runs (the one-draw protocol's) were trained at,
    their best policies from the paper's start in `realizations` realizations of their own."""
    rows = []
    for rb in rbs:
        for mode in modes:
            for kT in trained_levels(noise_data, rb, mode):
                policies = {r.spec.seed: r.policy() for r in results.runs(rb, mode, noise_data, kT=kT)}
                contests = head_to_head(policies, Params(R_b=rb, kT=kT), realizations, first=SELECTION_REALIZATIONS)
                fitness = np.array([c.fitness for c in contests.values()])  # (policies, realizations)
                rows.append(SelectionNoise(
                    rb=rb, mode=mode, kT=kT, policies=len(policies), realizations=realizations,
                    between_realizations=float(np.sqrt(np.mean(fitness.var(axis=1, ddof=1)))),
                    between_policies=float(np.sqrt(np.mean(fitness.var(axis=0, ddof=1))))))
    return rows


#: A field of a study that its figures draw from but its cache does not keep (`analysis.cache`).
NOT_CACHED = {"cached": False}


@dataclass(frozen=True)
class NoiseStudy:
    """Notebook 08's answers, and what its figures draw beside them (not cached)."""

    robustness: tuple[Robustness, ...] = ()
    time_steps: tuple[TimeStep, ...] = ()
    diffusion: tuple[Diffusion, ...] = ()
    training: tuple[NoiseTraining, ...] = ()
    selection: tuple[SelectionNoise, ...] = ()
    levels: Mapping[tuple[float, str], list[Level]] = field(default_factory=dict, metadata=NOT_CACHED)
    shown_rb: float = field(default=0.0, metadata=NOT_CACHED)  # of the phase histograms, diffusion and time step
    shown: tuple[float, ...] = field(default=(), metadata=NOT_CACHED)  # the levels of the phase histograms


def study(data: Path, rbs: Sequence[float], realizations: int = 32, sync_rb: float = 5.0,
          trained_rbs: Sequence[float] = (5.0, 8.0), quick: bool = False) -> NoiseStudy:
    """The thermal-noise study of notebook 08 on the runs in data/ (noise-trained ones in data/noise/).

    Every (R_b, mode) in `rbs` under every level (`robustness`); at sync_rb (else the first R_b) the phase
    histograms at three levels where the N stroke lasts, the phase diffusion at every other level and the time step
    at the top level; the noise-trained runs of `trained_rbs` against their twins, and their selection's noise.
    quick: four levels, fewer realizations and shorter records (CI).
    """
    levels = (0.0, *KT_LEVELS)
    if quick:
        levels, realizations = (0.0, KT_LEVELS[0], KT_LEVELS[4], KT_LEVELS[-1]), 4  # 0.74: gone
    present = [rb for rb, _ in results.select(rbs, ["S"], data)]
    best = {(rb, mode): results.best_run(rb, mode, data) for rb in present for mode in ("N", "S")}
    robust = {key: robustness(run.policy(), run.spec.params, run.initial_positions(), levels, realizations)
              for key, run in best.items()}
    shown_rb = sync_rb if (sync_rb, "N") in robust else present[0]
    gone = stroke_gone(robust[shown_rb, "N"]) or math.inf
    measured = [r.kT for r in robust[shown_rb, "N"] if 0 < r.kT < gone]
    shown = sorted({measured[0], measured[len(measured) // 2], measured[-1]}) if measured else []
    diffusion = [d for mode in ("S", "N") for d in phase_diffusion(
        best[shown_rb, mode].policy(), best[shown_rb, mode].spec.params, best[shown_rb, mode].initial_positions(),
        levels[1:3] if quick else levels[1::2], 4 if quick else 16, 20_000 if quick else 100_000, mode=mode)]
    time_steps = [time_step_check(best[key].policy(), best[key].spec.params, levels[-1], 8 if quick else 64,
                                  mode=key[1]) for key in sorted(best) if key[0] == shown_rb]
    noise_data = Path(data) / "noise"
    trained_rbs = [rb for rb in trained_rbs if any(trained_levels(noise_data, rb, m) for m in ("S", "N"))]
    training = noise_training(noise_data, trained_rbs, ["S", "N"], realizations, data) if trained_rbs else []
    selection = selection_noise(noise_data, trained_rbs, ["S", "N"], realizations) if trained_rbs else []
    return NoiseStudy(tuple(summary(rb, mode, rows) for (rb, mode), rows in sorted(robust.items())),
                      tuple(time_steps), tuple(diffusion), tuple(training), tuple(selection), robust, shown_rb,
                      tuple(shown))
