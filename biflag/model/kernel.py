"""The three-bead swimmer: arm forces, Euler time loop, one swimmer or a whole population.

Sign convention (paper Sec. 2 text; its eqs. 1-2 carry the opposite sign): a positive
arm force extends the arm. Arm ij with unit vector r_hat_ij = (r_i - r_j)/l_ij puts
+f r_hat_ij on bead i and -f r_hat_ij on bead j, so the swimmer is force- and
torque-free by construction. The restoring force -k (l - l_max) above l_max and
-k (l - l_min) below l_min pushes the arm back into [l_min, l_max]; against a held
|f^a| = f_max it settles at l_max + f_max/k or l_min - f_max/k (= +-1 R_f here).

One step (`_advance`): arm lengths, a sensor's inputs (`biflag.model.sensors`, if any), active forces from the policy, bead forces
(`_bead_forces`: the place for a new force term), the in-plane mobility M (`_mobility`, its one
assembly), velocities v = M F (`_velocities`), x += dt v, and under thermal noise the thermal
displacement from the same M (`_thermal_displacement`). Beads are numbered as in the paper: 1 is
the body, 2 and 3 the flagella.
The lane layout is `biflag.model.lanes`'; `reference.py` has the same step written plainly.

The mobility (`biflag.model.hydro`). Without noise it is the paper's Rotne-Prager tensor
(`_rpy_pairs`), operation for operation as the shipped runs were trained with. Under
thermal noise it is the generalized Rotne-Prager-Yamakawa tensor (`_grpy_pairs`): a
kick can push beads into each other, and there the tensor stays positive definite
and the arms' restoring forces push them apart again; each lane counts the steps
that began with an overlap and the deepest one (docs/model.md, Decisions: why not both).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from biflag._jit import jit, jit_inline, jit_parallel, prange, set_threads
from biflag.model import lanes, sensors
from biflag.model.hydro import (
    check_distinct,
    check_no_overlap,
    grpy_coefficients,
    pair_block,
    rpy_coefficients,
    stokes_mobility,
)
from biflag.model.params import Params, thermal_kicks
from biflag.model.policies import NETWORK, LanePolicies, PackedPolicies, Policy, lane_forces, lane_policies, pack
from biflag.model.rewards import Integrals, step_dipole, step_power, taper
from biflag.model.trajectory import Trajectory


class Mechanics(NamedTuple):
    """The constants of a step, named (numba types this record and hoists it out of the loops)."""

    eta: float
    f_max: float
    k: float
    dt: float
    l12_min: float
    l12_max: float
    l13_min: float
    l13_max: float
    l23_min: float
    l23_max: float
    r1: float  # bead radii, of the generalized Rotne-Prager-Yamakawa blocks
    r2: float
    r3: float
    a2_12: float  # R_1^2 + R_2^2, of the Rotne-Prager pair block 12
    a2_13: float
    a2_23: float
    mu1: float  # Stokes self mobility 1/(6 pi eta R_1)
    mu2: float
    mu3: float
    thermal_energy: float  # kT in simulation units (`Params.thermal_energy`; 0: no thermal noise)
    kick: float  # sqrt(2 kT dt), the scale of a step's thermal displacement
    touch12: float  # R_1 + R_2: beads 1 and 2 overlap below this distance
    touch13: float
    touch23: float


def mechanics(params: Params) -> Mechanics:
    """The step's constants of these parameters."""
    (r1, r2, r3), lim = (float(r) for r in params.radii), params.arm_limits
    eta = params.eta
    (l12_min, l12_max), (l13_min, l13_max), (l23_min, l23_max) = (tuple(float(x) for x in row) for row in lim)
    return Mechanics(
        eta=eta, f_max=params.f_max, k=params.k, dt=params.dt,
        l12_min=l12_min, l12_max=l12_max, l13_min=l13_min, l13_max=l13_max, l23_min=l23_min, l23_max=l23_max,
        r1=r1, r2=r2, r3=r3, a2_12=r1 * r1 + r2 * r2, a2_13=r1 * r1 + r3 * r3, a2_23=r2 * r2 + r3 * r3,
        mu1=stokes_mobility(r1, eta), mu2=stokes_mobility(r2, eta), mu3=stokes_mobility(r3, eta),
        thermal_energy=params.thermal_energy, kick=math.sqrt(2.0 * params.thermal_energy * params.dt),
        touch12=r1 + r2, touch13=r1 + r3, touch23=r2 + r3,
    )


#: A lane's shape: (x1, y1, x2, y2, x3, y3, l12, l13, l23).
Shape = tuple[float, float, float, float, float, float, float, float, float]
#: (iso, dyad) of the pair blocks 12, 13, 23 (`biflag.model.hydro`).
Pairs = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
#: A vector of the six in-plane coordinates x1, y1, x2, y2, x3, y3: velocities, forces, displacements.
Vector = tuple[float, float, float, float, float, float]
#: A symmetric 6 x 6 matrix on Vectors, its lower triangle row by row: M11; M21, M22; M31, M32, M33; ... (21 entries).
Triangle = tuple[float, ...]


@jit_inline
def _arm_force(fa: float, l: float, f_max: float, k: float, l_min: float, l_max: float) -> float:
    """Active force clipped to +-f_max plus the restoring force back into [l_min, l_max].

    Written with comparisons so that a NaN stays NaN (and is caught) instead of clipping.
    """
    f = fa
    if f > f_max:
        f = f_max
    elif f < -f_max:
        f = -f_max
    if l < l_min:
        f -= k * (l - l_min)
    elif l > l_max:
        f -= k * (l - l_max)
    return f


@jit_inline
def _bead_forces(
    x1: float, y1: float, x2: float, y2: float, x3: float, y3: float,
    l12: float, l13: float, l23: float, f12: float, f13: float, f23: float, m: Mechanics,
) -> Vector:
    """Total force (F1x, F1y, F2x, F2y, F3x, F3y) on each bead: F_i = sum_j f_ij r_hat_ij.

    f_ij is the arm's active force plus its restoring force (`_arm_force`). A new force
    term (an external field, a wall) is added here, to the F_i it acts on.
    """
    g12 = _arm_force(f12, l12, m.f_max, m.k, m.l12_min, m.l12_max) * (1.0 / l12)
    g13 = _arm_force(f13, l13, m.f_max, m.k, m.l13_min, m.l13_max) * (1.0 / l13)
    g23 = _arm_force(f23, l23, m.f_max, m.k, m.l23_min, m.l23_max) * (1.0 / l23)
    dx12, dy12, dx13, dy13, dx23, dy23 = x1 - x2, y1 - y2, x1 - x3, y1 - y3, x2 - x3, y2 - y3
    return (
        g12 * dx12 + g13 * dx13, g12 * dy12 + g13 * dy13,
        -g12 * dx12 + g23 * dx23, -g12 * dy12 + g23 * dy23,
        -g13 * dx13 - g23 * dx23, -g13 * dy13 - g23 * dy23,
    )


@jit_inline
def _lane_shape(S: np.ndarray, l: int) -> Shape:
    return (S[lanes.X1, l], S[lanes.Y1, l], S[lanes.X2, l], S[lanes.Y2, l], S[lanes.X3, l], S[lanes.Y3, l],
            S[lanes.L12, l], S[lanes.L13, l], S[lanes.L23, l])


@jit_inline
def _rpy_pairs(shape: Shape, m: Mechanics) -> Pairs:
    """The paper's Rotne-Prager pair coefficients (beads apart), the noise-free path's."""
    l12, l13, l23 = shape[6], shape[7], shape[8]
    return (rpy_coefficients(1.0 / l12, m.a2_12, m.eta), rpy_coefficients(1.0 / l13, m.a2_13, m.eta),
            rpy_coefficients(1.0 / l23, m.a2_23, m.eta))


@jit_inline
def _grpy_pairs(shape: Shape, m: Mechanics) -> Pairs:
    """The generalized Rotne-Prager-Yamakawa pair coefficients (any distance), the thermal path's."""
    l12, l13, l23 = shape[6], shape[7], shape[8]
    return (grpy_coefficients(l12, 1.0 / l12, m.r1, m.r2, m.eta), grpy_coefficients(l13, 1.0 / l13, m.r1, m.r3, m.eta),
            grpy_coefficients(l23, 1.0 / l23, m.r2, m.r3, m.eta))


@jit_inline
def _mobility(shape: Shape, pairs: Pairs, m: Mechanics) -> Triangle:
    """The in-plane 6 x 6 mobility M from the pair coefficients (whose pair separations are the arm vectors).

    The one assembly of the matrix: the velocities v = M F use it, and under noise its Cholesky factor. A bead's
    own block is Stokes' mu_i I, so the entries x-y of one bead (M21, M43, M65) are 0.
    """
    x1, y1, x2, y2, x3, y3 = shape[0], shape[1], shape[2], shape[3], shape[4], shape[5]
    axx, axy, ayy = pair_block(pairs[0][0], pairs[0][1], x1 - x2, y1 - y2)
    bxx, bxy, byy = pair_block(pairs[1][0], pairs[1][1], x1 - x3, y1 - y3)
    cxx, cxy, cyy = pair_block(pairs[2][0], pairs[2][1], x2 - x3, y2 - y3)
    return (m.mu1,
            0.0, m.mu1,
            axx, axy, m.mu2,
            axy, ayy, 0.0, m.mu2,
            bxx, bxy, cxx, cxy, m.mu3,
            bxy, byy, cxy, cyy, 0.0, m.mu3)


@jit_inline
def _velocities(M: Triangle, F: Vector) -> Vector:
    """Bead velocities v = M F, each v_i = M_ii F_i + sum_j M_ij F_j in j's order, skipping M's zeros (M21, M43, M65).

    The shipped runs were trained with this order of operations.
    """
    m11, _, m22, m31, m32, m33, m41, m42, _, m44, m51, m52, m53, m54, m55, m61, m62, m63, m64, _, m66 = M
    F1, F2, F3, F4, F5, F6 = F
    return (
        m11 * F1 + m31 * F3 + m41 * F4 + m51 * F5 + m61 * F6,
        m22 * F2 + m32 * F3 + m42 * F4 + m52 * F5 + m62 * F6,
        m33 * F3 + m31 * F1 + m32 * F2 + m53 * F5 + m63 * F6,
        m44 * F4 + m41 * F1 + m42 * F2 + m54 * F5 + m64 * F6,
        m55 * F5 + m51 * F1 + m52 * F2 + m53 * F3 + m54 * F4,
        m66 * F6 + m61 * F1 + m62 * F2 + m63 * F3 + m64 * F4,
    )


@jit_inline
def _lane_mechanics(S: np.ndarray, l: int, shape: Shape, M: Triangle, m: Mechanics) -> tuple[Vector, Vector]:
    """(velocities, forces) of lane l of the lane state S, M its mobility."""
    x1, y1, x2, y2, x3, y3, l12, l13, l23 = shape
    F = _bead_forces(x1, y1, x2, y2, x3, y3, l12, l13, l23, S[lanes.F12, l], S[lanes.F13, l], S[lanes.F23, l], m)
    return _velocities(M, F), F


@jit_inline
def _overlaps(S: np.ndarray, m: Mechanics) -> None:
    """Count the lanes' overlapping beads at this step's start (rows OVERLAP_STEPS, DEEPEST_OVERLAP)."""
    for l in range(S.shape[1]):
        d12, d13, d23 = m.touch12 - S[lanes.L12, l], m.touch13 - S[lanes.L13, l], m.touch23 - S[lanes.L23, l]
        depth = d12 if d12 > d13 else d13  # selects, not max(): the loop vectorizes
        depth = depth if depth > d23 else d23
        S[lanes.OVERLAP_STEPS, l] += 1.0 if depth > 0.0 else 0.0
        deepest = S[lanes.DEEPEST_OVERLAP, l]
        S[lanes.DEEPEST_OVERLAP, l] = depth if depth > deepest else deepest


@jit_inline
def _arm_lengths(S: np.ndarray) -> None:
    """Rows L12, L13, L23 of every lane from its bead positions."""
    for l in range(S.shape[1]):
        dx12, dy12 = S[lanes.X1, l] - S[lanes.X2, l], S[lanes.Y1, l] - S[lanes.Y2, l]
        dx13, dy13 = S[lanes.X1, l] - S[lanes.X3, l], S[lanes.Y1, l] - S[lanes.Y3, l]
        dx23, dy23 = S[lanes.X2, l] - S[lanes.X3, l], S[lanes.Y2, l] - S[lanes.Y3, l]
        S[lanes.L12, l] = math.sqrt(dx12 * dx12 + dy12 * dy12)
        S[lanes.L13, l] = math.sqrt(dx13 * dx13 + dy13 * dy13)
        S[lanes.L23, l] = math.sqrt(dx23 * dx23 + dy23 * dy23)


@jit_inline
def _cholesky(M: Triangle) -> Triangle:
    """The lower Cholesky factor L of M (L L^T = M), column by column; NaN where M is not positive definite.

    The generalized mobility is positive definite in every configuration. Its zeros are kept in the arithmetic:
    the noisy runs were trained with these operations, in this order.
    """
    m11, m21, m22, m31, m32, m33, m41, m42, m43, m44, m51, m52, m53, m54, m55, m61, m62, m63, m64, m65, m66 = M
    l11 = math.sqrt(m11)
    l21 = m21 / l11
    l31 = m31 / l11
    l41 = m41 / l11
    l51 = m51 / l11
    l61 = m61 / l11
    l22 = math.sqrt(m22 - l21 * l21)
    l32 = (m32 - l31 * l21) / l22
    l42 = (m42 - l41 * l21) / l22
    l52 = (m52 - l51 * l21) / l22
    l62 = (m62 - l61 * l21) / l22
    l33 = math.sqrt(m33 - l31 * l31 - l32 * l32)
    l43 = (m43 - l41 * l31 - l42 * l32) / l33
    l53 = (m53 - l51 * l31 - l52 * l32) / l33
    l63 = (m63 - l61 * l31 - l62 * l32) / l33
    l44 = math.sqrt(m44 - l41 * l41 - l42 * l42 - l43 * l43)
    l54 = (m54 - l51 * l41 - l52 * l42 - l53 * l43) / l44
    l64 = (m64 - l61 * l41 - l62 * l42 - l63 * l43) / l44
    l55 = math.sqrt(m55 - l51 * l51 - l52 * l52 - l53 * l53 - l54 * l54)
    l65 = (m65 - l61 * l51 - l62 * l52 - l63 * l53 - l64 * l54) / l55
    l66 = math.sqrt(m66 - l61 * l61 - l62 * l62 - l63 * l63 - l64 * l64 - l65 * l65)
    return (l11, l21, l22, l31, l32, l33, l41, l42, l43, l44, l51, l52, l53, l54, l55, l61, l62, l63, l64, l65, l66)


@jit_inline
def _thermal_displacement(shape: Shape, pairs: Pairs, M: Triangle, xi: Vector, m: Mechanics) -> Vector:
    """A lane's thermal displacement in one step, kT (div M) dt + L xi, xi = sqrt(2 kT dt) times six standard normals.

    Euler-Maruyama for overdamped Langevin dynamics in the plane:
    dr = M F dt + kT (div M) dt + sqrt(2 kT dt) L xi', with M the in-plane 6 x 6
    generalized Rotne-Prager-Yamakawa mobility of the step's start (`_mobility` of `_grpy_pairs`), L its
    Cholesky factor and xi' six standard normals (shared by the lanes of a group: one realization). The Ito
    drift kT (div M) dt, div M the in-plane divergence sum_b d M_ab / d r_b, pushes the beads
    of each pair (i, j) apart: + kT dt dyad_ij (r_i - r_j) on bead i (`biflag.model.hydro`;
    tested against finite differences of the numpy mobility). Without it the stationary
    distribution would not be Boltzmann's. M F dt is the Euler step's (`_euler_lane`).
    """
    x1, y1, x2, y2, x3, y3 = shape[0], shape[1], shape[2], shape[3], shape[4], shape[5]
    l11, l21, l22, l31, l32, l33, l41, l42, l43, l44, l51, l52, l53, l54, l55, l61, l62, l63, l64, l65, l66 = \
        _cholesky(M)
    s1, s2, s3, s4, s5, s6 = xi
    c = m.thermal_energy * m.dt
    d12, d13, d23 = c * pairs[0][1], c * pairs[1][1], c * pairs[2][1]
    return (
        d12 * (x1 - x2) + d13 * (x1 - x3) + l11 * s1,
        d12 * (y1 - y2) + d13 * (y1 - y3) + l21 * s1 + l22 * s2,
        -d12 * (x1 - x2) + d23 * (x2 - x3) + l31 * s1 + l32 * s2 + l33 * s3,
        -d12 * (y1 - y2) + d23 * (y2 - y3) + l41 * s1 + l42 * s2 + l43 * s3 + l44 * s4,
        -d13 * (x1 - x3) - d23 * (x2 - x3) + l51 * s1 + l52 * s2 + l53 * s3 + l54 * s4 + l55 * s5,
        -d13 * (y1 - y3) - d23 * (y2 - y3) + l61 * s1 + l62 * s2 + l63 * s3 + l64 * s4 + l65 * s5 + l66 * s6,
    )


@jit_inline
def _scaled_normals(xi: np.ndarray, m: Mechanics) -> Vector:
    """sqrt(2 kT dt) times a step's six standard normals xi (6,), the same for every lane of the group."""
    return m.kick * xi[0], m.kick * xi[1], m.kick * xi[2], m.kick * xi[3], m.kick * xi[4], m.kick * xi[5]


@jit_inline
def _tapered_shift(S: np.ndarray, weight: float) -> None:
    """Add weight times the body's x displacement since the last call (row X1_BEFORE) to row TAPERED_SHIFT.

    Its own loop: one more row written in the step's lane loop and LLVM no longer
    vectorizes that loop (too many run-time aliasing checks), which doubled its time.
    """
    for l in range(S.shape[1]):
        S[lanes.TAPERED_SHIFT, l] += weight * (S[lanes.X1, l] - S[lanes.X1_BEFORE, l])
        S[lanes.X1_BEFORE, l] = S[lanes.X1, l]


#: The power and the force dipole (`rewards`: one formula each), compiled for the lane loop.
_step_power, _step_dipole = jit_inline(step_power), jit_inline(step_dipole)


@jit_inline
def _euler_lane(S: np.ndarray, l: int, v: Vector, F: Vector, dt: float, weight: float, failed_now: float) -> None:
    """Lane l's sums of this step (power, dipole, each also weighted) and its Euler step x += dt v.

    Selects, not branches, so that the loop over lanes vectorizes. A lane whose velocities
    are not finite records failed_now in row FAILED and stops: it adds nothing more.
    """
    v1x, v1y, v2x, v2y, v3x, v3y = v
    running = S[lanes.FAILED, l] < 0.0
    power = _step_power(F, v)
    power = power if running else 0.0
    S[lanes.POWER, l] += power
    S[lanes.TAPERED_POWER, l] += weight * power
    p = _step_dipole(F, (S[lanes.X1, l], S[lanes.Y1, l], S[lanes.X2, l], S[lanes.Y2, l], S[lanes.X3, l],
                         S[lanes.Y3, l]))
    p = p if running else 0.0
    S[lanes.DIPOLE, l] += p
    S[lanes.TAPERED_DIPOLE, l] += weight * p
    _displace(S, l, (dt * v1x, dt * v1y, dt * v2x, dt * v2y, dt * v3x, dt * v3y), _finite(v), failed_now)


@jit_inline
def _finite(v: Vector) -> bool:
    """Whether the sum of the six components is finite: not if one is NaN or infinite (or all together overflow)."""
    return abs(v[0] + v[1] + v[2] + v[3] + v[4] + v[5]) < math.inf


@jit_inline
def _displace(S: np.ndarray, l: int, d: Vector, finite: bool, failed_now: float) -> None:
    """Move lane l's beads by d unless the lane has stopped; if not finite, it stops now (row FAILED = failed_now)."""
    failed = S[lanes.FAILED, l]
    failed = failed if finite else (failed_now if failed < 0.0 else failed)
    S[lanes.FAILED, l] = failed
    alive = failed < 0.0
    S[lanes.X1, l] = S[lanes.X1, l] + d[0] if alive else S[lanes.X1, l]
    S[lanes.Y1, l] = S[lanes.Y1, l] + d[1] if alive else S[lanes.Y1, l]
    S[lanes.X2, l] = S[lanes.X2, l] + d[2] if alive else S[lanes.X2, l]
    S[lanes.Y2, l] = S[lanes.Y2, l] + d[3] if alive else S[lanes.Y2, l]
    S[lanes.X3, l] = S[lanes.X3, l] + d[4] if alive else S[lanes.X3, l]
    S[lanes.Y3, l] = S[lanes.Y3, l] + d[5] if alive else S[lanes.Y3, l]


@jit
def _advance(
    S: np.ndarray, net: LanePolicies, m: Mechanics, sense: int, nsteps: int, kicks: np.ndarray, weights: np.ndarray,
    rec_pos: np.ndarray, rec_vel: np.ndarray, rec_force: np.ndarray, rec_active: np.ndarray,
) -> None:
    """Advance the swimmer of every lane of S (policies net) nsteps Euler steps.

    Per step: arm lengths, the inputs of sensor `sense` (`sensors.lane_sense`; none: NO_SENSOR), active forces
    from the policy, `_lane_mechanics`, the sums
    of the power sum_i F_i . v_i and of the force dipole p = F_1 . (r_1 - (r_2 + r_3)/2)
    (same definitions as `metrics`), then x += dt v; beside them the sums of p, the
    power and the body's x displacement weighted by weights[step] (the window's taper).
    A lane's sums stop with the lane (from the step after it failed). With kT > 0 the pair
    coefficients are the generalized ones, computed once, the thermal displacement
    (`_thermal_displacement`, from the standard normals kicks[step] (6,)) comes from the step's
    start and is added after the Euler step, and overlaps are counted (`_overlaps`); with kT = 0
    all this is skipped and the step is the paper's, operation for operation. A lane's whole
    noisy step, Cholesky factor included, stays in registers: a lane loop that writes more than
    about ten rows of the state no longer vectorizes (the factor stored in 21 rows and computed
    there cost 40 % of the noisy step). A lane whose velocities (or
    thermal displacements) are not finite records the step in row FAILED and stops moving. If the rec_ arrays have
    rows, lane 0 is recorded at every step (and the loop ends when it fails); its
    mechanics are then computed a second time for the record, because the vectorized
    loop keeps nothing but the lane state. Written as loops over lanes on scalars:
    this is the cost of training.
    """
    w = S.shape[1]
    record = rec_vel.shape[0] > 0
    thermal = m.thermal_energy > 0.0
    dt = m.dt
    for step in range(nsteps):
        failed_now = float(step)
        weight = weights[step]  # a scalar: read inside the lane loops, the array would need aliasing checks there
        _arm_lengths(S)
        sensors.lane_sense(S, sense)
        lane_forces(S, net, m.f_max)
        if record:
            shape = _lane_shape(S, 0)
            pairs = _grpy_pairs(shape, m) if thermal else _rpy_pairs(shape, m)
            v, F = _lane_mechanics(S, 0, shape, _mobility(shape, pairs, m), m)
            for i in range(6):
                rec_pos[step, i // 2, i % 2] = S[lanes.X1 + i, 0]
                rec_vel[step, i // 2, i % 2] = v[i]
                rec_force[step, i // 2, i % 2] = F[i]
            for a in range(3):
                rec_active[step, a] = S[lanes.F12 + a, 0]
        if thermal:
            _overlaps(S, m)
            xi = _scaled_normals(kicks[step], m)
            for l in range(w):  # a loop each, noisy or not: the choice stays out of the vectorized loop
                shape = _lane_shape(S, l)
                pairs = _grpy_pairs(shape, m)
                M = _mobility(shape, pairs, m)
                v, F = _lane_mechanics(S, l, shape, M, m)
                _euler_lane(S, l, v, F, dt, weight, failed_now)
                kick = _thermal_displacement(shape, pairs, M, xi, m)
                _displace(S, l, kick, _finite(kick), failed_now)
        else:
            for l in range(w):
                shape = _lane_shape(S, l)
                v, F = _lane_mechanics(S, l, shape, _mobility(shape, _rpy_pairs(shape, m), m), m)
                _euler_lane(S, l, v, F, dt, weight, failed_now)
        _tapered_shift(S, weight)
        if record and S[lanes.FAILED, 0] >= 0.0:
            return
    if record:
        for i in range(6):
            rec_pos[nsteps, i // 2, i % 2] = S[lanes.X1 + i, 0]


@jit
def _record_run(
    pos: np.ndarray, light: np.ndarray, packed: PackedPolicies, m: Mechanics, sense: int, kicks: np.ndarray,
    rec_pos: np.ndarray, rec_vel: np.ndarray, rec_force: np.ndarray, rec_active: np.ndarray,
) -> int:
    """Integrate one swimmer pos (1, 3, 2) in the light (1, 2) for len(rec_vel) steps in one lane, recording
    everything.

    Returns the step at which it stopped (velocities not finite), -1 if never.
    """
    members = np.zeros(1, dtype=np.int64)
    net = lane_policies(packed, members)
    S = lanes.new_state(pos, light, members, net.n)
    no_weights = np.zeros(rec_vel.shape[0])  # a record keeps no sums: `Integrals.of_trajectory` makes them
    _advance(S, net, m, sense, rec_vel.shape[0], kicks, no_weights, rec_pos, rec_vel, rec_force, rec_active)
    return int(S[lanes.FAILED, 0])


@jit_parallel
def _population_run(
    pos: np.ndarray, light: np.ndarray, packed: PackedPolicies, order: np.ndarray, starts: np.ndarray,
    realization: np.ndarray, kicks: np.ndarray, weights: np.ndarray, m: Mechanics, sense: int, nsteps: int,
    sums: np.ndarray, failed: np.ndarray,
) -> None:
    """Advance every swimmer p (pos[p], its own policy p, in the light light[p]) nsteps, in parallel over groups
    of lanes, sensing with sensor `sense`.

    Group g advances swimmers order[starts[g]:starts[g + 1]] side by side, padded to a
    multiple of _SIMD lanes by repeating its last swimmer; they share the thermal
    realization kicks[realization[g]] (steps, 6). sums[p] gets swimmer p's sums over
    the steps of the power, the dipole, and the dipole, the power and the body's x
    displacement weighted by weights (steps,), and its overlap counts (columns: `_SUM_ROWS`);
    failed[p] is -1, or the step at which it stopped.
    """
    no_record = np.empty((0, 3, 2))
    for g in prange(starts.shape[0] - 1):
        lo, hi = starts[g], starts[g + 1]
        width = (hi - lo + _SIMD - 1) // _SIMD * _SIMD
        members = np.empty(width, dtype=np.int64)
        for l in range(width):
            members[l] = order[min(lo + l, hi - 1)]
        net = lane_policies(packed, members)
        S = lanes.new_state(pos, light, members, net.n)
        _advance(S, net, m, sense, nsteps, kicks[realization[g]], weights, no_record, no_record, no_record,
                 np.empty((0, 3)))
        for l in range(hi - lo):
            p = members[l]
            lanes.store_positions(S, l, pos, p)
            for c in range(len(_SUM_ROWS)):
                sums[p, c] = S[_SUM_ROWS[c], l]
            failed[p] = int(S[lanes.FAILED, l])


#: The lane rows `_population_run` returns per swimmer, by name; _SUM_ROWS are the columns of its `sums`.
_SUMS = {"power": lanes.POWER, "dipole": lanes.DIPOLE, "tapered_power": lanes.TAPERED_POWER,
         "tapered_dipole": lanes.TAPERED_DIPOLE, "tapered_shift": lanes.TAPERED_SHIFT,
         "overlap_steps": lanes.OVERLAP_STEPS, "deepest_overlap": lanes.DEEPEST_OVERLAP}
_SUM_ROWS = tuple(_SUMS.values())

#: A group's lanes are padded to a multiple of the SIMD width LLVM uses for doubles
#: on AVX2 machines (4: 256 bits), which spares the loops most scalar remainders; a
#: group has at most _MAX_LANES: enough to amortize each loop's set-up, few enough
#: that lanes whose networks have fewer nodes than their group's largest waste little.
_SIMD = 4
_MAX_LANES = 16


@jit
def _thermal_displacements(pos: np.ndarray, m: Mechanics, xi: np.ndarray, out: np.ndarray) -> None:
    S = lanes.new_state(pos[None], np.zeros((1, 2)), np.zeros(1, dtype=np.int64), 0)
    _arm_lengths(S)
    shape = _lane_shape(S, 0)
    pairs = _grpy_pairs(shape, m)
    M = _mobility(shape, pairs, m)
    for n in range(xi.shape[0]):
        kick = _thermal_displacement(shape, pairs, M, _scaled_normals(xi[n], m), m)
        for i in range(6):
            out[n, i] = kick[i]


def thermal_displacements(pos: np.ndarray, params: Params, xi: np.ndarray) -> np.ndarray:
    """The thermal part of one Euler-Maruyama step from the frozen shape pos (3, 2), for each row of xi (n, 6).

    Exactly what the time loop adds to M F dt (`_thermal_displacement`): the tests check its
    covariance (2 kT M dt) and its mean (the drift kT div M dt) against the numpy mobility,
    overlapping beads included.
    """
    pos = np.asarray(pos, dtype=float)
    check_distinct(pos, params.radii)
    xi = np.ascontiguousarray(xi, dtype=float)
    out = np.empty((len(xi), 6))
    _thermal_displacements(pos, mechanics(params), xi, out)
    return out


def _lane_groups(
    policies: list[Policy], realization: np.ndarray, threads: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Swimmer order, group starts and each group's thermal realization, for `_population_run`.

    The swimmers of each realization, sorted by network size, are dealt to the threads
    in turn, so every thread gets an equal share of small and large networks (numba
    gives each thread an equal, contiguous range of groups); each share is cut into as
    few groups of at most _MAX_LANES as it takes, of near-equal sizes in whole _SIMD
    units, so a group holds networks of similar size and pads few lanes.
    """
    sizes = np.array([p.n_nodes for p in policies])
    order, starts, group_realization = [], [0], []
    for r in np.unique(realization):
        members = np.flatnonzero(realization == r)
        by_size = members[np.argsort(sizes[members], kind="stable")]
        for t in range(min(threads, len(members))):
            share = by_size[t::threads]
            units = math.ceil(len(share) / _SIMD)
            groups = math.ceil(units * _SIMD / _MAX_LANES)
            for g in range(groups):
                order.extend(share[_SIMD * (units * g // groups) : _SIMD * (units * (g + 1) // groups)])
                starts.append(len(order))
                group_realization.append(r)
    return (np.array(order, dtype=np.int64), np.array(starts, dtype=np.int64),
            np.array(group_realization, dtype=np.int64))


def _kicks(params: Params, kicks: np.ndarray | None, steps: int, seed: int) -> np.ndarray:
    """The thermal realizations (R, >= steps, 6) to use: none at kT = 0, else `kicks` or one drawn from `seed`."""
    if params.kT == 0:
        return np.zeros((1, 0, 6))
    if kicks is None:
        kicks = thermal_kicks([seed], steps)
    kicks = np.asarray(kicks, dtype=float)
    kicks = kicks[None] if kicks.ndim == 2 else kicks
    if kicks.ndim != 3 or kicks.shape[1] < steps or kicks.shape[2] != 6:
        raise ValueError(f"thermal kicks must have shape ([realizations,] >= {steps}, 6), got {kicks.shape}")
    return kicks


def _start(params: Params, pos0: np.ndarray | None, jitter: float, seed: int) -> np.ndarray:
    if pos0 is None:
        pos0 = params.initial_positions(jitter, np.random.default_rng(seed))
    pos0 = np.array(pos0, dtype=float)
    if pos0.shape != (3, 2):
        raise ValueError(f"initial positions must have shape (3, 2), got {pos0.shape}")
    check_start(pos0, params)
    return pos0


def check_start(pos: np.ndarray, params: Params) -> None:
    """Refuse a start the model does not describe: overlapping beads without noise (the paper's Rotne-Prager
    tensor holds only for beads apart), coincident beads under noise (the generalized tensor holds for any
    other shape); and non-finite coordinates."""
    (check_distinct if params.kT > 0 else check_no_overlap)(pos, params.radii)


def _failure(pos: np.ndarray, radii: np.ndarray, step: int, who: str = "") -> FloatingPointError:
    """The error of a swimmer that stopped at `step` with beads at pos (3, 2): two at one point, or not finite."""
    try:
        check_distinct(pos, radii)
    except ValueError as e:
        return FloatingPointError(f"{who}{e} at step {step}")
    return FloatingPointError(f"{who}bead velocities became NaN or infinite at step {step}")


def _check_steps(steps: int) -> None:
    if steps < 1:
        raise ValueError(f"number of steps must be positive, got {steps}")


def _sensing(policies: list[Policy], sensor: str | None, light: np.ndarray | None) -> tuple[int, np.ndarray]:
    """`sensors.lane_sense`'s code of `sensor` and the light directions (swimmers, 2) (zeros: none).

    ValueError if the sensor has no light to sense, or a network does not read exactly its inputs (an unsensed
    network: the arm lengths).
    """
    s = sensors.sensor(sensor)
    if s is not None and light is None:
        raise ValueError(f"sensor {sensor!r} senses the light: give its direction (light)")
    inputs = sensors.inputs(sensor)
    for i, p in enumerate(policies):
        if p.kind == NETWORK and p.inputs != inputs:
            raise ValueError(f"policy {i} reads {p.inputs} inputs, sensor {sensor!r} gives it {inputs}")
    d = np.zeros((len(policies), 2)) if light is None else sensors.unit_light(light, len(policies))
    return (sensors.NO_SENSOR if s is None else s.code), d


def simulate(
    policy: Policy, params: Params, steps: int, pos0: np.ndarray | None = None, jitter: float = 0.0, seed: int = 0,
    kicks: np.ndarray | None = None, sensor: str | None = None, light: np.ndarray | None = None,
) -> Trajectory:
    """Simulate one swimmer and record its whole trajectory.

    Args:
        policy: the active-force policy.
        params: swimmer parameters (params.kT > 0: with thermal noise).
        steps: number of Euler steps.
        pos0: initial positions (3, 2); default the paper's initial shape.
        jitter: std of Gaussian jitter added to pos0's default (ignored if pos0 is given).
        seed: seed of that jitter and, unless `kicks` is given, of the thermal noise.
        kicks: the thermal realization, standard normals (>= steps, 6) (default `thermal_kicks([seed], steps)`).
        sensor: the name of the sensor whose inputs the network reads after the arm lengths (`biflag.model.sensors`).
        light: the unit vector d (2,) toward the light, which the sensor senses.
    """
    _check_steps(steps)
    pos = _start(params, pos0, jitter, seed)[None]
    sense, d = _sensing([policy], sensor, light)
    rec = np.empty((steps + 1, 3, 2)), np.empty((steps, 3, 2)), np.empty((steps, 3, 2)), np.empty((steps, 3))
    failed = _record_run(pos, d, pack([policy]), mechanics(params), sense, _kicks(params, kicks, steps, seed)[0],
                         *rec)
    if failed >= 0:
        raise _failure(rec[0][failed], params.radii, failed)
    return Trajectory(params, *rec)


def population_integrals(
    policies: list[Policy], params: Params, pos0: np.ndarray, steps: int, threads: int | None = None,
    kicks: np.ndarray | None = None, realization: np.ndarray | None = None, sensor: str | None = None,
    light: np.ndarray | None = None,
) -> Integrals:
    """What every swimmer, each driven by its own policy, integrates over `steps` steps, in one parallel call.

    Args:
        policies: one policy per swimmer.
        params: swimmer parameters (shared; params.kT > 0: with thermal noise).
        pos0: initial positions, (3, 2) shared by all swimmers or (len(policies), 3, 2).
        steps: Euler steps per swimmer.
        threads: numba threads (None: leave the current setting).
        kicks: with kT > 0, the thermal realizations: standard normals (>= steps, 6), shared by
            every swimmer, or (R, >= steps, 6) with `realization` (default all 0) picking each
            swimmer's (default: `thermal_kicks([0], steps)` for all).
        realization: per swimmer, the index of its realization in kicks.
        sensor: the name of the sensor whose inputs every network reads after the arm lengths
            (`biflag.model.sensors`; None: the arm lengths alone).
        light: the unit vector d toward the light, (2,) shared or (len(policies), 2): what the sensor senses, and
            what the Integrals carry (for the reward `toward`; also without a sensor).
    """
    _check_steps(steps)
    pos0 = np.asarray(pos0, dtype=float)
    pos = np.array(np.broadcast_to(pos0, (len(policies), 3, 2)))
    for p in pos0.reshape(-1, 3, 2):
        check_start(p, params)
    sums = np.zeros((len(policies), len(_SUM_ROWS)))
    failed = np.empty(len(policies), dtype=np.int64)
    if threads is not None:
        set_threads(threads)
    kicks = _kicks(params, kicks, steps, 0)
    sense, d = _sensing(policies, sensor, light)
    realization = np.zeros(len(policies), dtype=np.int64) if realization is None else np.asarray(realization)
    if realization.shape != (len(policies),) or not np.all((0 <= realization) & (realization < len(kicks))):
        raise ValueError(f"realization must give each of the {len(policies)} swimmers one of {len(kicks)} kicks")
    order, starts, group_realization = _lane_groups(policies, realization, numba.get_num_threads())
    _population_run(pos, d, pack(policies), order, starts, group_realization, kicks, taper(steps), mechanics(params),
                    sense, steps, sums, failed)
    if (bad := np.flatnonzero(failed >= 0)).size:
        raise _failure(pos[bad[0]], params.radii, failed[bad[0]], f"swimmer {bad[0]}: ")
    total = dict(zip(_SUMS, sums.T))
    thermal = params.kT > 0
    start = np.broadcast_to(pos0, pos.shape)
    return Integrals(
        params=params, steps=steps, displacement=pos[:, 0, 0] - start[:, 0, 0], lateral=pos[:, 0, 1] - start[:, 0, 1],
        work=total["power"] * params.dt, dipole=total["dipole"] * params.dt,
        tapered_work=total["tapered_power"] * params.dt, tapered_dipole=total["tapered_dipole"] * params.dt,
        tapered_displacement=total["tapered_shift"],
        overlap_steps=total["overlap_steps"].astype(np.int64) if thermal else None,
        deepest_overlap=total["deepest_overlap"] if thermal else None, light=None if light is None else d,
    )
