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

from collections.abc import Hashable, Sequence
from dataclasses import dataclass, replace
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


def robustness(
    policy: Policy, params: Params, pos0: np.ndarray, kTs: tuple[float, ...] = (0.0, *KT_LEVELS),
    realizations: int = 32, steps: int = ANALYSIS_STEPS, transient: int = TRANSIENT,
) -> list[dict]:
    """The policy from pos0 under each kT: one row per kT with means and standard errors over realizations.

    fitness: the training fitness over the first 10^4 steps; speed (x1's mean velocity
    after the transient), frequency, locking and slips_per_stroke (`synchrony`; the
    frame's period is the noise-free stroke's), each over the realizations;
    overlapping: in how many realizations two beads overlapped at some step;
    overlap_fraction: the mean fraction of steps that began with an overlap;
    deepest_overlap: the deepest overlap R_i + R_j - r_ij of any realization (in R_f, 0 if none);
    differences: the phase differences, pooled (for histograms).
    """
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
        row = {"kT": kT, "realizations": n, "overlapping": int(sum(d.max() > 0 for d in depths)),
               "overlap_fraction": float(np.mean([np.mean(d > 0) for d in depths])),
               "deepest_overlap": float(max(max(d.max() for d in depths), 0.0)),
               "differences": np.concatenate(differences)}
        for key, values in samples.items():
            row[key], row[f"{key}_se"] = _mean_se(values)
        if not kT:  # noise-free: one exact value, no spread
            row |= {key: 0.0 for key in row if key.endswith("_se")}
        rows.append(row)
    return rows


def stroke_gone(rows: list[dict]) -> float | None:
    """The lowest kT at which the stroke is gone: mean fitness below GONE of the noise-free one (rows[0], kT = 0),
    or no stroke to measure (frequency not positive beyond 2 s.e.); None if it survives every level."""
    f0 = rows[0]["fitness"]
    gone = [r["kT"] for r in rows[1:] if r["fitness"] < GONE * f0
            or not r["frequency"] > 2 * np.nan_to_num(r["frequency_se"])]
    return min(gone) if gone else None


def slips_begin(rows: list[dict]) -> float | None:
    """The lowest kT at which phase slips appear: a slip rate above zero by more than 2 s.e.; None if never."""
    slipping = [r["kT"] for r in rows[1:] if r["slips_per_stroke"] > 2 * np.nan_to_num(r["slips_per_stroke_se"])]
    return min(slipping) if slipping else None


def sync_lost(rows: list[dict], max_slips: float = 0.01, min_locking: float = 0.5) -> float | None:
    """The lowest kT at which synchrony is lost (more than max_slips slips per stroke or locking below
    min_locking), among the levels where the stroke is not gone; None if it holds at all of them."""
    gone = stroke_gone(rows)
    lost = [r["kT"] for r in rows if (gone is None or r["kT"] < gone)
            and not (r["slips_per_stroke"] <= max_slips and r["locking"] >= min_locking)]
    return min(lost) if lost else None


def speed_halved(rows: list[dict]) -> float | None:
    """The lowest kT at which the mean fitness is below half the noise-free one; None if never."""
    half = [r["kT"] for r in rows[1:] if r["fitness"] < 0.5 * rows[0]["fitness"]]
    return min(half) if half else None


def phase_diffusion(
    policy: Policy, params: Params, pos0: np.ndarray, kTs: Sequence[float], realizations: int = 16,
    steps: int = 100_000, transient: int = TRANSIENT,
) -> list[dict]:
    """The diffusion coefficient D of the phase difference phi2 - phi3 at each kT (rad^2 per unit time).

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
        rows.append({"kT": kT, "realizations": realizations, "steps": steps, "D": coefficient(diffs),
                     "D_se": float(np.std(blocks, ddof=1) / np.sqrt(len(blocks)))})
    return rows


def time_step_check(
    policy: Policy, params: Params, kT: float, realizations: int = 64, refinements: Sequence[int] = (1, 2, 4),
) -> list[dict]:
    """The mean training fitness at kT with the time step dt / n (n in refinements, over the same window T_T).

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
        fitness, se = _mean_se(list(rewards.fitness("speed", w)))
        rows.append({"kT": kT, "refinement": n, "fitness": fitness, "fitness_se": se})
    return rows


def time_step_agrees(rows: list[dict]) -> bool:
    """Whether every refinement's mean fitness agrees with the coarsest one's within 2 combined s.e."""
    base = rows[0]
    return all(abs(r["fitness"] - base["fitness"]) <= 2 * np.hypot(r["fitness_se"], base["fitness_se"])
               for r in rows[1:])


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


def verdict(gain: float, se: float) -> str:
    """A paired difference in one word: faster, slower, same (within 2 s.e.), or untested (no standard error).

    The one decision rule for paired gains: `noise_training` counts seeds with it, `analysis.answers` words with it.
    """
    return "untested" if np.isnan(se) else "faster" if gain > 2 * se else "slower" if gain < -2 * se else "same"


def paired_difference(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Mean and standard error of a - b over paired realizations."""
    return _mean_se(list(a - b))


def trained_levels(data: Path, rb: float, mode: str) -> list[float]:
    """The kT > 0 that speed-trained runs of (R_b, mode) in data/ were trained at (none if nothing is shipped there yet)."""
    rows = results.study_index(data)
    return sorted({float(r["kT"]) for r in rows if float(r["rb"]) == rb and r["mode"] == mode
                   and r.get("reward", "speed") == "speed" and float(r["kT"]) > 0})


#: The keys of the fitted analytic policy in a `noise_training` row (after its prefix fit_ / quiet_fit_).
FIT_KEYS = ("l_a", "l_b", "c_a", "l23_at_l_b", "agreement_f12", "agreement_f13", "agreement_f23")


def noise_training(
    noise_data: Path, rbs: Sequence[float], modes: Sequence[str], realizations: int = 32, quiet_data: Path = DATA,
) -> list[dict]:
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
    * fit_*, quiet_fit_*: the paper's analytic policy fitted to each best along its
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
                row = {"rb": rb, "mode": mode, "kT": kT, "seed": best["trained"][1], "quiet_seed": best["quiet"][1],
                       "runs": len(trained), "ended_early": sum(r.ended_early is not None for r in runs),
                       "realizations": realizations}
                for side in ("trained", "quiet"):
                    row[side], row[f"{side}_se"] = _mean_se(list(fits[best[side]]))
                row["gain"], row["gain_se"] = paired_difference(fits[best["trained"]], fits[best["quiet"]])
                row["seeds_gain"], row["seeds_gain_se"] = _mean_se(
                    [fits["trained", s].mean() - fits["quiet", s].mean() for s in trained])
                twins_verdicts = [verdict(*paired_difference(fits["trained", s], fits["quiet", s])) for s in trained]
                row["seeds_faster"], row["seeds_slower"] = map(twins_verdicts.count, ("faster", "slower"))
                for side in ("trained", "quiet"):
                    row[f"{side}_overlapped"] = int(contests[best[side]].overlapped.sum())
                for prefix, side in (("fit", "trained"), ("quiet_fit", "quiet")):
                    fit = fit_analytic(contenders[best[side]], Params(R_b=rb))
                    row |= {f"{prefix}_{key}": getattr(fit, key) for key in FIT_KEYS}
                out.append(row)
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
