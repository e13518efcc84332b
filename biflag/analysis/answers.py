"""The studies' answers as typed rows, each with its numbers and one verdict, and their Markdown.

The words are made here only: `REPRODUCTION.md` (`biflag.figures.reproduction`) and the notebooks (08, 09) both
render these rows. A study's rows are built from its analysis functions' results (`noise`, `other_rewards`)
and written by its notebook into one cache per study (`write`), which the report reads back (`read`); a
cache written by another biflag version, or that does not parse into these rows, is `StaleAnswers`.

* the paper's claims: `Claims`;
* thermal noise (`NoiseStudy`): `Robustness` per (R_b, mode), `TimeStep`, `Diffusion`, and `NoiseTraining`
  per (R_b, mode, kT trained at);
* rewards (`RewardsStudy`): `Efficiency`, `EfficiencyWindow`, `DipoleWindow`, `DipoleBound`, `Puller`.
"""

from __future__ import annotations

import math
import typing
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields, is_dataclass
from pathlib import Path

import numpy as np

import biflag
from biflag.analysis import noise, report
from biflag.analysis.noise import FIT_KEYS
from biflag.model.params import ROOM_KT, Units
from biflag.storage import read_json, write_json

#: A plain window mean that exceeds the strokes' by more than this (relative) was won by the start's transient.
GAMED = 0.05


class StaleAnswers(ValueError):
    """A study's cache that this version cannot read: the one-line reason and what to run."""


def temperature(kT: float) -> str:
    """A noise level as its temperature, with kT in units of f_max R_f: '300 K (kT = 4.1×10⁻⁴)'."""
    return f"{_rounded(Units().kelvin(kT))} K (kT = {scientific(kT)})"


def temperatures(low: float, high: float) -> str:
    """A range of noise levels: '300–9,500 K (kT = 4.1×10⁻⁴–1.3×10⁻²)', one level if both agree."""
    if scientific(low) == scientific(high):
        return temperature(low)
    return (f"{_rounded(Units().kelvin(low))}–{_rounded(Units().kelvin(high))} K"
            f" (kT = {scientific(low)}–{scientific(high)})")


def _rounded(kelvin: float) -> str:
    """Two significant figures, grouped by thousands: 9,500."""
    return f"{float(f'{kelvin:.2g}'):,.0f}"


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def scientific(x: float, digits: int = 2) -> str:
    """x with `digits` significant figures as m×10ⁿ (no exponent for 1 <= |x| < 10)."""
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    return mantissa if int(exponent) == 0 else f"{mantissa}×10{str(int(exponent)).translate(_SUPERSCRIPT)}"


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


def _span(values: Sequence[float], fmt: str) -> str:
    """'low to high' in `fmt`, one value if both print alike."""
    low, high = format(min(values), fmt), format(max(values), fmt)
    return low if low == high else f"{low} to {high}"


def _nan(x: float | None) -> float:
    return math.nan if x is None else float(x)


# --- the paper's claims ---------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Claims:
    """The paper's statements checked against ours (`report.paper_comparison`): how many agree, of those with
    data."""

    agree: int
    total: int  # the claims checked (a claim without data is not counted)
    differ: tuple[str, ...]  # the claims that do not agree

    @classmethod
    def of(cls, comparison: Sequence[Mapping]) -> Claims:
        checked = [c for c in comparison if c["agrees"] is not None]
        return cls(sum(bool(c["agrees"]) for c in checked), len(checked),
                   tuple(c["claim"] for c in checked if not c["agrees"]))

    @property
    def verdict(self) -> str:
        return "no data" if not self.total else "all agree" if self.agree == self.total else "some differ"


# --- thermal noise ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Robustness:
    """A noise-free policy under noise (`noise.robustness`): per level, relative to the noise-free fitness, and
    the levels at which each change first shows (None: not in the range studied)."""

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

    @classmethod
    def of(cls, rb: float, mode: str, rows: Sequence[Mapping]) -> Robustness:
        keys = ("kT", "realizations", "fitness", "fitness_se", "frequency", "frequency_se", "locking",
                "slips_per_stroke", "slips_per_stroke_se", "deepest_overlap")
        rows = sorted(({k: float(r[k]) for k in keys} for r in rows), key=lambda r: r["kT"])
        f0 = rows[0]["fitness"]

        def column(key: str, scale: float = 1.0) -> tuple[float, ...]:
            return tuple(r[key] / scale for r in rows)

        return cls(float(rb), mode, int(rows[-1]["realizations"]), column("kT"), column("fitness", f0),
                   column("fitness_se", f0), column("locking"), column("slips_per_stroke"), column("deepest_overlap"),
                   noise.slips_begin(rows), noise.sync_lost(rows), noise.speed_halved(rows), noise.stroke_gone(rows))

    def at(self, kT: float) -> int | None:
        """The index of level kT (to the 3 significant figures the levels have), None if it was not studied."""
        return next((i for i, k in enumerate(self.levels) if math.isclose(k, kT, rel_tol=5e-3)), None)

    @property
    def verdict(self) -> str:
        """Is synchrony lost before the speed halves? before, after, together; "not lost" while the speed
        halves, "neither" if neither happens (in the range studied)."""
        lost, half = self.sync_lost, self.speed_halved
        if lost is None:
            return "neither" if half is None else "not lost"
        if half is None or lost < half:
            return "before"
        return "after" if lost > half else "together"


@dataclass(frozen=True)
class TimeStep:
    """The mean fitness at one level with dt, dt/2, dt/4 (`noise.time_step_check`)."""

    rb: float
    mode: str
    kT: float
    refinements: tuple[int, ...]
    fitness: tuple[float, ...]
    fitness_se: tuple[float, ...]

    @property
    def verdict(self) -> str:
        rows = [{"fitness": f, "fitness_se": s} for f, s in zip(self.fitness, self.fitness_se)]
        return "agrees" if noise.time_step_agrees(rows) else "depends on dt"


@dataclass(frozen=True)
class Diffusion:
    """The phase difference's diffusion coefficient at one level (`noise.phase_diffusion`), rad² per unit time."""

    rb: float
    mode: str
    kT: float
    realizations: int
    steps: int
    D: float
    D_se: float

    @property
    def verdict(self) -> str:
        """D > 0 (above 2 s.e.: the phase difference diffuses), D ~ 0 (consistent with zero: no diffusion seen,
        which is not proof of locking at this resolution), or untested (no spread between the blocks)."""
        return "untested" if not self.D_se > 0 else "D > 0" if self.D > 2 * self.D_se else "D ~ 0"


@dataclass(frozen=True)
class NoiseTraining:
    """Runs trained under noise against their noise-free twins at the kT they were trained at
    (`noise.noise_training`): the bests, their paired gain, and the typical (seed-paired) gain."""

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

    @classmethod
    def of(cls, row: Mapping) -> NoiseTraining:
        plain = {f.name: row[f.name] for f in fields(cls) if f.name not in ("fit", "quiet_fit")}
        return cls(**plain, fit=tuple(float(row[f"fit_{k}"]) for k in FIT_KEYS),
                   quiet_fit=tuple(float(row[f"quiet_fit_{k}"]) for k in FIT_KEYS))

    @property
    def ratio(self) -> float:
        """The best noise-trained fitness over the best twin's (NaN where the twin's is not positive)."""
        return self.trained / self.quiet if self.quiet > 0 else math.nan

    @property
    def best_verdict(self) -> str:
        """`noise.verdict` of the bests' paired gain."""
        return noise.verdict(self.gain, self.gain_se)

    @property
    def verdict(self) -> str:
        """`noise.verdict` of the typical gain: does training under noise pay for a typical run?"""
        return noise.verdict(self.seeds_gain, self.seeds_gain_se)


@dataclass(frozen=True)
class NoiseStudy:
    """Notebook 08's answers."""

    robustness: tuple[Robustness, ...] = ()
    time_steps: tuple[TimeStep, ...] = ()
    diffusion: tuple[Diffusion, ...] = ()
    training: tuple[NoiseTraining, ...] = ()

    @classmethod
    def of(cls, robust: Mapping[tuple[float, str], Sequence[Mapping]], checks: Sequence[Mapping] = (),
           diffusion: Sequence[Mapping] = (), comparisons: Sequence[Mapping] = ()) -> NoiseStudy:
        """From the notebook's `noise.robustness` rows per (R_b, mode), `time_step_check` and `phase_diffusion`
        rows (with rb, mode) and `noise_training` rows."""
        groups: dict[tuple[float, str, float], list[Mapping]] = {}
        for r in checks:
            groups.setdefault((float(r["rb"]), r["mode"], float(r["kT"])), []).append(r)
        steps = tuple(TimeStep(rb, mode, kT, *(tuple(kind(r[key]) for r in sorted(g, key=lambda r: r["refinement"]))
                                               for kind, key in ((int, "refinement"), (float, "fitness"),
                                                                 (float, "fitness_se"))))
                      for (rb, mode, kT), g in sorted(groups.items()))
        return cls(tuple(Robustness.of(rb, mode, rows) for (rb, mode), rows in sorted(robust.items())), steps,
                   tuple(Diffusion(float(r["rb"]), r["mode"], float(r["kT"]), int(r["realizations"]),
                                   int(r["steps"]), float(r["D"]), float(r["D_se"])) for r in diffusion),
                   tuple(NoiseTraining.of(r) for r in comparisons))


# --- rewards ----------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Efficiency:
    """The best network trained for the strokes' efficiency against the speed-trained one and the analytic
    policy optimised for the same reward (None: not optimised; NaN: its optimum has no stroke)."""

    rb: float
    mode: str
    runs: int
    efficiency: float
    speed: float
    frequency: float
    power_ratio: float
    dipole_mean: float
    speed_trained_efficiency: float
    speed_trained_speed: float
    speed_trained_frequency: float
    analytic_efficiency: float | None

    @property
    def verdict(self) -> str:
        """Does the network beat the analytic optimum? above, below or untested."""
        a = _nan(self.analytic_efficiency)
        return "untested" if math.isnan(a) else "above" if self.efficiency > a else "below"


@dataclass(frozen=True)
class EfficiencyWindow:
    """What the first efficiency runs' fitness measured at one R_b: means over its runs of the window's plain and
    tapered efficiency, and the strokes' (NaN: no run with a stroke)."""

    rb: float
    runs: int
    window: float
    tapered: float
    strokes: float

    @property
    def verdict(self) -> str:
        """gamed: the plain window overstates the strokes' efficiency by more than GAMED; else fair."""
        return "no stroke" if math.isnan(self.strokes) else "gamed" if self.window > (1 + GAMED) * self.strokes \
            else "fair"


@dataclass(frozen=True)
class DipoleWindow:
    """What a bound X on the window's plain mean dipole constrained (the first speed-dipole runs of one bound)."""

    rb: float
    dipole_max: float
    runs: int
    window: float
    tapered: float
    strokes: float  # mean of the strokes' p_bar over the runs with a stroke (NaN: none)
    above: int  # runs whose strokes' p_bar exceeds X
    with_stroke: int

    @property
    def verdict(self) -> str:
        """gamed: some run's strokes exceed the bound; else met."""
        return "no stroke" if not self.with_stroke else "gamed" if self.above else "met"


@dataclass(frozen=True)
class DipoleBound:
    """Under one bound X on the strokes' dipole: the best trained stroke and the analytic family's optimum
    (None: no periodic stroke)."""

    rb: float
    dipole_max: float
    dipole_mean: float | None
    speed: float | None
    analytic_dipole_mean: float | None
    analytic_speed: float | None

    @property
    def verdict(self) -> str:
        """puller (p_bar < 0, forward), pusher, or no stroke."""
        if self.speed is None or self.dipole_mean is None or not self.speed > 0:
            return "no stroke"
        return "puller" if self.dipole_mean < 0 else "pusher"


@dataclass(frozen=True)
class Puller:
    """Can the model swim forward as a puller at R_b? The fastest forward puller among the bounds, and the
    stroke under the tightest bound, against the speed-trained pusher."""

    rb: float
    pusher_speed: float
    pusher_dipole_mean: float
    fastest_bound: float | None
    fastest_dipole_mean: float | None
    fastest_speed: float | None
    tightest_bound: float
    tightest_dipole_mean: float | None
    tightest_speed: float | None

    @classmethod
    def of(cls, bounds: Sequence[DipoleBound], pusher: Mapping[str, float]) -> Puller:
        pullers = [b for b in bounds if b.verdict == "puller"]
        fastest = max(pullers, key=lambda b: b.speed) if pullers else None
        tightest = min(bounds, key=lambda b: b.dipole_max)
        return cls(bounds[0].rb, float(pusher["speed"]), float(pusher["dipole_mean"]),
                   *((fastest.dipole_max, fastest.dipole_mean, fastest.speed) if fastest else (None, None, None)),
                   tightest.dipole_max, tightest.dipole_mean, tightest.speed)

    @property
    def verdict(self) -> str:
        return "puller" if self.fastest_speed is not None else "no puller"


@dataclass(frozen=True)
class RewardsStudy:
    """Notebook 09's answers."""

    efficiency: tuple[Efficiency, ...] = ()
    efficiency_windows: tuple[EfficiencyWindow, ...] = ()
    dipole_windows: tuple[DipoleWindow, ...] = ()
    bounds: tuple[DipoleBound, ...] = ()
    pullers: tuple[Puller, ...] = ()

    @classmethod
    def of(cls, strokes: Sequence[Mapping] = (), optima: Sequence[Mapping] = (),
           efficiency_windows: Sequence[Mapping] = (), dipole_windows: Sequence[Mapping] = (),
           fronts: Mapping[float, Sequence[Mapping]] | None = None,
           pushers: Mapping[float, Mapping[str, float]] | None = None) -> RewardsStudy:
        """From `other_rewards.stroke_rows` (the efficiency reward), `reward_optima` (for S), `windows` of the first
        efficiency and speed-dipole runs, and `dipole_front` with the speed-trained pusher's stroke metrics per R_b."""
        optimum = {float(a["rb"]): a.get("efficiency", math.nan) for a in optima}
        efficiency = tuple(Efficiency(
            float(r["rb"]), r["mode"], int(r["runs"]), *(float(r[k]) for k in (
                "efficiency", "speed", "frequency", "power_ratio", "dipole_mean", "speed_trained_efficiency",
                "speed_trained_speed", "speed_trained_frequency")),
            optimum.get(float(r["rb"])) if r["mode"] == "S" else None)
            for r in strokes if r.get("efficiency") is not None)
        bounds = {rb: tuple(DipoleBound(float(rb), float(r["dipole_max"]), r.get("dipole_mean"), r.get("speed"),
                                        r.get("analytic_dipole_mean"), r.get("analytic_speed")) for r in rows)
                  for rb, rows in sorted((fronts or {}).items()) if rows}
        return cls(efficiency, _efficiency_windows(efficiency_windows), _dipole_windows(dipole_windows),
                   tuple(b for rows in bounds.values() for b in rows),
                   tuple(Puller.of(rows, (pushers or {})[rb]) for rb, rows in bounds.items()))


def _mean(values: Sequence[float | None]) -> float:
    """The mean of the values given (NaN for none)."""
    given = [float(v) for v in values if v is not None and not math.isnan(float(v))]
    return float(np.mean(given)) if given else math.nan


def _efficiency_windows(rows: Sequence[Mapping]) -> tuple[EfficiencyWindow, ...]:
    return tuple(EfficiencyWindow(rb, len(g), _mean([r["window_efficiency"] for r in g]),
                                  _mean([r["tapered_efficiency"] for r in g]),
                                  _mean([r["stroke_efficiency"] for r in g]))
                 for rb, g in _groups(rows, lambda r: float(r["rb"])))


def _dipole_windows(rows: Sequence[Mapping]) -> tuple[DipoleWindow, ...]:
    out = []
    for (rb, x), g in _groups(rows, lambda r: (float(r["rb"]), -float(r["dipole_max"]))):
        strokes = [float(r["stroke_dipole"]) for r in g if r["stroke_dipole"] is not None]
        out.append(DipoleWindow(rb, -x, len(g), _mean([r["window_dipole"] for r in g]),
                                _mean([r["tapered_dipole"] for r in g]), _mean(strokes),
                                sum(s > -x for s in strokes), len(strokes)))
    return tuple(out)


def _groups(rows: Sequence[Mapping], key: typing.Callable) -> list[tuple]:
    groups: dict = {}
    for r in rows:
        groups.setdefault(key(r), []).append(r)
    return sorted(groups.items())


# --- the cache --------------------------------------------------------------------------------------------------

#: A study's cache file in the notebooks' output folder, by study.
STUDIES = {"noise": NoiseStudy, "rewards": RewardsStudy}


def cache_path(out: Path, study: str) -> Path:
    return Path(out) / f"answers_{study}.json"


def write(out: Path, rows: NoiseStudy | RewardsStudy) -> Path:
    """Write a study's answers into its cache in `out` (the notebooks' output folder); its path."""
    study = next(name for name, cls in STUDIES.items() if isinstance(rows, cls))
    path = cache_path(out, study)
    write_json(path, {"biflag": biflag.__version__, "study": study, "rows": asdict(rows)})
    return path


def read(out: Path, study: str) -> NoiseStudy | RewardsStudy | None:
    """A study's answers from its cache in `out`; None if its notebook has not written one (StaleAnswers if it
    cannot be read as this version's rows)."""
    path = cache_path(out, study)
    if not path.exists():
        return None
    redo = f"run `make paper` (or notebook {'08' if study == 'noise' else '09'})"
    try:
        cached = read_json(path)
        if cached.get("biflag") != biflag.__version__ or cached.get("study") != study:
            raise StaleAnswers(f"{path}: written by biflag {cached.get('biflag')}, this is"
                               f" {biflag.__version__}: {redo}")
        return _load(STUDIES[study], cached["rows"])
    except StaleAnswers:
        raise
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise StaleAnswers(f"{path}: unreadable ({type(exc).__name__}: {str(exc).splitlines()[0][:80]}): {redo}"
                           ) from None


def _load(cls: type, values: Mapping):
    """A dataclass from its `asdict` (tuples of rows, tuples of numbers), refusing missing or unknown fields."""
    hints = typing.get_type_hints(cls)
    if set(values) != {f.name for f in fields(cls)}:
        raise TypeError(f"{cls.__name__} fields differ: {sorted(set(values) ^ {f.name for f in fields(cls)})}")
    out = {}
    for name, value in values.items():
        args = typing.get_args(hints[name])
        if typing.get_origin(hints[name]) is tuple:
            out[name] = tuple(_load(args[0], v) if is_dataclass(args[0]) else v for v in value)
        else:
            out[name] = value
    return cls(**out)


# --- Markdown ---------------------------------------------------------------------------------------------------

#: A question whose notebook has not cached its answers.
NOT_COMPUTED = "Not yet computed (notebook {}, `make paper`)."
#: Noise training with no noise-trained runs shipped in data/noise.
NOT_TRAINED = "No noise-trained runs in `data/noise/` (`make sweep-noise` trains them)."


def _level(kT: float | None) -> str:
    return "-" if kT is None else temperature(kT)


def _pm(x: float, se: float, fmt: str = ".5f") -> str:
    return f"{x:{fmt}} ± {se:{fmt.lstrip('+')}}" if not math.isnan(se) else f"{x:{fmt}}"


def claims_answer(claims: Claims, link: str = "#the-papers-statements-next-to-ours") -> str:
    """The paper's claims in one sentence."""
    if claims.verdict == "no data":
        return "No trained runs in `data/`: no claim of the paper checked."
    differ = "" if not claims.differ else f"; not: {', '.join(claims.differ)}"
    return f"{claims.agree} of the paper's {claims.total} checkable claims agree with ours ([table]({link})){differ}."


def robustness_answer(study: NoiseStudy | None) -> list[str]:
    """Robustness and synchrony in three sentences: the fitness kept at 300 K, where slips begin, and where
    synchrony is lost against where the speed halves."""
    if study is None or not study.robustness:
        return [NOT_COMPUTED.format("08")]
    rows = study.robustness
    room = [r for r in rows if r.at(ROOM_KT) is not None]
    kept = [r.fitness[r.at(ROOM_KT)] for r in room]
    se = max(r.fitness_se[r.at(ROOM_KT)] for r in room) if room else math.nan
    first = (f"At {temperature(ROOM_KT)} the noise-free strokes keep {_span([100 * k for k in kept], '.1f')} %"
             f" of their fitness (s.e. ≤ {100 * se:.1f} %)." if room else "")
    slips = [r.slips_begin for r in rows if r.slips_begin is not None]
    second = (f"Phase slips begin at {temperatures(min(slips), max(slips))}." if slips
              else "No phase slips in the range studied.")
    halves = [r.speed_halved for r in rows if r.speed_halved is not None]
    lost = [r.sync_lost for r in rows if r.sync_lost is not None]
    before = sum(r.verdict == "before" for r in rows)
    halving = f"the speed halves at {temperatures(min(halves), max(halves))}" if halves else ""
    if not lost:
        third = "Synchrony holds in the range studied" + (f", while {halving}." if halves else
                                                         ", and the speed never halves there.")
    else:
        third = f"Synchrony is lost at {temperatures(min(lost), max(lost))}" + (
            f", before {halving}, in {before} of {len(rows)} (R_b, mode)." if halves else
            ", and the speed never halves there.")
    return [s for s in (first, second, third) if s]


def training_answer(study: NoiseStudy | None) -> str:
    """Does training under noise change the optimal policy? One sentence."""
    if study is None:
        return NOT_COMPUTED.format("08")
    rows = study.training
    if not rows:
        return NOT_TRAINED
    faster = [r for r in rows if r.verdict == "faster"]
    tested = [r for r in rows if r.verdict != "untested"]
    if not tested:
        return f"Untested: no standard error at any of {len(rows)} (R_b, mode, kT) (a single seed each)."
    if not faster:
        slower = sum(r.verdict == "slower" for r in rows)
        gains = [100 * r.seeds_gain / r.quiet for r in tested if r.quiet > 0]
        return (f"No: at none of {len(tested)} (R_b, mode, kT) is a typical noise-trained run faster than its twin"
                + (f"; at {slower} it is slower" if slower else "")
                + (f" (typical gain {_span(gains, '+.1f')} % of the best twin's fitness)." if gains else "."))
    ratios = [r.ratio for r in faster if not math.isnan(r.ratio)]
    sigmas = [r.seeds_gain / r.seeds_gain_se for r in faster if r.seeds_gain_se > 0]  # s.e. 0: no spread to count
    by = f", by {min(sigmas):.1f} s.e. or more" if sigmas else ""
    return (f"Yes at {len(faster)} of {len(tested)} (R_b, mode, kT), from {temperature(min(r.kT for r in faster))}:"
            f" a typical noise-trained run beats its twin{by}."
            + (f" There the best is {_span(ratios, '.2f')} times the best twin's." if ratios else ""))


def efficiency_answer(study: RewardsStudy | None) -> str:
    """How efficient can a stroke be? One sentence."""
    if study is None:
        return NOT_COMPUTED.format("09")
    rows = study.efficiency
    if not rows:
        return "Not yet trained (`make sweep-rewards`)."
    best = max(rows, key=lambda r: r.efficiency)
    tested = [r for r in rows if r.verdict != "untested"]
    above = [r for r in tested if r.verdict == "above"]
    versus = (f", above the analytic optimum at {len(above)} of {len(tested)} R_b" if tested else "")
    return (f"The most efficient stroke reaches {100 * best.efficiency:.2f} % (R_b = {best.rb:g}, {best.mode},"
            f" {best.speed / best.speed_trained_speed:.2f} of the speed-trained speed){versus};"
            f" the paper ~{report.CLAIMS['efficiency'].value:g} %, Tam & Hosoi {report.TAM_HOSOI_EFFICIENCY:g} %.")


def puller_answer(study: RewardsStudy | None) -> str:
    """Can the model swim forward as a puller, at what speed? One sentence."""
    if study is None:
        return NOT_COMPUTED.format("09")
    rows = study.pullers
    if not rows:
        return "Not yet trained (`make sweep-rewards`)."
    found = [r for r in rows if r.verdict == "puller"]
    if not found:
        return f"No trained stroke swims forward as a puller (R_b = {', '.join(f'{r.rb:g}' for r in rows)})."
    return "The learned strokes push, but a puller swims forward too: " + "; ".join(
        f"at R_b = {r.rb:g}, p̄ = {r.fastest_dipole_mean:+.2f} at {r.fastest_speed / r.pusher_speed:.2f}"
        " of the pusher's speed" for r in found) + "."


def answers_markdown(claims: Claims, noise_study: NoiseStudy | None, rewards: RewardsStudy | None) -> str:
    """REPRODUCTION.md's opening: one bullet per question, one or two sentences each."""
    return "\n".join([
        f"- **The paper's claims.** {claims_answer(claims)}",
        f"- **Thermal noise: robustness and synchrony.** {' '.join(robustness_answer(noise_study))}"
        " ([section](#beyond-the-paper-thermal-noise))",
        f"- **Does training under noise change the optimal policy?** {training_answer(noise_study)}",
        f"- **Efficiency-optimal strokes.** {efficiency_answer(rewards)} ([section](#other-rewards-efficiency))",
        f"- **Pusher or puller?** {puller_answer(rewards)} ([section](#other-rewards-pusher-or-puller))",
        "",
    ])


def _phase_lines(study: NoiseStudy) -> list[str]:
    """The synchrony study: where slips begin, then a table of the lowest locking and one of the diffusion."""
    rows = study.robustness
    slips = [r.slips_begin for r in rows if r.slips_begin is not None]
    out = [f"Phase slips begin at {temperatures(min(slips), max(slips))}, by R_b and mode." if slips else
           "No phase slips in the range studied.", "",
           "The lowest phase locking while a stroke is left, and whether synchrony is lost before the speed halves:",
           ""]
    locking = []
    for r in rows:
        measured = [i for i, k in enumerate(r.levels) if k and (r.stroke_gone is None or k < r.stroke_gone)]
        i = min(measured, key=lambda i: r.locking[i]) if measured else None
        locking.append([f"{r.rb:g}", r.mode, "-" if i is None else f"{r.locking[i]:.3f}",
                        "-" if i is None else temperature(r.levels[i]), r.verdict])
    out += [table(["R_b", "mode", "lowest locking", "at", "synchrony lost, against the speed halving"], locking), ""]
    if study.diffusion:
        d0 = study.diffusion[0]
        out += [f"The phase difference's diffusion coefficient D (rad² per unit time; Var(phi2 - phi3) = 2 D t),"
                f" from {d0.realizations} realizations of {d0.steps} steps:", "",
                table(["R_b", "mode", "level", "D", "verdict"],
                      [[f"{d.rb:g}", d.mode, temperature(d.kT), f"{scientific(d.D)} ± {scientific(d.D_se, 1)}",
                        d.verdict] for d in study.diffusion]), ""]
    return out


def noise_markdown(study: NoiseStudy | None, stop_rule: tuple[list[dict], list[dict]] | None = None) -> str:
    """The noise study's tables and findings (no figures); `stop_rule`: `noise.stop_rule_tables()` for the table
    of the old contact model beside the new."""
    if study is None or not study.robustness:
        return NOT_COMPUTED.format("08") + "\n"
    rows = study.robustness
    lines = [f"Each best noise-free policy under thermal noise, {rows[0].realizations} realizations per level."
             " Overlapping beads move with the generalized Rotne–Prager–Yamakawa mobility; nothing stops.", "",
             "The levels at which each change first shows:", ""]
    lines += [table(["R_b", "mode", "fitness at 300 K", "slips begin", "synchrony lost", "speed halves",
                     "stroke gone", "deepest overlap (R_f) at 300 K / at the top"],
                    [[f"{r.rb:g}", r.mode, _pm(r.fitness[r.at(ROOM_KT)], r.fitness_se[r.at(ROOM_KT)], ".3f")
                      if r.at(ROOM_KT) is not None else "-",
                      *map(_level, (r.slips_begin, r.sync_lost, r.speed_halved, r.stroke_gone)),
                      (f"{r.deepest_overlap[r.at(ROOM_KT)]:.2f}" if r.at(ROOM_KT) is not None else "-")
                      + f" / {r.deepest_overlap[-1]:.2f}"] for r in rows]), ""]
    lines += _phase_lines(study)
    if stop_rule is not None:
        lines += _contact_model(rows, *stop_rule, study.training)
    if study.time_steps:
        lines += ["The time step: the mean fitness with dt, dt/2 and dt/4 over the same window (independent"
                  " realizations):", "",
                  table(["R_b", "mode", "level",
                         *(f"dt/{n}" if n > 1 else "dt" for n in study.time_steps[0].refinements), "verdict"],
                        [[f"{t.rb:g}", t.mode, temperature(t.kT), *map(_pm, t.fitness, t.fitness_se), t.verdict]
                         for t in study.time_steps]), ""]
    lines += ["Trained under noise:", "", training_markdown(study.training)]
    return "\n".join(lines)


def _contact_model(rows: Sequence[Robustness], old_robust: list[dict], old_trained: list[dict],
                   now: Sequence[NoiseTraining] = ()) -> list[str]:
    """The stop rule (biflag 0.5: a swimmer stopped where its beads touched) beside the generalized mobility:
    robustness per (R_b, mode), and training under noise at each (R_b, mode, kT) the stop rule trained at, with the
    `now` row of the same (R_b, mode, kT) beside it (kT to the 3 digits of the levels: `_level_key`)."""
    out = []
    for r in rows:
        old = sorted((o for o in old_robust if (float(o["rb"]), o["mode"]) == (r.rb, r.mode)),
                     key=lambda o: float(o["kT"]))
        if not old:
            continue
        touch = next((float(o["kT"]) for o in old if int(o["collisions"])), None)
        stop = next((float(o["kT"]) for o in old if int(o["collisions"]) == int(o["realizations"])), None)
        i = r.at(stop) if stop is not None else None
        out.append([f"{r.rb:g}", r.mode, _level(touch), _level(stop), f"{r.fitness[i]:.2f}" if i is not None else "-",
                    _level(r.stroke_gone)])
    trained_now = {(t.rb, t.mode, _level_key(t.kT)): t for t in now}
    gains = []
    for o in old_trained:
        rb, kT, best, twin = (float(o[k]) for k in ("rb", "kT", "trained", "quiet"))
        t = trained_now.get((rb, o["mode"], _level_key(kT)))
        gains.append([f"{rb:g}", o["mode"], temperature(kT), _ratio(best / twin if twin > 0 else math.nan),
                      noise.verdict(float(o["seeds_gain"]), float(o["seeds_gain_se"])),
                      *(("not trained", "not trained") if t is None else (_ratio(t.ratio), t.verdict))])
    return ["What the contact model changes. Under the stop rule (biflag 0.5) a swimmer stopped where two beads"
            " touched; now they overlap and are pushed apart:", "",
            table(["R_b", "mode", "stop rule: beads first touch", "stop rule: every realization stops",
                   "now: fitness / noise-free there", "now: stroke gone"], out), "",
            "Training under noise at each level the stop rule trained at, then and now: the best noise-trained run"
            " over the best twin, and the typical run's verdict (`noise.verdict` of its seed-paired gain):", "",
            table(["R_b", "mode", "level", "stop rule: best / twin", "stop rule: typical", "now: best / twin",
                   "now: typical"], gains), ""]


def _ratio(x: float) -> str:
    """A best / twin fitness ratio, "-" where it is undefined (NaN: the twin's fitness not positive)."""
    return "-" if math.isnan(x) else f"{x:.2f}"


def _level_key(kT: float) -> str:
    """A noise level to the 3 significant digits the levels are given in (`noise.KT_LEVELS`, the Makefile's)."""
    return f"{kT:.3g}"


def training_markdown(rows: Sequence[NoiseTraining]) -> str:
    """The noise-training comparison: one row per (R_b, mode, kT) with its verdicts, and the fitted policies."""
    if not rows:
        return NOT_TRAINED + "\n"
    lines = ["Each noise-trained best against the best of its noise-free twins (the paper's runs of the same"
             " seeds), both picked alike in held-out realizations, then compared in the same realizations"
             " (paired).", "",
             "- *runs*: seeds trained; *ended early*: runs that neat-python stopped before their last generation"
             " ([Decisions](docs/model.md#decisions)), with the best of the generations they ran.",
             "- *its gain*: the best's paired gain; *typical gain*: the mean over seeds of noise-trained less twin.",
             "- *seeds faster / slower*: seeds whose noise-trained run beats (or trails) its twin by > 2 s.e.",
             "- *verdict*: the typical gain against 2 s.e.", ""]
    lines += [table(["R_b", "mode", "level", "runs", "best trained (seed)", "best twin (seed)", "best / twin",
                     "its gain", "typical gain", "seeds faster / slower", "beads overlapped", "verdict"],
                    [[f"{r.rb:g}", r.mode, temperature(r.kT),
                      f"{r.runs} ({r.ended_early} ended early)" if r.ended_early else str(r.runs),
                      f"{_pm(r.trained, r.trained_se)} ({r.seed})", f"{_pm(r.quiet, r.quiet_se)} ({r.quiet_seed})",
                      _ratio(r.ratio), _pm(r.gain, r.gain_se, "+.5f"),
                      "-" if math.isnan(r.seeds_gain_se) else _pm(r.seeds_gain, r.seeds_gain_se, "+.5f"),
                      f"{r.seeds_faster} / {r.seeds_slower}",
                      f"{r.trained_overlapped} / {r.quiet_overlapped} of {r.realizations}", r.verdict]
                     for r in rows]), ""]
    lines += ["The paper's analytic policy fitted to each best along its noise-free stroke, the twin's in brackets."
              " l23 at l12 = l_b: where the stroke meets the f12 boundary (l_a, its intercept at l12 = 0, trades"
              " off against c_a). Agreement: the fraction of the stroke on which the fit has the network's sign.", ""]
    lines += [table(["R_b", "mode", "level", "l_a", "l_b", "c_a", "l23 at l12 = l_b", "agreement f12 / f13 / f23"],
                    [[f"{r.rb:g}", r.mode, temperature(r.kT),
                      *(f"{r.fit[i]:+.2f} ({r.quiet_fit[i]:+.2f})" for i in range(4)),
                      " / ".join(f"{r.fit[i]:.2f} ({r.quiet_fit[i]:.2f})" for i in range(4, 7))] for r in rows])]
    return "\n".join(lines)


def _percent(x: float | None) -> str:
    return "-" if x is None else "no stroke" if math.isnan(x) else f"{100 * x:.3f} %"


def _signed(x: float | None, fmt: str) -> str:
    return "no stroke" if x is None or math.isnan(float(x)) else f"{float(x):{fmt}}"


def rewards_markdown(study: RewardsStudy | None) -> str:
    """The rewards study's tables (no figures)."""
    if study is None:
        return NOT_COMPUTED.format("09") + "\n"
    lines = []
    if study.efficiency_windows:
        lines += ["What the first efficiency runs' fitness measured (`efficiency`: plain means of speed and power over"
                  " the training window), mean over each body size's runs:", "",
                  table(["R_b", "runs", "window", "tapered window", "strokes'", "verdict"],
                        [[f"{w.rb:g}", str(w.runs), *map(_percent, (w.window, w.tapered, w.strokes)), w.verdict]
                         for w in study.efficiency_windows]), ""]
    if study.efficiency:
        lines += ["Best network trained for the strokes' efficiency (`stroke-efficiency`) against the paper's"
                  " speed-trained one, stroke metrics after the transient. Beside them the analytic policy optimised"
                  f" for the same reward. The paper: {report.CLAIMS['efficiency'].paper}; Tam & Hosoi: up to"
                  f" {report.TAM_HOSOI_EFFICIENCY:g} %.", "",
                  table(["R_b", "mode", "runs", "efficiency", "speed-trained efficiency", "analytic optimum",
                         "speed / speed-trained", "frequency / speed-trained", "P/P0", "p_bar", "verdict"],
                        [[f"{r.rb:g}", r.mode, str(r.runs), *map(_percent, (
                            r.efficiency, r.speed_trained_efficiency, r.analytic_efficiency)),
                          f"{r.speed / r.speed_trained_speed:.2f}", f"{r.frequency / r.speed_trained_frequency:.2f}",
                          f"{r.power_ratio:.3f}", f"{r.dipole_mean:+.2f}", r.verdict] for r in study.efficiency]),
                  "", "*verdict*: the network's efficiency against the analytic optimum's.", ""]
    if study.dipole_windows:
        lines += ["What a bound X on the window's plain mean dipole constrained in the first runs (`speed-dipole`),"
                  " mean over each bound's runs:", "",
                  table(["R_b", "X", "runs", "window mean", "tapered window mean", "strokes' p_bar",
                         "strokes above X", "verdict"],
                        [[f"{w.rb:g}", f"{w.dipole_max:g}", str(w.runs), f"{w.window:+.2f}", f"{w.tapered:+.2f}",
                          _signed(w.strokes, "+.2f"), f"{w.above} of {w.with_stroke}", w.verdict]
                         for w in study.dipole_windows]), ""]
    if study.bounds:
        lines += ["Strokes trained for speed under a bound X on the strokes' mean force dipole"
                  " (`speed-stroke-dipole`, best run per bound), and the analytic family's optimum under the same"
                  " bound:", "",
                  table(["R_b", "X", "p_bar", "speed", "analytic p_bar", "analytic speed", "verdict"],
                        [[f"{b.rb:g}", f"{b.dipole_max:g}", _signed(b.dipole_mean, "+.2f"), _signed(b.speed, ".5f"),
                          _signed(b.analytic_dipole_mean, "+.2f"), _signed(b.analytic_speed, ".5f"), b.verdict]
                         for b in study.bounds]), ""]
        lines += ["Against the speed-trained pusher:", "",
                  table(["R_b", "pusher p_bar", "pusher speed", "fastest puller: X", "p_bar", "speed / pusher's",
                         "tightest X", "its p_bar", "its speed / pusher's", "verdict"],
                        [[f"{p.rb:g}", f"{p.pusher_dipole_mean:+.2f}", f"{p.pusher_speed:.5f}",
                          "-" if p.fastest_bound is None else f"{p.fastest_bound:g}",
                          _signed(p.fastest_dipole_mean, "+.2f"),
                          "-" if p.fastest_speed is None else f"{p.fastest_speed / p.pusher_speed:.2f}",
                          f"{p.tightest_bound:g}", _signed(p.tightest_dipole_mean, "+.2f"),
                          "-" if not (p.tightest_speed or 0) > 0 else f"{p.tightest_speed / p.pusher_speed:.2f}",
                          p.verdict] for p in study.pullers]), ""]
    return "\n".join(lines) if lines else "No runs trained for other rewards are shipped yet (`make sweep-rewards`).\n"
