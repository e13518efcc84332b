"""Swimming gaits (paper Sec. 4.1-4.2, figs. 2, A, 3, 4): bead paths, arm and force orbits, symmetry.

A `Gait` is a simulated stroke cut to the whole periods after the transient, the
same window as every stroke metric (`metrics.stroke_crossings`): bead positions in
the lab frame and in the body frame, arm lengths l_ij(t), active forces f^a_ij(t),
the closed orbits of one period in (l12, l13, l23) and (f12, f13, f23) space, the
stroke metrics, and how far the stroke is from mirror symmetry about the swimming
axis (paper: l12 ~ l13, x2 ~ x3, y2 ~ -y3 even for N swimmers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from biflag.model.kernel import simulate
from biflag.model.metrics import stroke_crossings, stroke_metrics
from biflag.model.params import ANALYSIS_STEPS, TRANSIENT, Params, Units
from biflag.model.policies import Policy
from biflag.model.trajectory import ARMS, Trajectory


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def _asymmetry(deviation: np.ndarray, signal: np.ndarray) -> float:
    """RMS of a deviation from symmetry over the RMS oscillation of the signal it compares."""
    return _rms(deviation) / _rms(signal - signal.mean())


def _body_frame(positions: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Positions relative to the body bead, x axis along the body's net displacement over each period.

    Each period has its own axis (a time on a boundary takes the later period's), so a
    slowly turning swimmer still strokes about its x axis.
    """
    step = np.diff(positions[bounds, 0], axis=0)
    angle = np.arctan2(step[:, 1], step[:, 0])
    period = np.clip(np.searchsorted(bounds, np.arange(len(positions)), side="right") - 1, 0, len(step) - 1)
    c, s = np.cos(angle[period])[:, None], np.sin(angle[period])[:, None]
    r = positions - positions[:, :1]
    return np.stack([c * r[..., 0] + s * r[..., 1], c * r[..., 1] - s * r[..., 0]], axis=-1)


@dataclass(frozen=True)
class Gait:
    """A stroke over the whole periods after the transient, in simulation units.

    All arrays share the time axis `time`: every period boundary (upward crossing of
    the mean of (l12 + l13)/2) and every time step strictly inside the window.
    Positions are interpolated linearly at the boundaries; the active forces at any
    time are those of the Euler step it falls in.
    """

    time: np.ndarray  # (n,)
    positions: np.ndarray  # (n, 3, 2) lab frame
    body_frame: np.ndarray  # (n, 3, 2) r_i - r_1, x axis along each period's swimming direction
    arm_lengths: np.ndarray  # (n, 3) l12, l13, l23
    active: np.ndarray  # (n, 3) f12, f13, f23
    bounds: np.ndarray  # (periods + 1,) indices into time of the period boundaries
    metrics: dict[str, float]

    @classmethod
    def from_trajectory(cls, traj: Trajectory, transient: int = TRANSIENT) -> Gait:
        """Cut a trajectory to its whole periods after `transient` steps; `metrics.NoStroke` if it has no stroke."""
        crossings = stroke_crossings(traj, transient)
        t = traj.time
        time = np.union1d(crossings, t[(t > crossings[0]) & (t < crossings[-1])])
        step = np.clip(np.searchsorted(t, time, side="right") - 1, 0, traj.steps - 1)
        w = ((time - t[step]) / traj.params.dt)[:, None, None]
        positions = (1 - w) * traj.positions[step] + w * traj.positions[step + 1]
        bounds = np.searchsorted(time, crossings)
        d = positions[:, ARMS[:, 0]] - positions[:, ARMS[:, 1]]
        return cls(
            time=time,
            positions=positions,
            body_frame=_body_frame(positions, bounds),
            arm_lengths=np.linalg.norm(d, axis=-1),
            active=traj.active[step],
            bounds=bounds,
            metrics=stroke_metrics(traj, transient),
        )

    @property
    def periods(self) -> int:
        return len(self.bounds) - 1

    def period(self, k: int = -1) -> slice:
        """Index range of period k (negative: from the end), both boundaries included."""
        k = range(self.periods)[k]
        return slice(self.bounds[k], self.bounds[k + 1] + 1)

    @property
    def arm_orbit(self) -> np.ndarray:
        """The closed orbit (l12, l13, l23) of the last period, shape (m, 3)."""
        return self.arm_lengths[self.period()]

    @property
    def force_orbit(self) -> np.ndarray:
        """The orbit (f12, f13, f23) of the last period, shape (m, 3)."""
        return self.active[self.period()]

    @property
    def symmetry(self) -> dict[str, float]:
        """Distances from mirror symmetry about the swimming axis over the window; 0 = symmetric.

        Each is the RMS of a deviation divided by the RMS oscillation (about its mean)
        of the quantity it compares, so 1 means an asymmetry as large as the stroke:
        arms: l12 - l13 over l12; x: x2 - x3 over x2; y: y2 + y3 over y2, in the body
        frame (a swimmer heading off the lab x axis, or turning slowly, is not penalised
        for it: only the stroke's own asymmetry counts).
        """
        x, y = self.body_frame[..., 0], self.body_frame[..., 1]
        l12, l13 = self.arm_lengths[:, 0], self.arm_lengths[:, 1]
        return {
            "arms": _asymmetry(l12 - l13, l12),
            "x": _asymmetry(x[:, 1] - x[:, 2], x[:, 1]),
            "y": _asymmetry(y[:, 1] + y[:, 2], y[:, 1]),
        }


def gait(
    policy: Policy, params: Params, steps: int = ANALYSIS_STEPS, transient: int = TRANSIENT,
    pos0: np.ndarray | None = None, jitter: float = 0.0, seed: int = 0,
) -> Gait:
    """Simulate a policy (arguments as `model.simulate`) and cut its stroke to whole periods (or `metrics.NoStroke`)."""
    return Gait.from_trajectory(simulate(policy, params, steps, pos0, jitter, seed), transient)


def physical(metrics: dict[str, float], units: Units = Units()) -> dict[str, float]:
    """The dimensional stroke metrics in the paper's physical units (Sec. 4.1: R_f = 1 um, f_max = 10 pN).

    The dimensionless ones (power_ratio, efficiency) need no mapping.
    """
    return {
        "period_s": units.seconds(metrics["period"]),
        "frequency_hz": units.hertz(metrics["frequency"]),
        "speed_um_s": units.um_per_s(metrics["speed"]),
        "d_power_um": units.micrometres(metrics["d_power"]),
        "d_recov_um": units.micrometres(metrics["d_recov"]),
    }
