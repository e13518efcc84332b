"""Hydrodynamics: Rotne-Prager mobility (paper eq. M), its in-plane divergence, overlap checks.

Two implementations of the mobility, checked against each other in the tests:
`mobility_matrix` is the plain 3D numpy tensor for any number of beads (the obvious
reference); `pair_mobility` is the jitted in-plane block of one pair that the time loop
(`model._velocities`) builds v = M F from. With all positions and forces in the x-y
plane, the 3D tensor's x-y block is all that acts, so the kernel works in 2D exactly.
`in_plane_divergence` is the thermal drift of beads confined to the plane (the tests
check it against finite differences of `mobility_matrix`).
"""

from __future__ import annotations

import math

import numpy as np

from biflag._jit import jit_inline


def mobility_matrix(pos: np.ndarray, radii: np.ndarray, eta: float = 1.0) -> np.ndarray:
    """Full 3D mobility (3N x 3N) of N beads: Stokes self terms, Rotne-Prager cross terms.

    Args:
        pos: bead positions, shape (N, 2) or (N, 3); 2D positions lie in z = 0.
        radii: bead radii, shape (N,).
        eta: viscosity.
    """
    pos = np.asarray(pos, dtype=float)
    if pos.shape[1] == 2:
        pos = np.column_stack([pos, np.zeros(len(pos))])
    n = len(pos)
    eye = np.eye(3)
    M = np.zeros((3 * n, 3 * n))
    for i in range(n):
        M[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = eye / (6 * np.pi * eta * radii[i])
        for j in range(n):
            if i == j:
                continue
            r = pos[i] - pos[j]
            d = np.linalg.norm(r)
            rr = np.outer(r, r) / d**2
            a2 = (radii[i] ** 2 + radii[j] ** 2) / d**2
            M[3 * i : 3 * i + 3, 3 * j : 3 * j + 3] = (eye + rr + a2 * (eye / 3 - rr)) / (8 * np.pi * eta * d)
    return M


def in_plane_divergence(pos: np.ndarray, radii: np.ndarray, eta: float = 1.0) -> np.ndarray:
    """sum_j d M_ij / d r_j over in-plane derivatives only, per bead (N, 2): the Ito drift / kT of planar beads.

    The 3D Rotne-Prager tensor is divergence-free, but for beads confined to a plane
    the z derivatives are missing: each pair (i, j) contributes
    (1 - (R_i^2 + R_j^2) / r^2) / (8 pi eta r^2) r_hat_ij to bead i, pushing the pair apart.
    """
    pos = np.asarray(pos, dtype=float)
    out = np.zeros_like(pos)
    for i in range(len(pos)):
        for j in range(len(pos)):
            if i != j:
                r = pos[i] - pos[j]
                d = np.linalg.norm(r)
                out[i] += (1 - (radii[i] ** 2 + radii[j] ** 2) / d**2) / (8 * np.pi * eta * d**2) * r / d
    return out


@jit_inline
def pair_mobility(dx: float, dy: float, inv_d: float, a2: float, eta: float) -> tuple[float, float, float]:
    """Rotne-Prager block (xx, xy, yy) of two beads at separation (dx, dy).

    inv_d is 1/|r| (the caller has it already), a2 = R_i^2 + R_j^2.
    """
    inv_d2 = inv_d * inv_d
    c = inv_d / (8.0 * math.pi * eta)
    iso = c * (1.0 + a2 * inv_d2 / 3.0)  # coefficient of the identity
    dya = c * (1.0 - a2 * inv_d2) * inv_d2  # coefficient of r r^T
    return iso + dya * dx * dx, dya * dx * dy, iso + dya * dy * dy


def check_no_overlap(pos: np.ndarray, radii: np.ndarray) -> None:
    """Raise ValueError naming the first pair of beads that overlap (or any non-finite coordinate)."""
    pos = np.asarray(pos, dtype=float)
    if not np.all(np.isfinite(pos)):
        raise ValueError("bead positions contain NaN or infinity")
    n = len(pos)
    for i in range(n):
        for j in range(i + 1, n):
            d = float(np.linalg.norm(pos[i] - pos[j]))
            if d < radii[i] + radii[j]:
                raise ValueError(
                    f"beads {i + 1} and {j + 1} overlap: distance {d:.4g} "
                    f"< R_{i + 1} + R_{j + 1} = {radii[i] + radii[j]:.4g}"
                )
