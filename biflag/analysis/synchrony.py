"""The two flagella's synchrony, measured from their own arms: phases that need no frame.

Each flagellum's phase is taken from its own arm length, l12(t) or l13(t), by a standard
protophase-to-phase method: the signal is de-meaned (a running mean over one stroke
removed), low-passed (a zero-phase Butterworth filter at LOW_PASS times the stroke
frequency, which keeps the stroke's fundamental and removes the within-stroke jitter of
the thermal kicks, so that a finer time step does not add slips), and its phase is the
angle of the analytic signal (the signal against its Hilbert transform), unwrapped.
Distances do not change under a reflection of the plane, so these phases are the same for
a trajectory and its mirror image: a mirror flip of the bead triangle, which turns the
loop phase of a body frame backwards, is no slip here. Flips are counted on their own
(`mirror_flips`), slips in both directions (`slips`), and the phase difference's
diffusion coefficient from every time origin (`diffusion`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, hilbert, sosfiltfilt

from biflag.model.trajectory import Trajectory

#: Cut-off of the low-pass, in units of the stroke frequency: the fundamental and a slip's faster beating (a turn
#: gained over a few strokes) pass; the second harmonic and the within-stroke jitter are damped.
LOW_PASS = 2.0

#: A slip: the stroke-averaged phase difference has moved this many turns from the level it held (below 1, so
#: that a slip's jitter cannot hide it; above 1/2, so that a wander of half a turn and back is none).
SLIP_TURNS = 0.75

#: Lags of the diffusion fit, in strokes: past the stroke's own correlations, within the record.
DIFFUSION_LAGS = (2, 12)


def protophase(signal: np.ndarray, period_samples: float) -> np.ndarray:
    """The unwrapped phase (radians) of an oscillating signal sampled `period_samples` times per stroke.

    De-meaned over a running stroke, low-passed at LOW_PASS stroke frequencies (zero phase: both arms are
    delayed alike, by nothing), then the angle of its analytic signal. One stroke at each end, where the
    filter and the transform see the record's edge, is dropped.
    """
    x = np.asarray(signal, dtype=float)
    window = max(int(round(period_samples)), 1)
    if len(x) < 4 * window:
        raise ValueError(f"a phase needs at least 4 strokes of record ({4 * window} samples), got {len(x)}")
    x = x - _running_mean(x, window)
    sos = butter(4, min(2 * LOW_PASS / period_samples, 0.99), output="sos")
    phase = np.unwrap(np.angle(hilbert(sosfiltfilt(sos, x))))
    return phase[window:len(phase) - window]


def arm_phases(traj: Trajectory, period_steps: int, transient: int) -> tuple[np.ndarray, np.ndarray]:
    """The phases of flagellum 2 (from l12) and flagellum 3 (from l13), after the transient."""
    arms = traj.arm_lengths[transient:]
    return protophase(arms[:, 0], period_steps), protophase(arms[:, 1], period_steps)


def _running_mean(x: np.ndarray, window: int) -> np.ndarray:
    """Centred running mean over `window` samples (shorter at the ends)."""
    c = np.concatenate([[0.0], np.cumsum(x)])
    lo = np.clip(np.arange(len(x)) - window // 2, 0, len(x))
    hi = np.clip(lo + window, 0, len(x))
    return (c[hi] - c[lo]) / (hi - lo)


def _sustained(levels: np.ndarray, length: int) -> np.ndarray:
    """The values of a piecewise-constant sequence's runs of at least `length` samples, in order; the shorter runs
    (jitter about a change) are left out, and neighbouring runs of one value merged."""
    edges = np.flatnonzero(np.diff(levels)) + 1
    starts, ends = np.concatenate([[0], edges]), np.concatenate([edges, [len(levels)]])
    kept = levels[starts[ends - starts >= length]]
    return kept[np.concatenate([[True], np.diff(kept) != 0])] if len(kept) else kept


def slips(difference: np.ndarray, period_samples: float) -> tuple[int, int]:
    """(total, net) phase slips in a phase difference (radians).

    The difference, averaged over a running stroke, holds a level (in turns) until it has moved SLIP_TURNS from
    it, when the level moves a whole turn that way. A slip is a change of level that then holds for at least a
    stroke: total counts them, net adds them with their signs (+1: flagellum 2 gains a turn).
    """
    window = max(int(round(period_samples)), 1)
    turns = _running_mean(np.asarray(difference, dtype=float) / (2 * np.pi), window)
    level, levels = round(turns[0]), np.empty(len(turns), dtype=np.int64)
    for i, t in enumerate(turns):
        while abs(t - level) >= SLIP_TURNS:
            level += 1 if t > level else -1
        levels[i] = level
    steps = np.diff(_sustained(levels, window))
    return int(np.abs(steps).sum()), int(steps.sum())


def signed_area(positions: np.ndarray) -> np.ndarray:
    """The signed area of the bead triangle (body, flagellum 2, flagellum 3) at each sample (counterclockwise > 0)."""
    a, b = positions[:, 1] - positions[:, 0], positions[:, 2] - positions[:, 0]
    return (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]) / 2


def mirror_flips(positions: np.ndarray, period_samples: float) -> int:
    """How often the bead triangle turns into its mirror image: sign changes of its signed area between runs of
    one sign that hold for at least a stroke (a brief crossing and back is no flip)."""
    return int(np.abs(np.diff(_sustained(np.sign(signed_area(positions)).astype(np.int64),
                                         max(int(round(period_samples)), 1)))).sum() // 2)


def record_diffusion(difference: np.ndarray, dt: float, period_samples: float) -> float:
    """One record's diffusion coefficient D_r of its phase difference (rad^2 per unit time).

    The mean squared increment of the difference over every time origin, at lags of DIFFUSION_LAGS strokes;
    D_r is half the slope of a least-squares line through it against the lag (its intercept takes the locked
    jitter).
    """
    low, high = (max(int(round(k * period_samples)), 1) for k in DIFFUSION_LAGS)
    lags = np.unique(np.linspace(low, high, 11).round().astype(int))
    d = np.asarray(difference, dtype=float)
    if len(d) <= lags[-1]:
        raise ValueError(f"a record of {len(d)} samples is too short for lags up to {lags[-1]}")
    msd = [np.mean((d[lag:] - d[:-lag]) ** 2) for lag in lags]
    return float(np.polyfit(lags * dt, msd, 1)[0] / 2)


def diffusion(differences: Sequence[np.ndarray], dt: float, period_samples: float) -> tuple[float, float]:
    """The phase difference's diffusion coefficient D and its standard error: the mean of the records' D_r
    (`record_diffusion`), the error their spread over realizations."""
    values = np.array([record_diffusion(d, dt, period_samples) for d in differences])
    if len(values) < 2:
        raise ValueError("D's error needs at least 2 realizations")
    return float(values.mean()), float(values.std(ddof=1) / np.sqrt(len(values)))


@dataclass(frozen=True)
class Synchrony:
    """One noisy record's synchrony, from the arms' phases."""

    strokes: float  # strokes beaten (the mean of the two flagella's turns)
    frequency: float  # strokes per unit time
    locking: float  # |<exp(i (phi2 - phi3))>|: 1 locked, 0 free
    slips: int  # phase slips, both directions
    net_slips: int  # with their signs
    flips: int  # mirror flips of the bead triangle (not slips; they change no stroke count)
    difference: np.ndarray  # phi2 - phi3, radians, unwrapped

    @property
    def slips_per_stroke(self) -> float:
        return self.slips / self.strokes if self.strokes > 0 else float("nan")

    @property
    def flips_per_stroke(self) -> float:
        return self.flips / self.strokes if self.strokes > 0 else float("nan")


def synchrony(traj: Trajectory, period_steps: int, transient: int) -> Synchrony:
    """The synchrony of a recorded stroke after the transient; period_steps: the noise-free stroke's period."""
    phi2, phi3 = arm_phases(traj, period_steps, transient)
    strokes = float((phi2[-1] - phi2[0] + phi3[-1] - phi3[0]) / (4 * np.pi))
    difference = phi2 - phi3
    total, net = slips(difference, period_steps)
    return Synchrony(strokes=strokes, frequency=strokes / ((len(phi2) - 1) * traj.params.dt),
                     locking=float(np.abs(np.mean(np.exp(1j * difference)))), slips=total, net_slips=net,
                     flips=mirror_flips(traj.positions[transient:], period_steps), difference=difference)
