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
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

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


def stroke_rows(data: Path, reward: str, quiet_data: Path = results.DATA) -> list[dict]:
    """Per (R_b, mode, reward_args) trained for `reward`: the best run's stroke metrics and the speed-trained's."""
    rows = []
    for rb, mode, args in trained(data, reward):
        best = results.best_run(rb, mode, data, reward=reward, reward_args=args)
        rows.append({"rb": rb, "mode": mode, "reward": reward, **args, "seed": best.spec.seed,
                     "runs": len(results.runs(rb, mode, data, reward=reward, reward_args=args)),
                     **_metrics(best), "fitness": best.best_record["fitness"],  # the reward's, not the speed's
                     **{f"speed_trained_{k}": v for k, v in _metrics(results.best_run(rb, mode, quiet_data)).items()
                        if k in ("speed", "efficiency", "power_ratio", "frequency", "dipole_mean")}})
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
                 reward: str = DIPOLE_REWARD) -> list[dict]:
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
        rows.append({"rb": rb, "mode": mode, "reward": reward, "dipole_max": args["dipole_max"], "seed": best.spec.seed,
                     **{k: v for k, v in _metrics(best).items() if k in ("speed", "dipole_mean", "efficiency")},
                     "analytic_speed": analytic.get("speed"), "analytic_dipole_mean": analytic.get("dipole_mean"),
                     **{f"analytic_{key}": analytic[key] for key in ("l_a", "l_b", "c_a")}})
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


def windows(data: Path, reward: str, mode: str = "S") -> list[dict]:
    """Every run trained for `reward`: its speed, efficiency and mean dipole over the training window as plain means
    (what efficiency and speed-dipole reward) and as tapered ones (what stroke-efficiency and speed-stroke-dipole
    reward), beside its strokes' after the transient (`metrics.stroke_metrics`; None without a periodic stroke)."""
    rows = []
    for rb, m, args in trained(data, reward):
        if m != mode:
            continue
        for run in results.runs(rb, mode, data, reward=reward, reward_args=args):
            _, w, strokes = _window(run)
            rows.append({"rb": rb, "mode": mode, "reward": reward, **args, "seed": run.spec.seed,
                         "fitness": run.best_record["fitness"],
                         "window_speed": float(w.speed[0]), "tapered_speed": float(w.tapered_speed[0]),
                         "stroke_speed": strokes.get("speed"),
                         "window_efficiency": float(rewards.fitness("efficiency", w, {"min_speed": 0.0})[0]),
                         "tapered_efficiency": float(rewards.fitness("stroke-efficiency", w, {"min_speed": 0.0})[0]),
                         "stroke_efficiency": strokes.get("efficiency"),
                         "window_dipole": float(w.mean_dipole[0]), "tapered_dipole": float(w.tapered_mean_dipole[0]),
                         "stroke_dipole": strokes.get("dipole_mean")})
    return rows


def dipole_series(run: results.Run) -> dict:
    """A run's force dipole p(t) over its training window (time, p, the taper's weights), its plain and tapered
    window means and its strokes' p_bar after the transient (None without a periodic stroke)."""
    traj, w, strokes = _window(run)
    steps = w.steps
    return {"time": np.arange(steps) * traj.params.dt, "p": force_dipole(traj)[:steps], "weights": taper(steps),
            "window_mean": float(w.mean_dipole[0]), "tapered_mean": float(w.tapered_mean_dipole[0]),
            "stroke_mean": strokes.get("dipole_mean"), "dipole_max": run.spec.reward_args.get("dipole_max")}
