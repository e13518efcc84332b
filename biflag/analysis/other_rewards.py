"""Rewards beyond speed (notebook 09): efficiency-trained strokes, and the speed cost of a bound on the dipole.

* `stroke_rows`: the best run's stroke metrics for each (R_b, mode) and reward, the
  paper's speed-trained runs beside the others.
* `analytic_optimum`: the paper's analytic (sign) policy optimised with CMA-ES for a
  reward, as a check of NEAT: a network, which can use forces below f_max, should do
  at least as well; `reward_optima`: at several R_b, each from the better of two starts.
* `dipole_front`: for each bound X on the strokes' mean force dipole (speed-stroke-dipole),
  the fastest stroke that keeps p_bar <= X, from the trained runs and from the analytic family
  (its optimum continued from bound to bound).
* `windows`: what a reward measured in each run, plain and tapered means over the
  training window, beside its strokes' metrics; `dipole_series`: one run's p(t) over
  its window, with both means.
* `study`: all of it, as notebook 09 shows it (`RewardsStudy`: typed rows and their verdicts).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from biflag.analysis import flows
from biflag.analysis.gaits import Gait
from biflag.analysis.noise import NOT_CACHED
from biflag.analysis.policy_maps import optimise_analytic
from biflag.analysis.strokes import speed_optimum
from biflag.data import results
from biflag.model import rewards
from biflag.model.kernel import simulate
from biflag.model.metrics import NoStroke, force_dipole, stroke_metrics
from biflag.model.params import ANALYSIS_STEPS, Params
from biflag.model.rewards import Integrals, taper
from biflag.model.trajectory import Trajectory

#: The study's rewards: of the strokes (tapered means), which the start's transient and the window's cut cannot game.
EFFICIENCY_REWARD = "stroke-efficiency"
DIPOLE_REWARD = "speed-stroke-dipole"

#: A plain window mean that exceeds the strokes' by more than this (relative) was won by the start's transient.
GAMED = 0.05


class Verdict(enum.Enum):
    """The rewards study's verdicts, in the words its tables print."""

    ABOVE = "above"  # the network's efficiency above the analytic optimum's (`Efficiency.verdict`)
    BELOW = "below"
    UNTESTED = "untested"
    NO_STROKE = "no stroke"
    GAMED = "gamed"  # the window's mean was won by the start's transient, or a bound met by the window only
    FAIR = "fair"
    MET = "met"
    PULLER = "puller"  # p_bar < 0, swimming forward
    PUSHER = "pusher"
    NO_PULLER = "no puller"


def trained(data: Path, reward: str) -> list[tuple[float, str, dict[str, float]]]:
    """(R_b, mode, reward_args) of every group of runs of `reward` in data/ (from its index and run specs)."""
    keys = {(float(r["rb"]), r["mode"]) for r in results.study_index(data) if r["reward"] == reward}
    groups = {}
    for rb, mode in sorted(keys):
        for run in results.runs(rb, mode, data, reward=reward):
            groups[(rb, mode, tuple(sorted(run.spec.reward_args.items())))] = None
    return [(rb, mode, dict(args)) for rb, mode, args in groups]


def _metrics(run: results.Run) -> dict:
    return _stroke_metrics(run.trajectory())


def _stroke_metrics(traj: Trajectory) -> dict:
    """`stroke_metrics`, or {} without a periodic stroke."""
    try:
        return stroke_metrics(traj)
    except NoStroke:
        return {}


def _window(run: results.Run) -> tuple[Trajectory, Integrals, dict]:
    """A run's trajectory, the integrals of its training window and its stroke metrics (`_stroke_metrics`)."""
    traj = run.trajectory()
    return traj, Integrals.of_trajectory(traj, min(run.spec.steps, traj.steps)), _stroke_metrics(traj)


def stroke_rows(data: Path, reward: str, quiet_data: Path = results.DATA) -> list[Efficiency]:
    """Per (R_b, mode, reward_args) trained for `reward`: the best run's stroke metrics beside the speed-trained
    best's (NaN: no periodic stroke), not yet set beside an analytic optimum."""
    rows = []
    for rb, mode, args in trained(data, reward):
        best = results.best_run(rb, mode, data, reward=reward, reward_args=args)
        mine, quiet = _metrics(best), _metrics(results.best_run(rb, mode, quiet_data))
        rows.append(Efficiency(rb, mode, len(results.runs(rb, mode, data, reward=reward, reward_args=args)),
                               best.spec.seed, *(mine.get(k, math.nan) for k in _STROKE),
                               *(quiet.get(k, math.nan) for k in _STROKE[:4])))
    return rows


def analytic_optimum(rb: float, reward: str, reward_args: dict[str, float] | None = None,
                     start: tuple[float, float, float] = (-5.0, 8.0, 1.5), evaluations: int = 480) -> dict:
    """The sign policy optimised for `reward` by CMA-ES from `start`, and its stroke metrics (13 000 steps)."""
    params = Params(R_b=rb)
    best = optimise_analytic(params, start, evaluations, reward=reward, reward_args=reward_args)
    try:
        m = stroke_metrics(simulate(best.policy, params, ANALYSIS_STEPS))
    except NoStroke:
        m = {}
    return {"rb": rb, "reward": reward, **(reward_args or {}), "l_a": best.l_a, "l_b": best.l_b, "c_a": best.c_a,
            **m, "fitness": best.fitness}  # the reward's fitness, not stroke_metrics' (the speed's)


def _parameters(optimum: dict) -> tuple[float, float, float]:
    """(l_a, l_b, c_a) of an `analytic_optimum` row."""
    return optimum["l_a"], optimum["l_b"], optimum["c_a"]


def reward_optima(rbs: Sequence[float], reward: str, evaluations: int = 480) -> list[dict]:
    """`analytic_optimum` for `reward` at each R_b (ascending), the better of two starts: the family's speed optimum
    at that R_b, and the optimum found at the R_b before. From the speed optimum alone CMA-ES ended without a
    periodic stroke at R_b = 7 for stroke-efficiency; the better start is the one whose optimum has a stroke and
    the higher fitness."""
    out, previous = [], None
    for rb in sorted(rbs):
        fastest = _parameters(speed_optimum(rb, evaluations=evaluations))
        starts = [fastest] + ([_parameters(previous)] if previous else [])
        found = [analytic_optimum(rb, reward, start=start, evaluations=evaluations) for start in starts]
        best = max(found, key=lambda a: ("efficiency" in a, a["fitness"]))
        out.append(best)
        previous = best
    return out


def dipole_front(data: Path, rb: float, mode: str = "S", evaluations: int = 480,
                 reward: str = DIPOLE_REWARD) -> list[DipoleBound]:
    """For each dipole bound trained at R_b, tightest last: the best run's stroke (speed, p_bar) and the analytic
    family's optimum under the same bound.

    The analytic optima are continued down the bounds: the loosest starts from the family's speed optimum at this
    R_b, each tighter one from the optimum of the bound before. From the speed optimum alone CMA-ES does not find
    the pullers at R_b = 5 (X <= 1.5 ends in a policy without a periodic stroke), which the continuation reaches.
    """
    groups = sorted((args for r_b, m, args in trained(data, reward) if (r_b, m) == (rb, mode)),
                    key=lambda args: -args["dipole_max"])
    start, rows = _parameters(speed_optimum(rb, evaluations=evaluations)), []
    for args in groups:
        best = results.best_run(rb, mode, data, reward=reward, reward_args=args)
        analytic = analytic_optimum(rb, reward, args, start, evaluations)
        start = _parameters(analytic)
        stroke = _metrics(best)
        rows.append(DipoleBound(rb, args["dipole_max"], stroke.get("dipole_mean"), stroke.get("speed"),
                                analytic.get("dipole_mean"), analytic.get("speed"), mode, reward, best.spec.seed))
    return rows


def fastest_puller(data: Path, rbs: Sequence[float], mode: str = "S", reward: str = DIPOLE_REWARD
                   ) -> results.Run | None:
    """The run (trained for `reward`) whose stroke swims fastest forward with p_bar < 0, None if there is none."""
    best, best_speed = None, 0.0
    for rb, m, args in trained(data, reward):
        if rb not in rbs or m != mode:
            continue
        for run in results.runs(rb, mode, data, reward=reward, reward_args=args):
            metrics = _metrics(run)
            if metrics and metrics["dipole_mean"] < 0 and metrics["speed"] > best_speed:
                best, best_speed = run, metrics["speed"]
    return best


@dataclass(frozen=True)
class Window:
    """What a reward measured in one run (`windows`): its training window's plain and tapered means, beside its
    strokes' after the transient (None without a periodic stroke)."""

    rb: float
    mode: str
    reward: str
    dipole_max: float | None  # the reward's bound, if it has one
    seed: int
    fitness: float
    window_speed: float
    tapered_speed: float
    stroke_speed: float | None
    window_efficiency: float
    tapered_efficiency: float
    stroke_efficiency: float | None
    window_dipole: float
    tapered_dipole: float
    stroke_dipole: float | None


def windows(data: Path, reward: str, mode: str = "S") -> list[Window]:
    """Every run trained for `reward`: its speed, efficiency and mean dipole over the training window as plain means
    (what efficiency and speed-dipole reward) and as tapered ones (what stroke-efficiency and speed-stroke-dipole
    reward), beside its strokes' after the transient (`metrics.stroke_metrics`)."""
    rows = []
    for rb, m, args in trained(data, reward):
        if m != mode:
            continue
        for run in results.runs(rb, mode, data, reward=reward, reward_args=args):
            _, w, strokes = _window(run)
            rows.append(Window(
                rb, mode, reward, args.get("dipole_max"), run.spec.seed, run.best_record["fitness"],
                float(w.speed[0]), float(w.tapered_speed[0]), strokes.get("speed"),
                float(rewards.fitness("efficiency", w, {"min_speed": 0.0})[0]),
                float(rewards.fitness("stroke-efficiency", w, {"min_speed": 0.0})[0]), strokes.get("efficiency"),
                float(w.mean_dipole[0]), float(w.tapered_mean_dipole[0]), strokes.get("dipole_mean")))
    return rows


def dipole_series(run: results.Run) -> dict:
    """A run's force dipole p(t) over its training window (time, p, the taper's weights), its plain and tapered
    window means and its strokes' p_bar after the transient (None without a periodic stroke)."""
    traj, w, strokes = _window(run)
    steps = w.steps
    return {"time": np.arange(steps) * traj.params.dt, "p": force_dipole(traj)[:steps], "weights": taper(steps),
            "window_mean": float(w.mean_dipole[0]), "tapered_mean": float(w.tapered_mean_dipole[0]),
            "stroke_mean": strokes.get("dipole_mean"), "dipole_max": run.spec.reward_args.get("dipole_max")}


#: The stroke metrics an `Efficiency` row keeps of the trained best, in its order (the first four of the
#: speed-trained best's too).
_STROKE = ("efficiency", "speed", "frequency", "power_ratio", "dipole_mean")


@dataclass(frozen=True)
class Efficiency:
    """The best network trained for the strokes' efficiency (`stroke_rows`) against the speed-trained one, by their
    strokes' metrics (NaN: no periodic stroke), and the analytic policy optimised for the same reward (None: not
    optimised; NaN: its optimum has no stroke)."""

    rb: float
    mode: str
    runs: int
    seed: int  # of the best run
    efficiency: float
    speed: float
    frequency: float
    power_ratio: float
    dipole_mean: float
    speed_trained_efficiency: float
    speed_trained_speed: float
    speed_trained_frequency: float
    speed_trained_power_ratio: float
    analytic_efficiency: float | None = None

    @property
    def verdict(self) -> Verdict:
        """Does the network beat the analytic optimum? above, below or untested."""
        a = math.nan if self.analytic_efficiency is None else self.analytic_efficiency
        return Verdict.UNTESTED if math.isnan(a) else Verdict.ABOVE if self.efficiency > a else Verdict.BELOW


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
    def verdict(self) -> Verdict:
        """gamed: the plain window overstates the strokes' efficiency by more than GAMED; else fair."""
        return Verdict.NO_STROKE if math.isnan(self.strokes) else Verdict.GAMED \
            if self.window > (1 + GAMED) * self.strokes else Verdict.FAIR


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
    def verdict(self) -> Verdict:
        """gamed: some run's strokes exceed the bound; else met."""
        return Verdict.NO_STROKE if not self.with_stroke else Verdict.GAMED if self.above else Verdict.MET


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
    mode: str
    reward: str
    seed: int  # of the best run

    @property
    def verdict(self) -> Verdict:
        """puller (p_bar < 0, forward), pusher, or no stroke."""
        if self.speed is None or self.dipole_mean is None or not self.speed > 0:
            return Verdict.NO_STROKE
        return Verdict.PULLER if self.dipole_mean < 0 else Verdict.PUSHER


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

    @property
    def verdict(self) -> Verdict:
        return Verdict.PULLER if self.fastest_speed is not None else Verdict.NO_PULLER


def puller(bounds: Sequence[DipoleBound], pusher: Mapping[str, float]) -> Puller:
    """The `Puller` of one R_b's bounds, against the speed-trained pusher's stroke metrics."""
    pullers = [b for b in bounds if b.verdict is Verdict.PULLER]
    fastest = max(pullers, key=lambda b: b.speed) if pullers else None
    tightest = min(bounds, key=lambda b: b.dipole_max)
    return Puller(bounds[0].rb, float(pusher["speed"]), float(pusher["dipole_mean"]),
                  *((fastest.dipole_max, fastest.dipole_mean, fastest.speed) if fastest else (None, None, None)),
                  tightest.dipole_max, tightest.dipole_mean, tightest.speed)


def _mean(values: Sequence[float | None]) -> float:
    """The mean of the values given (NaN for none)."""
    given = [float(v) for v in values if v is not None and not math.isnan(float(v))]
    return float(np.mean(given)) if given else math.nan


def _groups(rows: Sequence[Window], key: Callable[[Window], object]) -> list[tuple]:
    groups: dict = {}
    for r in rows:
        groups.setdefault(key(r), []).append(r)
    return sorted(groups.items())


def efficiency_windows(rows: Sequence[Window]) -> tuple[EfficiencyWindow, ...]:
    """Per R_b, the means of the first efficiency runs' `windows`."""
    return tuple(EfficiencyWindow(rb, len(g), _mean([r.window_efficiency for r in g]),
                                  _mean([r.tapered_efficiency for r in g]), _mean([r.stroke_efficiency for r in g]))
                 for rb, g in _groups(rows, lambda r: r.rb))


def dipole_windows(rows: Sequence[Window]) -> tuple[DipoleWindow, ...]:
    """Per (R_b, bound), loosest first, the means of the first speed-dipole runs' `windows`."""
    out = []
    for (rb, x), g in _groups(rows, lambda r: (r.rb, -r.dipole_max)):
        strokes = [r.stroke_dipole for r in g if r.stroke_dipole is not None]
        out.append(DipoleWindow(rb, -x, len(g), _mean([r.window_dipole for r in g]),
                                _mean([r.tapered_dipole for r in g]), _mean(strokes), sum(s > -x for s in strokes),
                                len(strokes)))
    return tuple(out)


#: The first rewards, of the window's plain means: gamed by the start's transient (`windows` shows how).
FIRST_REWARDS = ("efficiency", "speed-dipole")


@dataclass(frozen=True)
class RewardsStudy:
    """Notebook 09's answers, and what its figures draw beside them (not cached)."""

    efficiency: tuple[Efficiency, ...] = ()
    efficiency_windows: tuple[EfficiencyWindow, ...] = ()
    dipole_windows: tuple[DipoleWindow, ...] = ()
    bounds: tuple[DipoleBound, ...] = ()
    pullers: tuple[Puller, ...] = ()
    optima: list[dict] = field(default_factory=list, metadata=NOT_CACHED)  # `reward_optima` of the same
    orbits: dict[str, Gait] = field(default_factory=dict, metadata=NOT_CACHED)  # near R_b = 5, by training
    efficiency_runs: tuple[Window, ...] = field(default=(), metadata=NOT_CACHED)  # the first efficiency runs
    dipole_runs: tuple[Window, ...] = field(default=(), metadata=NOT_CACHED)  # the first speed-dipole runs
    series: dict | None = field(default=None, metadata=NOT_CACHED)  # `dipole_series` of the most gamed bound
    flows: dict[str, tuple] = field(default_factory=dict, metadata=NOT_CACHED)  # label: (grid, flow, radii)


def study(data: Path, rbs: Sequence[float], front_rbs: Sequence[float], evaluations: int = 480,
          quick: bool = False) -> RewardsStudy:
    """The rewards study of notebook 09 on the runs in data/rewards/, beside the speed-trained ones in data/.

    Efficiency at `rbs`: the best efficiency-trained stroke, the analytic optimum for the same reward, the orbits
    near R_b = 5; pusher or puller at `front_rbs`: the dipole fronts, the fastest puller's flow beside the pusher's;
    and what the first rewards' windows measured, with the run whose strokes exceed its bound the most.
    quick: fewer CMA-ES evaluations and a coarser flow grid (CI).
    """
    evaluations, rewards_data = 48 if quick else evaluations, Path(data) / "rewards"
    have = {reward: bool(trained(rewards_data, reward)) for reward in (*FIRST_REWARDS, EFFICIENCY_REWARD,
                                                                       DIPOLE_REWARD)}
    first = {reward: windows(rewards_data, reward) if have[reward] else [] for reward in FIRST_REWARDS}
    strokes = [r for r in stroke_rows(rewards_data, EFFICIENCY_REWARD, data) if r.rb in rbs] \
        if have[EFFICIENCY_REWARD] else []
    optima = reward_optima(sorted({r.rb for r in strokes}), EFFICIENCY_REWARD, evaluations)
    optimum = {a["rb"]: a.get("efficiency", math.nan) for a in optima}
    efficiency = tuple(replace(r, analytic_efficiency=optimum.get(r.rb)) if r.mode == "S" else r
                       for r in strokes if not math.isnan(r.efficiency))
    return RewardsStudy(efficiency, efficiency_windows(first["efficiency"]), dipole_windows(first["speed-dipole"]),
                        *_fronts(data, front_rbs, evaluations, have[DIPOLE_REWARD]), optima,
                        _orbits(data, strokes), tuple(first["efficiency"]), tuple(first["speed-dipole"]),
                        _most_gamed(rewards_data, first["speed-dipole"]),
                        _puller_flows(data, front_rbs, 40 if quick else 120) if have[DIPOLE_REWARD] else {})


def _fronts(data: Path, rbs: Sequence[float], evaluations: int, trained_for: bool
            ) -> tuple[tuple[DipoleBound, ...], tuple[Puller, ...]]:
    """The `DipoleBound`s of every R_b trained under bounds (`dipole_front`), and its `Puller`."""
    bounds, pullers = [], []
    for rb in sorted(rbs):
        front = dipole_front(Path(data) / "rewards", rb, evaluations=evaluations) if trained_for else []
        if front:
            bounds += front
            pullers.append(puller(front, stroke_metrics(results.best_run(rb, "S", data).trajectory())))
    return tuple(bounds), tuple(pullers)


def _orbits(data: Path, strokes: Sequence[Efficiency]) -> dict[str, Gait]:
    """The S gaits, trained for efficiency and for speed, at the R_b of `strokes` nearest 5."""
    if not strokes:
        return {}
    rb = min(strokes, key=lambda r: abs(r.rb - 5.0)).rb
    return {"trained for efficiency": Gait.from_trajectory(results.best_run(
                rb, "S", Path(data) / "rewards", reward=EFFICIENCY_REWARD).trajectory()),
            "trained for speed": Gait.from_trajectory(results.best_run(rb, "S", data).trajectory())}


def _most_gamed(data: Path, rows: Sequence[Window]) -> dict | None:
    """`dipole_series` of the first speed-dipole run whose strokes exceed its bound the most (None: no stroke)."""
    settled = [r for r in rows if r.stroke_dipole is not None]
    if not settled:
        return None
    worst = max(settled, key=lambda r: r.stroke_dipole - r.dipole_max)
    return dipole_series(next(run for run in results.runs(worst.rb, "S", data, reward="speed-dipole",
                                                          reward_args={"dipole_max": worst.dipole_max})
                              if run.spec.seed == worst.seed))


def _puller_flows(data: Path, rbs: Sequence[float], n: int) -> dict[str, tuple]:
    """The stroke-averaged flows of the fastest puller and the speed-trained pusher of its R_b, by their labels."""
    found = fastest_puller(Path(data) / "rewards", rbs)
    if found is None:
        return {}
    grid = flows.body_grid(30.0, n)
    return {f"{label} (R_b = {run.spec.rb:g}, p_bar = {stroke_metrics(run.trajectory())['dipole_mean']:+.2f})":
            (grid, flows.averaged_flow(run.trajectory(), grid), run.spec.params.radii)
            for label, run in (("fastest puller", found), ("speed-trained pusher",
                                                           results.best_run(found.spec.rb, "S", data)))}
