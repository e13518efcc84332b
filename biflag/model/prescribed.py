"""Prescribed-kinematics driver (paper Sec. 4.5): the body's motion for a given flagella stroke.

The flagella beads' positions and velocities relative to the body, u_i = v_i - v_1, are
prescribed; the body velocity v_1 and the bead forces F follow from v = M F (the
in-plane rows and columns of the Rotne-Prager mobility) and the force-free condition
sum_i F_i = 0. With K = M^-1 and E the three stacked 2x2 identities,

    F = K (E v_1 + U),    E^T F = 0    =>    v_1 = -(E^T K E)^-1 E^T K U.

Only the force is constrained, as in the paper: torque-free is not imposed, so the
swimmer does not rotate and the total torque on the beads is in general not zero. For a
stroke that is mirror-symmetric about the swimming axis (and for a collinear swimmer) it
vanishes by symmetry; `PrescribedStroke.torque` exposes it to check this.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from biflag.model.hydro import check_no_overlap, mobility_matrix
from biflag.model.metrics import forward_backward

#: Rows and columns of the x, y components of three beads in the 3D mobility matrix.
_IN_PLANE = np.array([0, 1, 3, 4, 6, 7])

#: Time samples per period of the trapezoid rule: spectrally accurate for smooth strokes.
DEFAULT_SAMPLES = 256


def force_free(
    rel_pos: np.ndarray, rel_vel: np.ndarray, radii: np.ndarray, eta: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Body velocity (nt, 2) and bead forces (nt, 3, 2) of the force-free swimmer.

    Args:
        rel_pos: positions of beads 2, 3 relative to bead 1 (the body), shape (nt, 2, 2).
        rel_vel: their velocities relative to the body, shape (nt, 2, 2).
        radii: bead radii (body, flagellum 2, flagellum 3).
        eta: viscosity.
    """
    rel_pos, rel_vel = np.asarray(rel_pos, dtype=float), np.asarray(rel_vel, dtype=float)
    radii = np.asarray(radii, dtype=float)
    if rel_pos.ndim != 3 or rel_pos.shape[1:] != (2, 2) or rel_vel.shape != rel_pos.shape:
        raise ValueError(f"relative positions, velocities need shape (nt, 2, 2), got {rel_pos.shape}, {rel_vel.shape}")
    nt = len(rel_pos)
    pos = np.concatenate([np.zeros((nt, 1, 2)), rel_pos], axis=1)
    for p in pos:
        check_no_overlap(p, radii)
    M = np.stack([mobility_matrix(p, radii, eta)[np.ix_(_IN_PLANE, _IN_PLANE)] for p in pos])
    E = np.tile(np.eye(2), (3, 1))
    U = np.concatenate([np.zeros((nt, 2)), rel_vel.reshape(nt, 4)], axis=1)
    # K E and K U from one batched solve with right-hand sides [E | U]
    KE_KU = np.linalg.solve(M, np.concatenate([np.broadcast_to(E, (nt, 6, 2)), U[:, :, None]], axis=2))
    KE, KU = KE_KU[:, :, :2], KE_KU[:, :, 2:]
    v1 = -np.linalg.solve(E.T @ KE, E.T @ KU)
    return v1[:, :, 0], (KE @ v1 + KU).reshape(nt, 3, 2)


Kinematics = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PrescribedStroke:
    """A periodic stroke prescribed by the flagella's motion relative to the body.

    Attributes:
        position: times (nt,) -> positions of beads 2, 3 relative to the body, (nt, 2, 2).
        velocity: times (nt,) -> their time derivatives, (nt, 2, 2).
        period: stroke period T (both functions must be T-periodic).
        radii: bead radii (body, flagellum 2, flagellum 3).
        eta: viscosity.
    """

    position: Kinematics
    velocity: Kinematics
    period: float
    radii: np.ndarray
    eta: float = 1.0

    def solve(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body velocity (nt, 2) and bead forces (nt, 3, 2) at times t."""
        t = np.asarray(t, dtype=float)
        return force_free(self.position(t), self.velocity(t), self.radii, self.eta)

    def torque(self, t: np.ndarray) -> np.ndarray:
        """Total torque sum_i r_i x F_i (z component, any origin since sum_i F_i = 0) at times t."""
        _, F = self.solve(t)
        r = self.position(np.asarray(t, dtype=float))
        return np.sum(r[:, :, 0] * F[:, 1:, 1] - r[:, :, 1] * F[:, 1:, 0], axis=1)

    def _times(self, samples: int) -> np.ndarray:
        """The trapezoid rule's nodes: samples equispaced times in [0, T)."""
        return np.arange(samples) * (self.period / samples)

    def mean_velocity(self, samples: int = DEFAULT_SAMPLES) -> np.ndarray:
        """Stroke-averaged body velocity (2,) by the periodic trapezoid rule."""
        v1, _ = self.solve(self._times(samples))
        return v1.mean(axis=0)

    def body_displacement(self, samples: int = DEFAULT_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
        """Times (samples + 1,) over one period and the body position x1 (samples + 1, 2), x1(0) = 0.

        Cumulative trapezoid rule, so that x1(T) = T * mean_velocity(samples) exactly.
        """
        v1, _ = self.solve(self._times(samples))
        h = self.period / samples
        v1 = np.concatenate([v1, v1[:1]])  # v1(T) = v1(0)
        x1 = np.concatenate([np.zeros((1, 2)), np.cumsum((v1[1:] + v1[:-1]) * (h / 2), axis=0)])
        return np.arange(samples + 1) * h, x1

    def stroke_distances(self, samples: int = DEFAULT_SAMPLES) -> tuple[float, float]:
        """(d_power, d_recov): forward and backward motion of x1 in one period, as in `biflag.model.metrics`."""
        _, x1 = self.body_displacement(samples)
        return forward_backward(x1[:, 0])
