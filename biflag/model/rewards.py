"""Rewards: the training fitness of a swimmer, from what the kernel integrates over the window.

The population kernel (`model.population_integrals`) returns per swimmer the
`Integrals` of one training window of T_T = steps * dt: the body's displacement, the
work done on the fluid and the time integral of the force dipole, each also weighted
by the window's `taper` (the strokes' means, without the start's transient and the
cut last stroke). A reward is one function of them, registered under a name that
`RunSpec.reward` and `biflag train --reward NAME` use:

    @reward("my-reward")
    def my_reward(w: Integrals, some_parameter: float) -> np.ndarray:
        \"\"\"What it rewards, and why.\"\"\"
        return w.speed - some_parameter * w.mean_power

Keyword parameters (floats) come from `RunSpec.reward_args` (`--reward-arg
some_parameter=0.5`); they are checked when the run is specified.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from biflag.model.params import Bound, Params
from biflag.model.trajectory import Trajectory


@dataclass(frozen=True)
class Integrals:
    """Per-swimmer integrals over one window of `steps` Euler steps (arrays of shape (swimmers,))."""

    params: Params
    steps: int
    displacement: np.ndarray  # x1(T_T) - x1(0)
    lateral: np.ndarray  # y1(T_T) - y1(0): the body's displacement across the x axis
    work: np.ndarray  # integral of the power (`step_power`, v = M F) dt, the energy dissipated in the fluid
    dipole: np.ndarray  # integral of p(t) dt, p the force dipole (`step_dipole`; positive: pusher)
    tapered_work: np.ndarray  # integral of taper(t) sum_i F_i . v_i dt (`taper`: the window's ends weigh little)
    tapered_dipole: np.ndarray  # integral of taper(t) p(t) dt
    tapered_displacement: np.ndarray  # sum over the steps of taper(t) (x1(t + dt) - x1(t))
    overlap_steps: np.ndarray | None = None  # under thermal noise: the steps that began with two beads overlapping
    deepest_overlap: np.ndarray | None = None  # under thermal noise: the deepest overlap R_i + R_j - r_ij met (in R_f)
    light: np.ndarray | None = None  # (swimmers, 2): the unit vector d toward the light, of a task with a light

    @property
    def duration(self) -> float:
        """T_T = steps * dt."""
        return self.steps * self.params.dt

    @property
    def speed(self) -> np.ndarray:
        """(x1(T_T) - x1(0)) / T_T, the paper's training fitness."""
        return self.displacement / self.duration

    @property
    def speed_toward(self) -> np.ndarray:
        """The body's displacement (x1, y1)(T_T) - (x1, y1)(0) along d, over T_T."""
        if self.light is None:
            raise ValueError("the speed toward the light needs its direction: population_integrals(..., light=d)")
        return (self.displacement * self.light[:, 0] + self.lateral * self.light[:, 1]) / self.duration

    @property
    def mean_power(self) -> np.ndarray:
        return self.work / self.duration

    @property
    def mean_dipole(self) -> np.ndarray:
        return self.dipole / self.duration

    @property
    def tapered_speed(self) -> np.ndarray:
        """The taper-weighted mean speed along x: the strokes' speed, without the start's transient."""
        return self.tapered_displacement / self.duration

    @property
    def tapered_mean_power(self) -> np.ndarray:
        """The taper-weighted mean power: the strokes'."""
        return self.tapered_work / self.duration

    @property
    def tapered_mean_dipole(self) -> np.ndarray:
        """The taper-weighted mean of p: the strokes' mean dipole, nearly blind to where the window cuts them."""
        return self.tapered_dipole / self.duration

    @classmethod
    def of_trajectory(cls, traj: Trajectory, steps: int, light: np.ndarray | None = None) -> Integrals:
        """The same integrals from a recorded trajectory's first `steps` steps (one swimmer; light: its d, (2,))."""
        r = traj.positions
        F, v, start = (by_coordinate(a[:steps]) for a in (traj.forces, traj.velocities, r))
        power, dipole = step_power(F, v), step_dipole(F, start)
        dt, w = traj.params.dt, taper(steps)
        return cls(
            traj.params, steps, displacement=np.array([r[steps, 0, 0] - r[0, 0, 0]]),
            lateral=np.array([r[steps, 0, 1] - r[0, 0, 1]]), work=np.array([power.sum() * dt]),
            dipole=np.array([dipole.sum() * dt]), tapered_work=np.array([(w * power).sum() * dt]),
            tapered_dipole=np.array([(w * dipole).sum() * dt]),
            tapered_displacement=np.array([(w * np.diff(r[: steps + 1, 0, 0])).sum()]),
            light=None if light is None else np.array([light], dtype=float),
        )


def by_coordinate(a: np.ndarray) -> np.ndarray:
    """Per-step bead vectors (n, 3, 2) as the six rows (6, n) x1, y1, x2, y2, x3, y3 of `step_power`."""
    return a.reshape(len(a), 6).T


def step_power(F: Sequence, v: Sequence) -> Any:
    """sum_i F_i . v_i, the rate of work on the fluid, of bead forces F and velocities v (x1, y1, ..., y3 order).

    Floats (a lane of the kernel, `model._euler_lane`: the same operations in the same order) or rows of
    arrays (`by_coordinate`), so that a recorded trajectory's power is the kernel's, step by step.
    """
    return F[0] * v[0] + F[1] * v[1] + F[2] * v[2] + F[3] * v[3] + F[4] * v[4] + F[5] * v[5]


def step_dipole(F: Sequence, r: Sequence) -> Any:
    """The force dipole p = F_1 . (r_1 - (r_2 + r_3)/2) of bead forces F at positions r (x1, y1, ..., y3 order).

    Positive: a pusher. Floats or rows of arrays, as `step_power` (and the kernel likewise).
    """
    return F[0] * (r[0] - (r[2] + r[4]) / 2) + F[1] * (r[1] - (r[3] + r[5]) / 2)


@functools.cache
def taper(steps: int) -> np.ndarray:
    """Hann weights 2 sin^2(pi (n + 1/2) / steps) of the window's steps n (read-only, cached).

    Their mean is 1 for steps >= 2 (a single step gets 2).

    A plain mean over the window holds the start's transient and depends on where the
    window cuts the last stroke. Rewards built on plain means were won that way: p
    swings by tens of units within a stroke, and with 7 strokes in the window at R_b = 8
    the cut moves its mean by about +-3, so the speed-dipole runs met their bound with
    strokes whose own p_bar stayed positive; and the transient moves the body at little
    cost, so the efficiency runs' window efficiency (0.31 % at R_b = 4) was half again
    their strokes' (0.20 %). The Hann taper vanishes at both ends, so the transient and
    the cut stroke weigh next to nothing, and the leakage of a periodic signal into the
    mean falls off as the cube of the number of strokes in the window (about 1e-3 of
    its swing for 7).
    """
    weights = 2.0 * np.sin(np.pi * (np.arange(steps) + 0.5) / steps) ** 2
    weights.flags.writeable = False
    return weights


Reward = Callable[..., np.ndarray]

#: Every reward by name; `reward` adds to it.
REWARDS: dict[str, Reward] = {}


def reward(name: str) -> Callable[[Reward], Reward]:
    """Register a reward function under `name`."""
    def register(fn: Reward) -> Reward:
        REWARDS[name] = fn
        return fn
    return register


@reward("speed")
def speed(w: Integrals) -> np.ndarray:
    """The paper's fitness: the body's mean speed along x over the window."""
    return w.speed


@reward("toward")
def toward(w: Integrals) -> np.ndarray:
    """The body's displacement along d, the unit vector toward the light, over the window, divided by T_T."""
    return w.speed_toward


@reward("efficiency")
def efficiency(w: Integrals, min_speed: float = 0.003, penalty: float = 100.0) -> np.ndarray:
    """Lighthill efficiency 6 pi eta v |v| sum_i R_i / P, minus penalty * (min_speed - v) below min_speed.

    v = x1 displacement / T_T and P the mean power, as in `metrics.efficiency`; v |v|
    instead of v^2, so that swimming backwards is never efficient. Efficiency alone is
    won by not swimming: tiny constant forces drift the swimmer through one slow shape
    change (a one-shot, non-reciprocal motion: about 1 R_f in the whole window, v ~
    0.001) with an "efficiency" of ~5 %, which NEAT found at once. A stroke's efficiency
    does not depend on its rate (v ~ 1/T, P ~ 1/T^2), so a floor on the speed does not
    bias the geometry of the optimal stroke; min_speed = 0.003, a quarter of the paper's
    speeds and 3 times the one-shot drift, rules the drift out, and penalty = 100 makes
    it score below zero. A swimmer that spends no power does not move: 0, not 0/0.
    """
    return _lighthill(w.params, w.speed, w.mean_power) - _below_floor(w.speed, min_speed, penalty)


@reward("stroke-efficiency")
def stroke_efficiency(w: Integrals, min_speed: float = 0.003, penalty: float = 100.0) -> np.ndarray:
    """As efficiency, from the strokes' speed and power (`Integrals.tapered_speed`, `tapered_mean_power`), for
    swimmers whose plain and tapered speeds both reach min_speed; below it, -penalty * (min_speed - v) of the lesser.

    The window's plain means hold the start's transient, which moves the body at little
    cost; efficiency runs won by it with slow strokes (`taper`). The tapered means do
    not, but they weigh the window's middle twice: with the floor on the tapered speed
    alone, NEAT timed the one-shot drift (see `efficiency`) into the middle of the window
    and won with an "efficiency" of 8 % at a tapered speed of 0.0029 (plain 0.0018). A
    stroke must reach the floor on both. Below the floor a swimmer is ranked by its speed
    alone, with no credit for its efficiency: a one-shot deformation has no recovery
    stroke to pay for, and at R_b = 3 one spanning the whole window (1.3 R_f, plain speed
    0.0014) reached 20 %, more than the 0.16 its deficit cost under efficiency's rule;
    it won 7 of the first 10 runs there. A one-shot reaching the floor would have to move
    the body 2.9 R_f in the window, twice what the arms' whole range gave it.
    """
    v = w.tapered_speed
    slowest = np.minimum(v, w.speed)
    return np.where(slowest >= min_speed, _lighthill(w.params, v, w.tapered_mean_power),
                    -_below_floor(slowest, min_speed, penalty))


def _lighthill(p: Params, v: np.ndarray, power: np.ndarray) -> np.ndarray:
    """6 pi eta v |v| sum_i R_i / power (0 where no power is spent)."""
    spent = power > 0
    lighthill = 6 * math.pi * p.eta * v * np.abs(v) * float(p.radii.sum())
    return np.where(spent, lighthill / np.where(spent, power, 1.0), 0.0)


def _below_floor(v: np.ndarray, min_speed: float, penalty: float) -> np.ndarray:
    """penalty * (min_speed - v) where v is below min_speed, else 0."""
    return penalty * np.maximum(min_speed - v, 0.0)


@reward("speed-dipole")
def speed_dipole(w: Integrals, dipole_max: float, penalty: float = 0.01) -> np.ndarray:
    """The speed, minus penalty * (p_bar - dipole_max) where the mean force dipole p_bar exceeds dipole_max.

    A hard constraint (any p_bar > dipole_max rejected) would rank every stroke of a
    population of pushers equally, leaving NEAT nothing to climb; a penalty linear in
    the excess ranks a less pushing stroke higher, so the population can find its way
    to p_bar <= dipole_max, where the reward is the plain speed. The default 0.01
    (speed per unit of dipole) makes one unit of excess cost about two thirds of the
    best trained speed (~0.015): leaving the constraint never pays.
    """
    return w.speed - penalty * np.maximum(w.mean_dipole - dipole_max, 0.0)


@reward("speed-stroke-dipole")
def speed_stroke_dipole(w: Integrals, dipole_max: float, penalty: float = 0.01) -> np.ndarray:
    """As speed-dipole, with the bound on the strokes' dipole (`Integrals.tapered_mean_dipole`) instead.

    speed-dipole's plain window mean can be met by where the window cuts the strokes
    rather than by the strokes themselves (`taper`); this one cannot.
    """
    return w.speed - penalty * np.maximum(w.tapered_mean_dipole - dipole_max, 0.0)


#: The largest magnitude of any reward parameter. They are speeds (below v0 = 0.53), mean force dipoles (|p| <
#: 2 f_max l_bf_max, about 10^3 at the largest R_b) and penalties that weigh those against a speed (0.01 to 100);
#: 10^6 is far beyond every one of them, and it keeps every fitness and its square (a generation's std) in the
#: float range: at --dipole-max=-1e300 the fitness was 1e298 and its square overflowed at generation 0.
MAX_REWARD_ARGUMENT = 1e6

#: The values each reward parameter may take, by name (any other: ARGUMENT's), checked when the run is specified.
ARGUMENT = Bound(-MAX_REWARD_ARGUMENT, MAX_REWARD_ARGUMENT, closed=True, why="far beyond any speed, dipole or penalty")
ARGUMENTS = {
    "min_speed": Bound(0.0, Params().v0, closed=True, why="a speed: no swimmer is faster than v0 = f_max mu_f"),
    "penalty": Bound(0.0, MAX_REWARD_ARGUMENT, closed=True, why="a negative penalty rewards what it penalises"),
}


def reward_defaults(name: str) -> dict[str, float]:
    """The parameters of reward `name` that have defaults, with them."""
    return {p.name: p.default for p in list(inspect.signature(REWARDS[name]).parameters.values())[1:]
            if p.default is not inspect.Parameter.empty}


def reward_arguments(name: str, args: dict[str, float]) -> dict[str, float]:
    """The reward's parameters: `args` completed with the defaults (ValueError on a bad name or argument)."""
    check_reward(name, args)
    return {**reward_defaults(name), **{k: float(v) for k, v in args.items()}}


def check_reward(name: str, args: dict[str, float]) -> None:
    """Raise ValueError unless `name` is a reward and `args` are its parameters, the required ones included, each
    finite and within its bound (`ARGUMENTS`)."""
    if name not in REWARDS:
        raise ValueError(f"unknown reward {name!r}: choose from {', '.join(sorted(REWARDS))}")
    params = list(inspect.signature(REWARDS[name]).parameters.values())[1:]
    names = {p.name for p in params}
    required = {p.name for p in params if p.default is inspect.Parameter.empty}
    if set(args) - names:
        raise ValueError(f"reward {name!r} takes {sorted(names) or 'no parameters'}, got {sorted(args)}")
    if required - set(args):
        raise ValueError(f"reward {name!r} needs {', '.join(sorted(required - set(args)))}")
    for key, value in args.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"reward parameter {key} must be a finite number, got {value!r}")
        if not ARGUMENTS.get(key, ARGUMENT).admits(value):
            raise ValueError(f"reward parameter {key} must {ARGUMENTS.get(key, ARGUMENT)}, got {value!r}")


def fitness(name: str, integrals: Integrals, args: dict[str, float] | None = None) -> np.ndarray:
    """The reward `name` (with its parameters `args`) of every swimmer."""
    args = args or {}
    check_reward(name, args)
    return np.asarray(REWARDS[name](integrals, **args), dtype=float)
