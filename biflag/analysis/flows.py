"""Flow fields and force dipole of a stroke (paper Sec. 4.3, fig. 5).

The flow of bead i at r, with s = r - r_i, is the Stokeslet plus the source dipole
of a translating sphere,

    v_f^i(r) = 1/(8 pi eta |s|) [1 + s s/|s|^2 + (R_i^2/|s|^2) (1/3 - s s/|s|^2)] . F_i ,

the Rotne-Prager block of bead i and a point of radius 0 (`hydro.rpy_coefficients`).
The paper prints the prefactor 1/(6 pi); 1/(8 pi eta) is the right one, for two reasons:
(a) on the bead's own surface, |s| = R_i, the bracket is (4/3) 1 for every direction, so
the fluid moves rigidly with the bead at F_i/(6 pi eta R_i), its Stokes velocity (no slip);
(b) bead j's flow at bead i's centre plus the Faxen correction (R_i^2/6) lap v there is
exactly the Rotne-Prager cross mobility M_ij F_j of `hydro.mobility_matrix`, since
lap[(1 + s s/s^2)/s] = 2 (1 - 3 s s/s^2)/s^3 turns R_j^2 into R_i^2 + R_j^2 and the source
dipole is harmonic. With 1/(6 pi) both would be 4/3 too large.

Frames. Every flow here is the lab-frame fluid velocity (fluid at rest at infinity, which
is what the sum of bead flows gives), sampled at points given as offsets from the body
bead r_1: the body sits at the origin. The frame is translated with the body, not
rotated: the paper's strokes are mirror-symmetric about the x axis and swim along +x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from biflag.model.hydro import rpy_coefficients
from biflag.model.metrics import force_dipole, stroke_crossings, window_weights
from biflag.model.params import TRANSIENT
from biflag.model.trajectory import Trajectory

#: `hydro.rpy_coefficients` as plain Python, evaluated on numpy arrays (under NUMBA_DISABLE_JIT it is plain already).
_rpy_coefficients = getattr(rpy_coefficients, "py_func", rpy_coefficients)

#: Snapshots per stroke period: t_i = t0 + i T/6, i = 1..6 (fig. 5a).
SNAPSHOTS = 6


def flow_field(
    points: np.ndarray, bead_positions: np.ndarray, forces: np.ndarray, radii: np.ndarray, eta: float = 1.0
) -> np.ndarray:
    """Fluid velocity (..., d) at points (..., d) from N beads at bead_positions (N, d) with forces (N, d).

    d = 2 means the plane z = 0 (the in-plane flow of in-plane forces has no z component there); d = 3
    gives the full 3D field. The value diverges at a bead centre and is no fluid velocity inside a bead.
    """
    s = np.asarray(points, dtype=float)[..., None, :] - bead_positions  # (..., N, d)
    inv_d = 1 / np.sqrt(np.einsum("...nd,...nd->...n", s, s))
    iso, dyad = _rpy_coefficients(inv_d, np.asarray(radii, dtype=float) ** 2, eta)  # coefficients of F_i and of s
    along = dyad * np.einsum("...nd,nd->...n", s, forces)
    return np.einsum("...n,nd->...d", iso, forces) + np.einsum("...n,...nd->...d", along, s)


def body_grid(half_width: float, n: int = 200) -> np.ndarray:
    """Square n x n grid of offsets from the body, [-half_width, half_width]^2, shape (n, n, 2).

    Indexed [row = y, column = x] as matplotlib's streamplot and quiver expect.
    """
    x = np.linspace(-half_width, half_width, n)
    return np.stack(np.meshgrid(x, x), axis=-1)


def _cycle(traj: Trajectory, transient: int) -> tuple[float, float]:
    """Start t0 and period T of the first whole stroke period after the transient (`metrics.NoStroke` if none)."""
    c = stroke_crossings(traj, transient)
    return float(c[0]), float(c[1] - c[0])


def _step_flow(traj: Trajectory, n: int, points: np.ndarray) -> np.ndarray:
    """Flow of step n (positions[n], forces[n]) at offsets `points` from the body."""
    p = traj.params
    return flow_field(points, traj.positions[n] - traj.positions[n, 0], traj.forces[n], p.radii, p.eta)


def _cycle_weights(traj: Trajectory, transient: int) -> tuple[np.ndarray, np.ndarray]:
    """Steps overlapping the first period and their weights (`metrics.window_weights`)."""
    t0, period = _cycle(traj, transient)
    return window_weights(traj, t0, t0 + period)


def snapshot_steps(traj: Trajectory, transient: int = TRANSIENT) -> np.ndarray:
    """The steps nearest t_i = t0 + i T/6, i = 1..6, over the first period after the transient."""
    t0, period = _cycle(traj, transient)
    times = t0 + period * np.arange(1, SNAPSHOTS + 1) / SNAPSHOTS
    return np.rint(times / traj.params.dt).astype(int)


@dataclass(frozen=True)
class FlowSnapshot:
    """One instant of the stroke, everything relative to the body bead.

    time: since the start t0 of the period; positions (3, 2): bead positions minus r_1;
    forces (3, 2): total bead forces F_i; flow (..., 2): lab-frame fluid velocity at the
    points (offsets from the body).
    """

    time: float
    positions: np.ndarray
    forces: np.ndarray
    flow: np.ndarray


def flow_snapshots(traj: Trajectory, points: np.ndarray, transient: int = TRANSIENT) -> list[FlowSnapshot]:
    """The six snapshots of fig. 5a: shape, bead forces and flow at t_i = t0 + i T/6."""
    t0, _ = _cycle(traj, transient)
    return [
        FlowSnapshot(
            time=float(traj.time[n] - t0),
            positions=traj.positions[n] - traj.positions[n, 0],
            forces=traj.forces[n].copy(),
            flow=_step_flow(traj, n, points),
        )
        for n in snapshot_steps(traj, transient)
    ]


def averaged_flow(traj: Trajectory, points: np.ndarray, transient: int = TRANSIENT) -> np.ndarray:
    """Stroke-averaged flow of fig. 5b at offsets `points` (..., 2) from the body.

    The period average, at fixed body-relative points r_1(t) + offset, of the lab-frame
    fluid velocity (subtract the swimming velocity for the flow seen by a body moving
    at its mean speed).
    """
    steps, weights = _cycle_weights(traj, transient)
    mean = np.zeros(np.shape(points))
    for n, w in zip(steps, weights):
        mean += w * _step_flow(traj, n, points)
    return mean


@dataclass(frozen=True)
class DipoleCycle:
    """Force dipole over one period (fig. 5c); positive = pusher.

    time, p: per step, time since the period's start t0 and the dipole; mean: the period
    average p_bar; mark_time, mark_p: the same at the six snapshot steps (fig. 5c's crosses).

    For a mirror-symmetric stroke p is exactly D_xx of the force moment D = sum_i F_i r_i,
    but the far field on the axis also feels D_yy (the flagellum-flagellum force):
    u_x = sign(x) (2 D_xx - D_yy) / (8 pi eta x^2).
    """

    time: np.ndarray
    p: np.ndarray
    mean: float
    mark_time: np.ndarray
    mark_p: np.ndarray


def dipole_cycle(traj: Trajectory, transient: int = TRANSIENT) -> DipoleCycle:
    """p(t) (`metrics.force_dipole`) over the first period after the transient, and its mean."""
    t0, _ = _cycle(traj, transient)
    steps, weights = _cycle_weights(traj, transient)
    marks = snapshot_steps(traj, transient)
    p = force_dipole(traj)
    return DipoleCycle(
        time=traj.time[steps] - t0,
        p=p[steps],
        mean=float(weights @ p[steps]),
        mark_time=traj.time[marks] - t0,
        mark_p=p[marks],
    )
