"""Metrics of a simulated stroke (paper Sec. 4.1, 4.3, 4.5), in simulation units.

Every stroke average is taken over the same window: the whole periods between the
first and the last upward crossing of the mean body-flagellum arm length
(l12 + l13)/2 through its mean value, after an initial transient is discarded.
A window is a stroke only if that arm length swings by at least `MIN_SWING` in every
period (under thermal noise, also by `NOISE_SWINGS` times the noise's own displacement over
the period) and goes on swinging to the trajectory's end; otherwise every stroke average
raises `NoStroke`. Position signals (x1) are interpolated linearly between time steps;
per-step signals (velocities, forces and what is built from them) are constant over
each Euler step, so their window average is the exact integral of that step function.
"""

from __future__ import annotations

import math

import numpy as np

from biflag.model import rewards
from biflag.model.params import TRAINING_STEPS, TRANSIENT, Params
from biflag.model.trajectory import Trajectory

#: The least peak-to-peak swing of (l12 + l13)/2 in every period of a stroke, in units of R_f. A swimmer at rest
#: flickers by a few rounding units (at most 1e-14 R_f in every stopped swimmer met): its crossings of the mean are
#: rounding, and so are its speed and power, so its "efficiency" is any number. The smallest swing of a stroke met
#: is 0.04 R_f (a sign policy chattering on its switching line, a period of a few steps), of a learned one 0.47 R_f
#: (every shipped genome at every R_b 3..8). The floor lies far below both, where the metrics still mean something:
#: a swing a moves the body by about a^2/l per period (l ~ 10 R_f), at a = 1e-3 R_f seven decades above the
#: rounding of the positions (~1e-15 l). Swimmers spiralling into rest (genomes at other R_b) cross it on the way.
MIN_SWING = 1e-3

#: Under thermal noise, the least swing of a period, in units of the noise's own displacement of (l12 + l13)/2
#: over it (`_jitter`). Why: a swimmer at rest under noise can at most diffuse. With bead i diffusing with kT mu_i,
#: s = (l12 + l13)/2 moves by (dr2 . e12 + dr3 . e13)/2 - dr1 . (e12 + e13)/2, so it diffuses with D_s <= kT mu_f
#: (1/2 + R_f/R_b) (the beads' hydrodynamic coupling lowers it: measured, 0.57 to 0.87 of this at R_b 3 to 8), and
#: a restoring force holds it closer still. Over a period of n steps the noise moves s by sigma_n = sqrt(2 D_s n dt),
#: and a free diffusion's range over the period is 1.6 sigma_n on average, above 2 sigma_n in 17 % of periods.
#: A stroke is driven instead: across its swing A at a speed u ~ v0/2, so A / sigma_n = sqrt(A u / (4 D_s)), which
#: grows as kT^-1/2. Measured at kT = 4.1e-4 and 0.01: issue 34's sign policy at rest (its beads in a line, the arm
#: forces balanced from l12 = l13 = l_min up to l23 = l_max, a flat direction it diffuses along; 8 seeds each) at
#: most 0.96; the shipped best runs, the noise-trained runs and the analytic sign policy at R_b 5 and 8 at least 3.3
#: (a noise-trained R_b 5 N at 0.01, a stroke of 2 R_f). The floor lies between them; near kT = 0.03 the smallest of
#: those strokes would reach it, where its stroke is as much noise as stroke.
NOISE_SWINGS = 2.0

#: Under thermal noise, a crossing of the mean counts once the signal, from below mean - BAND std, reaches mean +
#: BAND std (std: the signal's own, after the transient): noise flickering about the mean as a stroke passes it
#: is one crossing, not periods of a few steps that would each swing by less than the floor. The band is well
#: inside a stroke's swing (+-0.29 of it for a triangle wave, +-0.35 for a sine); a flicker back across it,
#: against a stroke moving at u, has the chance exp(-2 u BAND std / D_s), below 1e-7 for every learned stroke at
#: kT = 0.01.
BAND = 0.5


def _jitter(p: Params) -> float:
    """The thermal noise's displacement of (l12 + l13)/2 in one step, sqrt(2 D_s dt), with D_s = kT mu_f (1/2 +
    R_f/R_b) the most it diffuses (see NOISE_SWINGS); 0 without noise."""
    return math.sqrt(2 * p.thermal_energy * p.mu_f * (0.5 + p.R_f / p.R_b) * p.dt)


class NoStroke(ValueError):
    """A trajectory without a stroke to measure: too few periods, or arms that stop or barely swing."""


def _crossings(signal: np.ndarray, level: float, band: float) -> np.ndarray:
    """Samples i where the signal crosses level upwards between i and i + 1; with band > 0, only the last of them
    before the signal, having been below level - band, reaches level + band (a Schmitt trigger)."""
    up = np.flatnonzero((signal[:-1] < level) & (signal[1:] >= level))
    if band == 0:
        return up
    side = np.where(signal < level - band, -1, np.where(signal >= level + band, 1, 0))
    sides = np.flatnonzero(side)
    high = sides[1:][(side[sides[1:]] == 1) & (side[sides[:-1]] == -1)]  # first samples above, after one below
    return up[np.searchsorted(up, high) - 1]


def _no_stroke(signal: np.ndarray, i: np.ndarray, transient: int, floor: float, noise: float) -> str | None:
    """Why the window whose periods start after the samples i of the post-transient signal is no stroke (or None).

    A stroke swings by at least `floor` in every whole period (samples i[k] + 1 .. i[k + 1]), and under thermal
    noise (`noise`: its displacement in one step, 0 without) by NOISE_SWINGS times the noise's displacement over
    the period, too; and it does not stop: the stretch at the end over which the signal swings by less than the
    longest period's floor (a few samples at an extremum of a stroke) is shorter than that period. A swimmer that
    stops is reported with the step from which it swings by less, and its swing over the last period's length.
    """
    longest = int(np.diff(i).max()) if len(i) >= 3 else len(signal) - 1
    least = max(floor, NOISE_SWINGS * noise * math.sqrt(longest))
    rest = np.maximum.accumulate(signal[::-1])[::-1] - np.minimum.accumulate(signal[::-1])[::-1]
    still = int(np.argmax(rest < least))  # rest is 0 at the last sample: the stretch at the end that barely moves
    if len(signal) - still > longest:
        amplitude, step = rest[-longest - 1], transient + still
        jitter = (f", thermal jitter: less than {NOISE_SWINGS:g} times the noise's displacement over a period, "
                  f"{least:.2g} R_f") if noise else ""
        return f"the swimmer stops (arm amplitude {amplitude:.2g} R_f after step {step}{jitter}): no stroke"
    if len(i) < 3:
        return (f"found {max(len(i) - 1, 0)} whole stroke periods after a transient of {transient} steps, "
                "need at least 2: the stroke is not periodic or the trajectory is too short")
    swings = (np.maximum.reduceat(signal, i + 1) - np.minimum.reduceat(signal, i + 1))[:-1]
    jitters = NOISE_SWINGS * noise * np.sqrt(np.diff(i))
    needed = np.maximum(floor, jitters)
    if (swings < needed).any():
        k = int(np.argmin(swings / needed))
        below = (f"{NOISE_SWINGS:g} times the thermal noise's displacement over it, {jitters[k]:.2g} R_f"
                 if jitters[k] > floor else f"a stroke's {floor:g} R_f")
        return (f"the arms swing by {swings[k]:.2g} R_f in the period after step {transient + i[k] + 1}, less than "
                f"{below}: no regular stroke")
    return None


def stroke_crossings(traj: Trajectory, transient: int) -> np.ndarray:
    """Times where (l12 + l13)/2 crosses its post-transient mean upwards: the window's period ends.

    Crossing times are interpolated linearly between time steps; under thermal noise a crossing counts once the
    signal has gone on to the band's top (`BAND`). Raises NoStroke unless at least two whole periods (three
    crossings) follow the transient, each swinging by at least MIN_SWING R_f and, under noise, NOISE_SWINGS times
    the noise's displacement over it, and the arms go on swinging to the end (`_no_stroke`).
    """
    if not 0 <= transient < traj.steps:
        raise ValueError(f"transient must be in [0, {traj.steps}) steps, got {transient}")
    arms = traj.arm_lengths[transient:]
    signal = (arms[:, 0] + arms[:, 1]) / 2
    t = traj.time[transient:]
    level = signal.mean()
    p = traj.params
    i = _crossings(signal, level, BAND * float(signal.std()) if p.kT else 0.0)
    why = _no_stroke(signal, i, transient, MIN_SWING * p.R_f, _jitter(p))
    if why:
        raise NoStroke(why)
    return t[i] + (t[i + 1] - t[i]) * (level - signal[i]) / (signal[i + 1] - signal[i])


def window_weights(traj: Trajectory, start: float, stop: float) -> tuple[np.ndarray, np.ndarray]:
    """Steps overlapping [start, stop) and their weights (overlap / (stop - start), summing to 1).

    Per-step quantities are constant over each Euler step [t_n, t_n + dt), so the
    weighted sum is the exact time average of that step function over the window.
    """
    t = traj.time
    overlap = np.minimum(t[1:], stop) - np.maximum(t[:-1], start)
    steps = np.flatnonzero(overlap > 0)
    return steps, overlap[steps] / (stop - start)


def _window_mean(traj: Trajectory, series: np.ndarray, crossings: np.ndarray) -> float:
    """Mean over the window of a per-step series (constant over each Euler step)."""
    steps, weights = window_weights(traj, crossings[0], crossings[-1])
    return float(weights @ series[steps])


def forward_backward(x: np.ndarray) -> tuple[float, float]:
    """Total forward and backward motion along a sampled coordinate x.

    The sum of the positive increments of x and the sum of the magnitudes of its
    negative ones: their difference is x[-1] - x[0], and for an x that rises once and
    falls once they are the forward and the backward excursion.
    """
    dx = np.diff(x)
    return float(dx[dx > 0].sum()), float(-dx[dx < 0].sum())


def stroke_period(traj: Trajectory, transient: int = TRANSIENT) -> float:
    """Stroke period T: the mean spacing of the window's crossings."""
    c = stroke_crossings(traj, transient)
    return float((c[-1] - c[0]) / (len(c) - 1))


def speed(traj: Trajectory, transient: int = TRANSIENT) -> float:
    """Stroke-averaged speed v = (x1(t_a + nT) - x1(t_a)) / nT over the window's n periods."""
    c = stroke_crossings(traj, transient)
    start, stop = np.interp(c[[0, -1]], traj.time, traj.positions[:, 0, 0])
    return float((stop - start) / (c[-1] - c[0]))


def fitness(traj: Trajectory, steps: int = TRAINING_STEPS, reward: str = "speed", **args: float) -> float:
    """Training fitness (a reward, default the paper's speed) over the first `steps` steps (all, if fewer)."""
    integrals = rewards.Integrals.of_trajectory(traj, min(steps, traj.steps))
    return float(rewards.fitness(reward, integrals, args)[0])


def power(traj: Trajectory, transient: int = TRANSIENT) -> float:
    """Stroke-averaged power P: the window mean of sum_i F_i . v_i (`rewards.step_power`)."""
    series = rewards.step_power(rewards.by_coordinate(traj.forces), rewards.by_coordinate(traj.velocities))
    return _window_mean(traj, series, stroke_crossings(traj, transient))


def power_ratio(traj: Trajectory, transient: int = TRANSIENT) -> float:
    """P / P0, P0 the power of three non-interacting beads each dragged with f_max."""
    return power(traj, transient) / traj.params.P0


def efficiency(traj: Trajectory, transient: int = TRANSIENT) -> float:
    """Hydrodynamic efficiency 6 pi eta v^2 sum_i R_i / P."""
    p = traj.params
    return 6 * math.pi * p.eta * speed(traj, transient) ** 2 * float(p.radii.sum()) / power(traj, transient)


def force_dipole(traj: Trajectory) -> np.ndarray:
    """Force dipole p(t) = F_1 . (r_1 - (r_2 + r_3)/2) at every step (`rewards.step_dipole`): (steps,), > 0 pusher."""
    return rewards.step_dipole(rewards.by_coordinate(traj.forces), rewards.by_coordinate(traj.positions[:-1]))


def dipole_mean(traj: Trajectory, transient: int = TRANSIENT) -> float:
    """Stroke average of the force dipole p(t) (positive: pusher, negative: puller)."""
    return _window_mean(traj, force_dipole(traj), stroke_crossings(traj, transient))


def stroke_distances(traj: Trajectory, transient: int = TRANSIENT) -> tuple[float, float]:
    """(d_power, d_recov): the body's forward and backward motion per period.

    d_power is the sum of the positive increments of x1(t) over the window, d_recov the
    sum of the magnitudes of its negative increments (see `forward_backward`), each
    divided by the number of periods: d_power - d_recov = v T exactly, and for a
    one-step-back-two-steps-forward x1(t) they are the forward and backward excursions.
    """
    c = stroke_crossings(traj, transient)
    t = traj.time
    inside = (t > c[0]) & (t < c[-1])
    x1 = np.interp(np.concatenate([c[:1], t[inside], c[-1:]]), t, traj.positions[:, 0, 0])
    forward, backward = forward_backward(x1)
    return forward / (len(c) - 1), backward / (len(c) - 1)


def stroke_metrics(traj: Trajectory, transient: int = TRANSIENT) -> dict[str, float]:
    """All metrics of a stroke as plain floats (simulation units); `periods` is the window's period count."""
    period = stroke_period(traj, transient)
    d_power, d_recov = stroke_distances(traj, transient)
    return {
        "rb": float(traj.params.R_b),
        "steps": traj.steps,
        "dt": float(traj.params.dt),
        "periods": len(stroke_crossings(traj, transient)) - 1,
        "period": period,
        "frequency": 1 / period,
        "speed": speed(traj, transient),
        "fitness": fitness(traj),
        "power": power(traj, transient),
        "power_ratio": power_ratio(traj, transient),
        "efficiency": efficiency(traj, transient),
        "dipole_mean": dipole_mean(traj, transient),
        "d_power": d_power,
        "d_recov": d_recov,
    }
