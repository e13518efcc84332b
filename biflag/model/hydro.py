"""Hydrodynamics: the generalized Rotne-Prager-Yamakawa pair mobility, its in-plane divergence, bead checks.

The one place of the pair formula. The translational block of beads i and j at
separation r (|r| = d) is M_ij = iso I + dyad r r^T (dyad multiplies the unnormalized
r r^T), in three regimes (Rotne & Prager 1969 far apart; Wajnryb, Mizerski, Zuk &
Szymczak, J. Fluid Mech. 731, R3 (2013) and Zuk, Wajnryb, Mizerski & Szymczak, J. Fluid
Mech. 741, R5 (2014) for overlapping spheres of unequal radii):

* far apart, d > R_i + R_j (`rpy_coefficients`, the paper's eq. M):
  iso = (1 + (R_i^2 + R_j^2) / (3 d^2)) / (8 pi eta d), dyad d^2 = (1 - (R_i^2 + R_j^2) / d^2) / (8 pi eta d);
* overlapping, |R_i - R_j| < d <= R_i + R_j:
  iso = (16 d^3 (R_i + R_j) - ((R_i - R_j)^2 + 3 d^2)^2) / (32 d^3 6 pi eta R_i R_j),
  dyad d^2 = 3 ((R_i - R_j)^2 - d^2)^2 / (32 d^3 6 pi eta R_i R_j);
* one inside the other, d <= |R_i - R_j|: iso = 1 / (6 pi eta max(R_i, R_j)), dyad = 0.

The self block is Stokes' mobility 1 / (6 pi eta R_i) times I (`stokes_mobility`, also the
kernel's and `Params`').

The tensor is continuous across the regimes and positive definite in every
configuration (the tests check both, and pygrpy's `muTT` as an oracle). With all
positions and forces in the x-y plane its x-y block is all that acts, so the kernel
works in 2D exactly. The 3D tensor is divergence-free in every regime, so its in-plane
divergence, the Ito drift / kT of beads confined to the plane, is just -dyad r per pair:
sum_j dM_ij/dr_j = sum_{j != i} dyad_ij (r_i - r_j), pushing each pair apart.

`mobility_matrix` (the whole 3D matrix) and `in_plane_divergence` are the numpy
references built from these coefficients; the time loop (`kernel`) calls the jitted
coefficient functions directly, and `analysis.flows` the same with a point of radius 0.
"""

from __future__ import annotations

import math

import numpy as np

from biflag._jit import jit_inline


@jit_inline
def stokes_mobility(radius: float, eta: float) -> float:
    """Stokes' mobility 1 / (6 pi eta R) of a lone sphere of radius R: its velocity per unit force."""
    return 1.0 / (6.0 * math.pi * eta * radius)


@jit_inline
def rpy_coefficients(inv_d: float, a2: float, eta: float) -> tuple[float, float]:
    """(iso, dyad) of the Rotne-Prager block of two beads apart; inv_d = 1/d, a2 = R_i^2 + R_j^2.

    The noise-free time loop uses this regime alone (see docs/model.md, Decisions), operation for operation as shipped.
    """
    inv_d2 = inv_d * inv_d
    c = inv_d / (8.0 * math.pi * eta)
    return c * (1.0 + a2 * inv_d2 / 3.0), c * (1.0 - a2 * inv_d2) * inv_d2


@jit_inline
def grpy_coefficients(d: float, inv_d: float, ri: float, rj: float, eta: float) -> tuple[float, float]:
    """(iso, dyad) of the generalized Rotne-Prager-Yamakawa block of beads of radii ri, rj at distance d.

    Every regime is computed and one selected (no branch), so that the loops over lanes still vectorize.
    d = 0 gives NaN (inv_d infinite) unless one bead lies inside the other.
    """
    far_iso, far_dyad = rpy_coefficients(inv_d, ri * ri + rj * rj, eta)
    s2 = (ri - rj) * (ri - rj)
    d2 = d * d
    q = s2 + 3.0 * d2
    c = inv_d * inv_d * inv_d / (192.0 * math.pi * eta * ri * rj)  # 1 / (32 d^3 6 pi eta R_i R_j)
    near_iso = c * (16.0 * d2 * d * (ri + rj) - q * q)
    near_dyad = c * 3.0 * (s2 - d2) * (s2 - d2) * inv_d * inv_d
    inside_iso = stokes_mobility(max(ri, rj), eta)
    apart, outside = d > ri + rj, d > abs(ri - rj)
    iso = far_iso if apart else (near_iso if outside else inside_iso)
    dyad = far_dyad if apart else (near_dyad if outside else 0.0)
    return iso, dyad


@jit_inline
def pair_block(iso: float, dyad: float, dx: float, dy: float) -> tuple[float, float, float]:
    """The in-plane block (xx, xy, yy) of iso I + dyad r r^T at separation r = (dx, dy)."""
    return iso + dyad * dx * dx, dyad * dx * dy, iso + dyad * dy * dy


def mobility_matrix(pos: np.ndarray, radii: np.ndarray, eta: float = 1.0) -> np.ndarray:
    """Full 3D mobility (3N x 3N) of N beads: Stokes self terms, generalized Rotne-Prager cross terms.

    Args:
        pos: bead positions, shape (N, 2) or (N, 3); 2D positions lie in z = 0.
        radii: bead radii, shape (N,).
        eta: viscosity.
    """
    pos = _three_d(pos)
    n = len(pos)
    M = np.zeros((3 * n, 3 * n))
    for i in range(n):
        M[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = np.eye(3) * stokes_mobility(float(radii[i]), eta)
        for j in range(n):
            if i != j:
                r = pos[i] - pos[j]
                d = float(np.linalg.norm(r))
                iso, dyad = grpy_coefficients(d, 1.0 / d, float(radii[i]), float(radii[j]), eta)
                M[3 * i : 3 * i + 3, 3 * j : 3 * j + 3] = iso * np.eye(3) + dyad * np.outer(r, r)
    return M


def in_plane_divergence(pos: np.ndarray, radii: np.ndarray, eta: float = 1.0) -> np.ndarray:
    """sum_j d M_ij / d r_j over in-plane derivatives only, per bead (N, 2): the Ito drift / kT of planar beads.

    The 3D tensor is divergence-free, but for beads confined to the plane the z
    derivatives are missing: each pair (i, j) contributes dyad_ij (r_i - r_j) to bead i.
    """
    pos = np.asarray(pos, dtype=float)
    out = np.zeros_like(pos)
    for i in range(len(pos)):
        for j in range(len(pos)):
            if i != j:
                r = pos[i] - pos[j]
                d = float(np.linalg.norm(r))
                out[i] += grpy_coefficients(d, 1.0 / d, float(radii[i]), float(radii[j]), eta)[1] * r
    return out


def overlap_depth(pos: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """max over bead pairs of R_i + R_j - |r_i - r_j| for positions (..., N, d): > 0 where beads overlap."""
    pos = np.asarray(pos, dtype=float)
    n = pos.shape[-2]
    depths = [radii[i] + radii[j] - np.linalg.norm(pos[..., i, :] - pos[..., j, :], axis=-1)
              for i in range(n) for j in range(i + 1, n)]
    return np.max(depths, axis=0)


def check_no_overlap(pos: np.ndarray, radii: np.ndarray) -> None:
    """Raise ValueError naming the first pair of beads that overlap (or any non-finite coordinate)."""
    _check_pairs(pos, radii, "overlap", lambda d, contact: d < contact)


def check_distinct(pos: np.ndarray, radii: np.ndarray) -> None:
    """Raise ValueError naming two beads at the same point (the pair direction is undefined), or a non-finite one."""
    _check_pairs(pos, radii, "are at the same point", lambda d, contact: d == 0.0)


def _check_pairs(pos: np.ndarray, radii: np.ndarray, what: str, bad) -> None:
    pos = np.asarray(pos, dtype=float)
    if not np.all(np.isfinite(pos)):
        raise ValueError("bead positions contain NaN or infinity")
    n = len(pos)
    for i in range(n):
        for j in range(i + 1, n):
            d = float(np.linalg.norm(pos[i] - pos[j]))
            if bad(d, radii[i] + radii[j]):
                raise ValueError(f"beads {i + 1} and {j + 1} {what}: distance {d:.4g}, "
                                 f"R_{i + 1} + R_{j + 1} = {radii[i] + radii[j]:.4g}")


def _three_d(pos: np.ndarray) -> np.ndarray:
    pos = np.asarray(pos, dtype=float)
    return np.column_stack([pos, np.zeros(len(pos))]) if pos.shape[1] == 2 else pos
