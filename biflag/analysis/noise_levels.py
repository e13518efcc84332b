"""The noise study's heavy part: every best noise-free policy at every noise level, in long records, and the
levels where things first show, as brackets.

For each (R_b, mode) the best noise-free run's policy swims from its training start, at each
level of `noise.KT_LEVELS`, in REALIZATIONS records of RECORD_STEPS steps, each level with
realizations of its own (so that neighbouring levels are independent). Each record gives
the training fitness (its first window), the strokes, slips (total and net), mirror flips
and locking from the arms' phases (`synchrony`), its own diffusion coefficient of the phase
difference, and, as a second opinion, the slips of the body-frame loop phase
(`noise.flagellum_phases`). A level inside a bracket that is not resolved gets more
realizations, up to MAX_REALIZATIONS. Then the time-step check (`time_steps`): at each bracket's
noisy ends and the top level, shorter records at dt, dt / 2 and dt / 4 over the same time must
agree. The samples are written once, by `make study-noise`,
into data/noise_levels/ (one JSON per (R_b, mode, level), and a manifest); `make paper` only
reads them (`levels`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from biflag.analysis import noise, synchrony
from biflag.data import results
from biflag.model import metrics
from biflag.model.kernel import simulate
from biflag.model.params import TRAINING_STEPS, TRANSIENT, Params, thermal_kicks
from biflag.model.trajectory import Trajectory
from biflag.storage import read_json, ship_study, write_json, write_manifest

#: Entropy tag of this study's realizations ("levels" in hex-speak), apart from every other stream.
LEVELS_STREAM = 0x1E7E15

#: Steps of one record: about 180 strokes at R_b = 5, so that rare slips and flips are counted.
RECORD_STEPS = 100_000

#: Realizations per level at first, and the most a level gets where a bracket is not resolved.
REALIZATIONS = 64
MAX_REALIZATIONS = 256

#: Where the samples are shipped, and where the study computes them until it is done (a folder of data/ holds only
#: what is shipped whole, with its manifest).
FOLDER = results.DATA / "noise_levels"
WORK = results.DATA.parent / "runs" / "noise_levels"

#: Records per worker task.
CHUNK = 8

#: The time-step check at the brackets' levels and the top one: records at dt / n for each n, of CHECK_STEPS
#: steps at dt (n times as many at dt / n: the same time, 36 strokes at R_b = 5), CHECK_REALIZATIONS each, from
#: realizations of their own (tag TIME_STEP_STREAM, then n), with the noise-free record at each dt / n, and the
#: per-record numbers that must agree (the fitness as the noise's change of it: `TimeStep`).
REFINEMENTS = (1, 2, 4)
CHECK_STEPS = 20_000
CHECK_REALIZATIONS = 64
TIME_STEP_STREAM = 0xD7
AGREEING = ("fitness", "locking", "slip_rate", "flip_rate")

#: The per-record numbers a level's file holds, each a list over its realizations.
SAMPLES = ("fitness", "strokes", "slips", "net_slips", "flips", "locking", "D", "loop_slips")


@functools.cache
def _swimmer(rb: float, mode: str, data: Path) -> tuple:
    """(run name, policy, params, start, period in steps) of the best noise-free run of (R_b, mode).

    The period is the noise-free stroke's, between the metrics' own period ends (`metrics.stroke_crossings`):
    the one definition of a stroke. (The study's first records took it from the arms' phases themselves, given a
    guess of 200 steps; for strokes longer than about 500 steps, R_b 6 to 8, the guess's running mean and low-pass
    let the second harmonic through, and the "period" came out half the stroke's.)
    """
    run = results.best_run(rb, mode, data)
    policy, params, start = run.policy(), run.spec.params, run.initial_positions()
    ends = metrics.stroke_crossings(simulate(policy, params, RECORD_STEPS // 4, start), TRANSIENT)
    period = max(int(round(float(ends[-1] - ends[0]) / (len(ends) - 1) / params.dt)), 1)
    return run.folder.name, policy, params, start, period


def swim(rb: float, mode: str, kT: float, level: int, r: int, steps: int, data: Path,
         refinement: int | None = None) -> tuple[Trajectory, int]:
    """The trajectory of a record (`record`: the same realization, kicks and time step) and the noise-free stroke's
    period in its steps."""
    _, policy, params, start, period = _swimmer(rb, mode, data)
    n = refinement or 1
    params = replace(params, kT=kT, dt_over_tau=params.dt_over_tau / n)
    key = [LEVELS_STREAM, level, r] if refinement is None else [LEVELS_STREAM, TIME_STEP_STREAM, n, level, r]
    kicks = thermal_kicks(key, n * steps) if kT else None
    return simulate(policy, params, n * steps, start, kicks=kicks), n * period


def record(rb: float, mode: str, kT: float, level: int, r: int, steps: int, data: Path,
           refinement: int | None = None) -> dict[str, float]:
    """One record's samples: realization r of level index `level`, its kicks from (LEVELS_STREAM, level, r); at
    kT = 0 the one noise-free record. With a refinement n, the time-step check's record instead: the time step
    dt / n over the same time (n x steps), its kicks from (LEVELS_STREAM, TIME_STEP_STREAM, n, level, r)."""
    n = refinement or 1
    traj, period = swim(rb, mode, kT, level, r, steps, data, refinement)
    params, transient = traj.params, n * TRANSIENT
    s = synchrony.synchrony(traj, period, transient)
    loop2, loop3 = noise.flagellum_phases(traj, period, transient)
    return {"fitness": metrics.fitness(traj, n * TRAINING_STEPS), "strokes": s.strokes, "slips": s.slips,
            "net_slips": s.net_slips, "flips": s.flips, "locking": s.locking,
            "D": synchrony.record_diffusion(s.difference, params.dt, period),
            "loop_slips": noise.count_slips(loop2 - loop3, period)}


def _records(rb: float, mode: str, kT: float, refinement: int | None, level: int, first: int, n: int, steps: int,
             data: Path) -> list[dict[str, float]]:
    return [record(rb, mode, kT, level, r, steps, data, refinement) for r in range(first, first + n)]


# --- a level's statistics, and the brackets -------------------------------------------------------------------

@dataclass(frozen=True)
class Level:
    """A noise level's samples, over its realizations (mean and standard error of each per-record number)."""

    kT: float
    realizations: int
    fitness: tuple[float, float]
    locking: tuple[float, float]
    slip_rate: tuple[float, float]  # slips per stroke, both directions
    net_slip_rate: tuple[float, float]
    flip_rate: tuple[float, float]  # mirror flips per stroke
    loop_slip_rate: tuple[float, float]  # the body-frame loop phase's slips per stroke (second opinion)
    D: tuple[float, float]  # rad^2 per unit time

    @classmethod
    def of(cls, kT: float, samples: dict[str, list[float]]) -> Level:
        strokes = np.maximum(np.asarray(samples["strokes"]), 1.0)

        def stat(x) -> tuple[float, float]:
            x = np.asarray(x, dtype=float)
            return float(x.mean()), float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0

        return cls(kT=kT, realizations=len(strokes), fitness=stat(samples["fitness"]),
                   locking=stat(samples["locking"]), slip_rate=stat(np.asarray(samples["slips"]) / strokes),
                   net_slip_rate=stat(np.asarray(samples["net_slips"]) / strokes),
                   flip_rate=stat(np.asarray(samples["flips"]) / strokes),
                   loop_slip_rate=stat(np.asarray(samples["loop_slips"]) / strokes), D=stat(samples["D"]))


@dataclass(frozen=True)
class Criterion:
    """Something that first shows at some noise level: a per-level number crossing a line, upwards or down."""

    name: str
    value: Callable[[Level], tuple[float, float]]  # mean and standard error at a level
    line: Callable[[Level], float]  # the line, given the noise-free level
    upwards: bool

    def shows(self, level: Level, quiet: Level) -> bool:
        """Beyond the line by more than 2 standard errors."""
        (x, se), c = self.value(level), self.line(quiet)
        return (x - c if self.upwards else c - x) > 2 * se

    def absent(self, level: Level, quiet: Level) -> bool:
        """On this side of the line by more than 2 standard errors."""
        (x, se), c = self.value(level), self.line(quiet)
        return (c - x if self.upwards else x - c) > 2 * se


#: A rate of slips or flips shows above one per thousand strokes.
RATE_FLOOR = 1e-3

SLIPS_BEGIN = Criterion("slips begin", lambda v: v.slip_rate, lambda q: RATE_FLOOR, upwards=True)
CRITERIA = (
    SLIPS_BEGIN,
    Criterion("flips begin", lambda v: v.flip_rate, lambda q: RATE_FLOOR, upwards=True),
    Criterion("synchrony lost", lambda v: v.locking, lambda q: 0.5, upwards=False),
    Criterion("speed halves", lambda v: v.fitness, lambda q: 0.5 * q.fitness[0], upwards=False),
    Criterion("stroke gone", lambda v: v.fitness, lambda q: noise.GONE * q.fitness[0], upwards=False),
)


@dataclass(frozen=True)
class Bracket:
    """Where a criterion first shows: above the last level where it significantly does not (0: noise-free), at or
    below the first where it significantly does (None: nowhere in the range)."""

    name: str
    below: float
    above: float | None
    resolved: bool  # below and above are neighbouring levels (or: absent at the top level, above None)
    undecided: tuple[float, ...]  # the levels between, where neither holds at 2 s.e.


def bracket(criterion: Criterion, quiet: Level, levels: Sequence[Level]) -> Bracket:
    """The criterion's bracket over the noisy levels (in increasing kT), the noise-free level `quiet` giving
    its line."""
    levels = sorted(levels, key=lambda v: v.kT)
    first = next((i for i, v in enumerate(levels) if criterion.shows(v, quiet)), None)
    upto = len(levels) if first is None else first
    last = max((i for i in range(upto) if criterion.absent(levels[i], quiet)), default=None)
    below = levels[last].kT if last is not None else 0.0
    start = -1 if last is None else last
    undecided = tuple(v.kT for v in levels[start + 1:upto])
    return Bracket(criterion.name, below, None if first is None else levels[first].kT, resolved=not undecided,
                   undecided=undecided)


# --- running, shipping, reading -------------------------------------------------------------------------------

def _level_file(folder: Path, rb: float, mode: str, kT: float, refinement: int | None = None) -> Path:
    """A level's file; the time-step check's at dt / n in the folder dt_over_n/ beside the level files."""
    pair = Path(folder) / f"rb{rb:g}_{mode}"
    return (pair if refinement is None else pair / f"dt_over_{refinement}") / f"kT{kT:.3g}.json"


def _read_samples(path: Path, steps: int, period: int | None = None) -> dict[str, list[float]]:
    """The samples in a level's file so far (none if it is not there); ValueError if written for other records
    (other steps, or, where `period` is given, another stroke period)."""
    if not path.exists():
        return {k: [] for k in SAMPLES}
    saved = read_json(path)
    if saved.get("steps") != steps or set(saved.get("samples", {})) != set(SAMPLES):
        raise ValueError(f"{path}: written for other records (steps {saved.get('steps')}); move it away to redo it")
    if period is not None and saved.get("period_steps") != period:
        raise ValueError(f"{path}: written for a stroke period of {saved.get('period_steps')} steps, not the "
                         f"{period} of its swimmer; move it away to redo it")
    return saved["samples"]


def run(rbs: Sequence[float], modes: Sequence[str], folder: Path = WORK, data: Path = results.DATA,
        kTs: Sequence[float] = noise.KT_LEVELS, realizations: int = REALIZATIONS,
        most: int = MAX_REALIZATIONS, steps: int = RECORD_STEPS, workers: int = 2,
        check_realizations: int = CHECK_REALIZATIONS, check_steps: int = CHECK_STEPS) -> None:
    """Compute (or finish) the study into folder (a work folder: `ship` it into data/ when done), then the time-step
    check at the levels `checked_levels` names, then write its manifest.

    Resumable: each level's file holds its records so far, written whole after every task; a rerun computes
    only the records missing. A level undecided in some bracket gets four times its realizations, up to
    `most`, until every bracket is resolved or its undecided levels have `most`.
    """
    folder = Path(folder)
    target = {(rb, m, kT, None): realizations if kT else 1 for rb in rbs for m in modes for kT in (0.0, *kTs)}
    with ProcessPoolExecutor(workers) as pool:
        while True:
            _compute(pool, target, folder, data, kTs, steps)
            more = {}
            for rb in rbs:
                for mode in modes:
                    found = levels(rb, mode, folder, kTs, steps, check=False)
                    for b in (bracket(c, found[0], found[1:]) for c in CRITERIA):
                        for kT in b.undecided:
                            if target[(rb, mode, kT, None)] < most:
                                more[(rb, mode, kT, None)] = min(4 * target[(rb, mode, kT, None)], most)
            if not more:
                break
            target.update(more)
        check = {(rb, m, kT, n): check_realizations if kT else 1 for rb in rbs for m in modes
                 for kT in (0.0, *checked_levels(levels(rb, m, folder, kTs, steps, check=False)))
                 for n in REFINEMENTS}
        _compute(pool, check, folder, data, kTs, check_steps)
    write_manifest(folder)


def _compute(pool: ProcessPoolExecutor, target: dict, folder: Path, data: Path, kTs: Sequence[float],
             steps: int) -> None:
    """Submit every missing record in chunks; as chunks arrive, write each level's file with the records that
    follow on from the ones it holds (a chunk that arrives early waits in memory for the one before it)."""
    index = {kT: i for i, kT in enumerate(kTs)}
    futures, early = {}, {}
    for (rb, mode, kT, refinement), n in target.items():
        period = _swimmer(rb, mode, data)[-1]
        have = len(_read_samples(_level_file(folder, rb, mode, kT, refinement), steps, period)["fitness"])
        for first in range(have, n, CHUNK):
            job = (_records, rb, mode, kT, refinement, index.get(kT, -1), first, min(CHUNK, n - first), steps, data)
            futures[pool.submit(*job)] = (rb, mode, kT, refinement, first)
    for future in tqdm(as_completed(futures), total=len(futures), desc="noise levels", unit="chunk"):
        rb, mode, kT, refinement, first = futures[future]
        early[(rb, mode, kT, refinement, first)] = future.result()
        path = _level_file(folder, rb, mode, kT, refinement)
        samples = _read_samples(path, steps)
        while (chunk := early.pop((rb, mode, kT, refinement, len(samples["fitness"])), None)) is not None:
            for rec in chunk:
                for k in SAMPLES:
                    samples[k].append(rec[k])
        name, *_, period = _swimmer(rb, mode, data)
        write_json(path, {"run": name, "kT": kT, "steps": steps, "period_steps": period, "samples": samples,
                          **({"refinement": refinement} if refinement else {})})


def levels(rb: float, mode: str, folder: Path = FOLDER, kTs: Sequence[float] = noise.KT_LEVELS,
           steps: int = RECORD_STEPS, check: bool = True) -> list[Level]:
    """The noise-free level, then the noisy ones, of (R_b, mode), from the shipped samples (each file checked
    against the folder's manifest; `check=False` only while the study runs)."""
    out = []
    for kT in (0.0, *kTs):
        path = _level_file(folder, rb, mode, kT)
        out.append(Level.of(kT, _read_samples(results.checked(path, folder) if check else path, steps)))
    return out


def checked_levels(found: Sequence[Level]) -> list[float]:
    """The levels the time-step check runs at, from a pair's levels (the noise-free one first): each bracket's ends
    where they are noisy levels, and the top level."""
    ends = {kT for b in (bracket(c, found[0], found[1:]) for c in CRITERIA) for kT in (b.below, b.above) if kT}
    return sorted(ends | {max(v.kT for v in found)})


@dataclass(frozen=True)
class TimeStep:
    """The time-step check at one level: its `Level` at dt / n for each of REFINEMENTS, the noise-free one at each
    (`quiet`), and whether each of the AGREEING numbers at every finer step is within 2 combined standard errors
    of dt's.

    The fitness is compared as the noise's change of it, level minus noise-free at the same dt: the Euler step
    itself moves the noise-free fitness by about 1 % from dt to dt / 2 (R_b 5 S), which 64 realizations at a low
    level would resolve; what the check asks is whether the noise's effect depends on dt.
    """

    kT: float
    refinements: tuple[Level, ...]
    quiet: tuple[Level, ...]

    def value(self, name: str, k: int) -> tuple[float, float]:
        """Refinement k's AGREEING number `name` (mean, standard error); the fitness less the noise-free one's."""
        x, se = getattr(self.refinements[k], name)
        return (x - self.quiet[k].fitness[0], se) if name == "fitness" else (x, se)

    @property
    def agrees(self) -> dict[str, bool]:
        def close(name: str, k: int) -> bool:
            (x, se), (x0, se0) = self.value(name, k), self.value(name, 0)
            return abs(x - x0) <= 2 * np.hypot(se, se0)

        return {name: all(close(name, k) for k in range(1, len(self.refinements))) for name in AGREEING}


def time_steps(rb: float, mode: str, folder: Path = FOLDER, kTs: Sequence[float] = noise.KT_LEVELS,
               steps: int = RECORD_STEPS, check_steps: int = CHECK_STEPS, check: bool = True) -> list[TimeStep]:
    """The time-step check of (R_b, mode) at each of its `checked_levels`, from the shipped samples."""
    def read(path: Path) -> dict[str, list[float]]:
        return _read_samples(results.checked(path, folder) if check else path, check_steps)

    def at(kT: float) -> tuple[Level, ...]:
        return tuple(Level.of(kT, read(_level_file(folder, rb, mode, kT, n))) for n in REFINEMENTS)

    return [TimeStep(kT, at(kT), at(0.0)) for kT in checked_levels(levels(rb, mode, folder, kTs, steps, check))]


@dataclass(frozen=True)
class Pair:
    """What the study says of one (R_b, mode): its levels (the noise-free one first), each criterion's bracket, the
    time-step check, and the two checks of the phases, D against the slips' own diffusion and the body-frame loop
    phase's slips against the arms'."""

    rb: float
    mode: str
    run: str  # the best noise-free run the study swims
    stroke: float  # the noise-free stroke's period, in simulation time
    levels: tuple[Level, ...]
    brackets: tuple[Bracket, ...]
    time_steps: tuple[TimeStep, ...]

    def slip_diffusion(self, level: Level) -> tuple[float, float]:
        """2 pi^2 x the slips per unit time (mean, standard error): the phase difference's D if its slips, whole
        turns either way at random, were all its motion (a jump of 2 pi at rate r spreads as (2 pi)^2 r t)."""
        rate, se = level.slip_rate
        return 2 * np.pi**2 * rate / self.stroke, 2 * np.pi**2 * se / self.stroke

    @property
    def slipping(self) -> tuple[Level, ...]:
        """The noisy levels where slips show (the criterion "slips begin"), where D is compared with the slips'."""
        return tuple(v for v in self.levels[1:] if SLIPS_BEGIN.shows(v, self.levels[0]))

    @property
    def disagreements(self) -> tuple[float, ...]:
        """The levels where the loop phase's slip rate differs from the arms' by more than 2 combined s.e."""
        return tuple(v.kT for v in self.levels[1:]
                     if abs(v.loop_slip_rate[0] - v.slip_rate[0]) > 2 * np.hypot(v.loop_slip_rate[1], v.slip_rate[1]))


def pair(rb: float, mode: str, folder: Path = FOLDER, kTs: Sequence[float] = noise.KT_LEVELS,
         steps: int = RECORD_STEPS, check_steps: int = CHECK_STEPS, check: bool = True) -> Pair:
    """The study's `Pair` for (R_b, mode), from the shipped samples (checked against the manifest)."""
    found = levels(rb, mode, folder, kTs, steps, check)
    quiet = read_json(_level_file(folder, rb, mode, 0.0))
    return Pair(rb, mode, quiet["run"], quiet["period_steps"] * Params(R_b=rb).dt, tuple(found),
                tuple(bracket(c, found[0], found[1:]) for c in CRITERIA),
                tuple(time_steps(rb, mode, folder, kTs, steps, check_steps, check)))


def ship(work: Path = WORK, folder: Path = FOLDER) -> None:
    """Copy a finished study from its work folder into data/ (`storage.ship_study`)."""
    ship_study(work, folder)


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m biflag.analysis.noise_levels [--rb ...] [--mode ...] [--workers N]`: run (or finish) the study in
    runs/noise_levels/, then ship it into data/noise_levels/."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m biflag.analysis.noise_levels", description=main.__doc__)
    parser.add_argument("--rb", type=float, nargs="+", default=[3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
    parser.add_argument("--mode", nargs="+", default=["S", "N"])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--work", type=Path, default=WORK)
    args = parser.parse_args(argv)
    run(args.rb, args.mode, args.work, workers=args.workers)
    ship(args.work)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
