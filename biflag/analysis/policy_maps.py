"""Policy maps and the paper's analytic policy (Sec. 4.4, fig. "policy").

* `policy_map`: each active force over a (l12, l23) grid with l13 = l12 (the plane
  near which every trained stroke runs), NaN where no swimmer shape exists.
* `fit_analytic`: the thresholds l_a, l_b and slope c_a of the analytic policy
  f12 = f13 = -f_max sign(l23 - c_a l12 - l_a), f23 = +f_max sign(l12 - l_b)
  (our sign convention: positive = extension) that best reproduce a policy's force
  signs, and the speed of that analytic policy against the original's.
* `optimise_analytic`: the analytic policy's three parameters optimised directly for
  speed with CMA-ES (the paper only read them off its maps).
"""

from __future__ import annotations

from dataclasses import dataclass

import cma
import numpy as np

from biflag.model import rewards
from biflag.model.kernel import population_integrals, simulate
from biflag.model.metrics import NoStroke, speed, stroke_crossings
from biflag.model.params import ANALYSIS_STEPS, TRAINING_STEPS, TRANSIENT, Params
from biflag.model.policies import Policy, forces_at, sign_policy

#: How far the map reaches beyond the arms' free ranges. An arm held at +-f_max by its own
#: force settles f_max/k = 1 R_f beyond its limit; the other arms push it further (strokes
#: reach ~1.8 R_f below l_bf_min), so 2.5 R_f shows every shape a stroke visits.
MARGIN = 2.5


def reachable(l12: np.ndarray, l23: np.ndarray, params: Params) -> np.ndarray:
    """Whether a swimmer with l13 = l12 and these l12, l23 exists: an isosceles triangle without overlapping beads."""
    return (l23 <= 2 * l12) & (l12 >= params.R_b + params.R_f) & (l23 >= 2 * params.R_f)


@dataclass(frozen=True)
class PolicyMap:
    """Active forces over a (l12, l23) grid with l13 = l12; NaN where `reachable` is false."""

    l12: np.ndarray  # (n12,)
    l23: np.ndarray  # (n23,)
    forces: np.ndarray  # (3, n23, n12): f12, f13, f23 at (l12[j], l23[i]), rows along l23 as imshow draws


def policy_map(
    policy: Policy, params: Params, n: int = 200,
    l12_range: tuple[float, float] | None = None, l23_range: tuple[float, float] | None = None,
) -> PolicyMap:
    """Map a policy on an n x n grid; default ranges: each arm's free range widened by MARGIN."""
    (bf_min, bf_max), _, (ff_min, ff_max) = params.arm_limits
    l12 = np.linspace(*(l12_range or (bf_min - MARGIN, bf_max + MARGIN)), n)
    l23 = np.linspace(*(l23_range or (ff_min - MARGIN, ff_max + MARGIN)), n)
    L12, L23 = np.meshgrid(l12, l23)
    forces = forces_at(policy, params.f_max, np.stack([L12, L12, L23], axis=-1))
    forces[~reachable(L12, L23, params)] = np.nan
    return PolicyMap(l12, l23, np.moveaxis(forces, -1, 0))


def best_thresholds(x: np.ndarray, above: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each row of x (..., n), the threshold t that best classifies `above` (n,) as x > t.

    Exact: every split between consecutive distinct sorted values is scored; the
    threshold is the midpoint of the best split (the first, if several tie). Returns
    the thresholds and their agreements (fractions of the n samples), shape (...).
    """
    order = np.argsort(x, axis=-1)
    xs = np.take_along_axis(x, order, axis=-1)
    a = above[order]
    # Split j lies between xs[j] and xs[j + 1]: right are the not-above up to j and the above after it.
    correct = np.cumsum(~a, axis=-1)[..., :-1] + a.sum(axis=-1, keepdims=True) - np.cumsum(a, axis=-1)[..., :-1]
    correct = np.where(xs[..., 1:] > xs[..., :-1], correct, -1)
    k = correct.argmax(axis=-1)[..., None]
    lo, hi = np.take_along_axis(xs, k, axis=-1), np.take_along_axis(xs, k + 1, axis=-1)
    return ((lo + hi) / 2)[..., 0], np.take_along_axis(correct, k, axis=-1)[..., 0] / x.shape[-1]


def _stroke_speed(policy: Policy, params: Params, steps: int, pos0: np.ndarray, transient: int) -> float:
    """Stroke-averaged speed of a policy from pos0; NaN, never a number, where it has no stroke (`metrics.NoStroke`:
    it stops, or swings without a regular period)."""
    try:
        return speed(simulate(policy, params, steps, pos0), transient)
    except NoStroke:
        return float("nan")


@dataclass(frozen=True)
class AnalyticPolicy:
    """The analytic policy's parameters: f12 = f13 = -f_max sign(l23 - c_a l12 - l_a), f23 = +f_max sign(l12 - l_b)."""

    l_a: float
    l_b: float
    c_a: float

    @property
    def policy(self) -> Policy:
        return sign_policy(self.l_a, self.l_b, self.c_a)

    @property
    def l23_at_l_b(self) -> float:
        """The f12 boundary's l23 at l12 = l_b, where the stroke meets it (l_a is its intercept at l12 = 0)."""
        return self.l_a + self.c_a * self.l_b


@dataclass(frozen=True)
class AnalyticFit(AnalyticPolicy):
    """The analytic policy fitted to a policy's force signs along that policy's own stroke."""

    agreement_f12: float  # fraction of the stroke's time steps where sign(f12) agrees
    agreement_f13: float  # the fit's f13 (its f12: the paper's policy is symmetric) against the policy's own f13
    agreement_f23: float
    speed: float  # stroke-averaged speed of the policy that was fitted
    fitted_speed: float  # of the fitted analytic policy, same initial conditions (NaN if it does not stroke)


#: Slopes c_a tried by `fit_analytic` (steps of 0.01, finer than a stroke pins the slope).
C_A_GRID = np.linspace(-3.0, 3.0, 601)


def fit_analytic(
    policy: Policy, params: Params, steps: int = ANALYSIS_STEPS, transient: int = TRANSIENT,
    c_a: np.ndarray = C_A_GRID, pos0: np.ndarray | None = None, jitter: float = 0.0, seed: int = 0,
) -> AnalyticFit:
    """Fit l_b to sign(f23) and (l_a, c_a) to sign(f12) along the policy's own stroke, and score f13 too.

    The samples are the Euler steps of the whole periods after the transient (as in
    every stroke metric), so each shape counts by the time the swimmer spends there:
    only visited shapes shape the stroke, and a network's output elsewhere, never
    trained, must not pull the fit. l_b is the exact best threshold of l12; for each
    slope c_a of the grid the exact best l_a is a threshold of l23 - c_a l12, and the
    best slope wins. The fitted policy then swims from the same initial shape. The fit
    drives f13 as f12; agreement_f13 says how well that describes an N policy's second
    flagellum (for S it is agreement_f12). A policy without a stroke has nothing to fit: `metrics.NoStroke`.
    """
    traj = simulate(policy, params, steps, pos0, jitter, seed)
    crossings = stroke_crossings(traj, transient)
    t = traj.time[:-1]
    inside = (t >= crossings[0]) & (t < crossings[-1])
    l12, l23 = traj.arm_lengths[:-1][inside][:, [0, 2]].T
    f12, f13, f23 = traj.active[inside].T
    l_b, agreement_f23 = best_thresholds(l12, f23 > 0)
    c_a = np.asarray(c_a, dtype=float)
    l_a, agreement = best_thresholds(l23 - c_a[:, None] * l12, f12 < 0)
    # Neighbouring slopes tie when the stroke crosses the boundary in few places: take the middle one.
    tied = np.flatnonzero(agreement == agreement.max())
    best = tied[len(tied) // 2]
    fit = sign_policy(float(l_a[best]), float(l_b), float(c_a[best]))
    agreement_f13 = np.mean((l23 - c_a[best] * l12 > l_a[best]) == (f13 < 0))
    return AnalyticFit(
        l_a=float(l_a[best]), l_b=float(l_b), c_a=float(c_a[best]), agreement_f12=float(agreement[best]),
        agreement_f13=float(agreement_f13), agreement_f23=float(agreement_f23),
        speed=speed(traj, transient), fitted_speed=_stroke_speed(fit, params, steps, traj.positions[0], transient),
    )


@dataclass(frozen=True)
class OptimisedAnalytic(AnalyticPolicy):
    """The analytic policy with parameters optimised for a training fitness (default the paper's speed)."""

    fitness: float
    start_fitness: float
    speed: float  # stroke-averaged speed of the optimum (ANALYSIS_STEPS from the same initial shape; NaN: no stroke)
    start_speed: float  # the same of the start
    evaluations: int


def optimise_analytic(
    params: Params, start: tuple[float, float, float] = (-5.0, 8.0, 1.5), evaluations: int = 480,
    popsize: int = 16, sigma: float = 1.0, scales: tuple[float, float, float] = (1.0, 1.0, 0.1),
    steps: int = TRAINING_STEPS, pos0: np.ndarray | None = None, seed: int = 0, threads: int | None = None,
    reward: str = "speed", reward_args: dict[str, float] | None = None,
) -> OptimisedAnalytic:
    """Maximise the training fitness (a reward, default the paper's speed) of sign_policy(l_a, l_b, c_a) with CMA-ES.

    Every candidate swims `steps` Euler steps from the same initial shape (default the
    paper's, without jitter), a whole CMA population in one parallel call. Step sizes
    are sigma * scales: a slope change of 0.1 moves the l12-l23 boundary by ~1 R_f at
    l12 ~ 10, as much as a threshold change of 1. CMA draws from numpy's generator
    seeded with `seed`, so the result is reproducible. The start is evaluated too and
    the best parameters ever evaluated are returned, so the result is never worse.
    """
    pos0 = params.initial_positions() if pos0 is None else np.asarray(pos0, dtype=float)
    rng = np.random.default_rng(seed)

    def fitness(x: np.ndarray) -> np.ndarray:
        policies = [sign_policy(*p) for p in x]
        return rewards.fitness(reward, population_integrals(policies, params, pos0, steps, threads), reward_args)

    es = cma.CMAEvolutionStrategy(list(start), sigma, {
        "popsize": popsize, "CMA_stds": list(scales), "maxfevals": evaluations, "verbose": -9,
        "seed": np.nan, "randn": lambda *shape: rng.standard_normal(shape),
    })
    best_x, best_f = np.array(start, dtype=float), float(fitness(np.array([start]))[0])
    start_fitness = best_f  # the start is no CMA candidate: evaluated here so that the result never falls below it
    while not es.stop():
        x = np.array(es.ask())
        f = fitness(x)
        es.tell(list(x), list(-f))
        if f.max() > best_f:
            best_x, best_f = x[f.argmax()], float(f.max())

    def stroke_speed(x: tuple[float, float, float]) -> float:
        return _stroke_speed(sign_policy(*x), params, ANALYSIS_STEPS, pos0, TRANSIENT)

    best = tuple(map(float, best_x))
    return OptimisedAnalytic(
        *best, fitness=best_f, start_fitness=start_fitness,
        speed=stroke_speed(best), start_speed=stroke_speed(start), evaluations=es.countevals + 1,
    )
