"""The three-bead swimmer: arm forces, Euler time loop, one swimmer or a whole population.

Sign convention (paper Sec. 2 text; its eqs. 1-2 carry the opposite sign): a positive
arm force extends the arm. Arm a = (i, j) with unit vector r_hat_ij = (r_i - r_j)/l_ij
puts +f r_hat_ij on bead i and -f r_hat_ij on bead j, so the swimmer is force- and
torque-free by construction. The restoring force -k (l - l_max) above l_max and
-k (l - l_min) below l_min pushes the arm back into [l_min, l_max]; against a held
|f^a| = f_max it settles at l_max + f_max/k or l_min - f_max/k (= +-1 R_f here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from biflag._jit import jit, jit_inline, jit_parallel, prange, set_threads
from biflag.hydro import check_no_overlap, pair_mobility
from biflag.params import Params
from biflag.policies import Policy, active_forces, pack

#: Bead pairs of the arms 12, 13, 23 (0-based bead indices).
ARMS = np.array([[0, 1], [0, 2], [1, 2]], dtype=np.int64)


def kernel_constants(params: Params) -> np.ndarray:
    """Pack the parameters the time loop needs: radii(3), eta, f_max, k, dt, (l_min, l_max) x 3."""
    return np.concatenate(
        [params.radii, [params.eta, params.f_max, params.k, params.dt], params.arm_limits.ravel()]
    )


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
def _step(
    pos: np.ndarray, p: int, kind: int, ints: np.ndarray, i0: int, floats: np.ndarray, f0: int,
    c: np.ndarray, buf: np.ndarray, fa: np.ndarray,
) -> tuple[float, float, float, float, float, float, float, float, float, float, float, float]:
    """Velocities and forces of swimmer p (positions pos[p], shape (3, 2)) under its policy.

    Arm vectors r_ij and lengths, active forces from the policy (into fa), bead forces
    F_i = sum_j f_ij r_hat_ij, velocities v = M F with the Rotne-Prager blocks (whose
    pair separations are the arm vectors). Written in scalars: this is the cost of
    training. Returns (v0x, v0y, v1x, v1y, v2x, v2y, F0x, F0y, F1x, F1y, F2x, F2y).
    """
    eta, f_max, k = c[3], c[4], c[5]
    x0, y0, x1, y1, x2, y2 = pos[p, 0, 0], pos[p, 0, 1], pos[p, 1, 0], pos[p, 1, 1], pos[p, 2, 0], pos[p, 2, 1]
    dx01, dy01 = x0 - x1, y0 - y1
    dx02, dy02 = x0 - x2, y0 - y2
    dx12, dy12 = x1 - x2, y1 - y2
    l01 = math.sqrt(dx01 * dx01 + dy01 * dy01)
    l02 = math.sqrt(dx02 * dx02 + dy02 * dy02)
    l12 = math.sqrt(dx12 * dx12 + dy12 * dy12)
    i01, i02, i12 = 1.0 / l01, 1.0 / l02, 1.0 / l12
    active_forces(kind, ints, i0, floats, f0, f_max, l01, l02, l12, buf, fa)
    g01 = _arm_force(fa[0], l01, f_max, k, c[7], c[8]) * i01
    g02 = _arm_force(fa[1], l02, f_max, k, c[9], c[10]) * i02
    g12 = _arm_force(fa[2], l12, f_max, k, c[11], c[12]) * i12
    F0x, F0y = g01 * dx01 + g02 * dx02, g01 * dy01 + g02 * dy02
    F1x, F1y = -g01 * dx01 + g12 * dx12, -g01 * dy01 + g12 * dy12
    F2x, F2y = -g02 * dx02 - g12 * dx12, -g02 * dy02 - g12 * dy12
    axx, axy, ayy = pair_mobility(dx01, dy01, i01, c[0] ** 2 + c[1] ** 2, eta)
    bxx, bxy, byy = pair_mobility(dx02, dy02, i02, c[0] ** 2 + c[2] ** 2, eta)
    cxx, cxy, cyy = pair_mobility(dx12, dy12, i12, c[1] ** 2 + c[2] ** 2, eta)
    mu0 = 1.0 / (6.0 * math.pi * eta * c[0])
    mu1 = 1.0 / (6.0 * math.pi * eta * c[1])
    mu2 = 1.0 / (6.0 * math.pi * eta * c[2])
    return (
        mu0 * F0x + axx * F1x + axy * F1y + bxx * F2x + bxy * F2y,
        mu0 * F0y + axy * F1x + ayy * F1y + bxy * F2x + byy * F2y,
        mu1 * F1x + axx * F0x + axy * F0y + cxx * F2x + cxy * F2y,
        mu1 * F1y + axy * F0x + ayy * F0y + cxy * F2x + cyy * F2y,
        mu2 * F2x + bxx * F0x + bxy * F0y + cxx * F1x + cxy * F1y,
        mu2 * F2y + bxy * F0x + byy * F0y + cxy * F1x + cyy * F1y,
        F0x, F0y, F1x, F1y, F2x, F2y,
    )


@jit_inline
def _move(pos: np.ndarray, p: int, dt: float, s: tuple) -> bool:
    """Euler step pos[p] += dt v with v = s[0:6]; False (and no move) if v is not finite."""
    if not math.isfinite(s[0] + s[1] + s[2] + s[3] + s[4] + s[5]):
        return False
    for b in range(3):
        pos[p, b, 0] += dt * s[2 * b]
        pos[p, b, 1] += dt * s[2 * b + 1]
    return True


@jit
def _record_run(
    pos: np.ndarray, kind: int, ints: np.ndarray, floats: np.ndarray, c: np.ndarray, buf: np.ndarray,
    rec_pos: np.ndarray, rec_vel: np.ndarray, rec_force: np.ndarray, rec_active: np.ndarray,
) -> int:
    """Integrate one swimmer pos (1, 3, 2) for len(rec_vel) steps, recording everything.

    Returns -1, or the first step whose velocities are not finite.
    """
    nsteps = rec_vel.shape[0]
    for n in range(nsteps):
        rec_pos[n] = pos[0]
        s = _step(pos, 0, kind, ints, 0, floats, 0, c, buf, rec_active[n])
        for b in range(3):
            for d in range(2):
                rec_vel[n, b, d] = s[2 * b + d]
                rec_force[n, b, d] = s[6 + 2 * b + d]
        if not _move(pos, 0, c[6], s):
            return n
    rec_pos[nsteps] = pos[0]
    return -1


#: Swimmers one thread advances in lockstep. A step is one long chain of dependent
#: operations (sqrt, division, tanh); interleaving independent swimmers lets the CPU
#: overlap their chains.
_GROUP = 4


@jit_parallel
def _population_run(
    pos: np.ndarray, kinds: np.ndarray, ints: np.ndarray, int_off: np.ndarray, floats: np.ndarray,
    float_off: np.ndarray, buffer_size: int, c: np.ndarray, nsteps: int, failed: np.ndarray,
) -> None:
    """Advance every swimmer p (pos[p], its own policy p) for nsteps, in parallel over groups.

    failed[p] is -1, or the step at which swimmer p's velocities stopped being finite.
    """
    n_swimmers = pos.shape[0]
    for g in prange((n_swimmers + _GROUP - 1) // _GROUP):
        lo = g * _GROUP
        hi = min(lo + _GROUP, n_swimmers)
        buf = np.empty((_GROUP, buffer_size))
        fa = np.empty((_GROUP, 3))
        for p in range(lo, hi):
            failed[p] = -1
        for n in range(nsteps):
            for p in range(lo, hi):
                if failed[p] < 0:
                    s = _step(pos, p, kinds[p], ints, int_off[p], floats, float_off[p], c, buf[p - lo], fa[p - lo])
                    if not _move(pos, p, c[6], s):
                        failed[p] = n


@dataclass(frozen=True)
class Trajectory:
    """A simulated stroke: state at every step n = 0..steps (positions) or n = 0..steps-1 (the rest)."""

    params: Params
    positions: np.ndarray  # (steps + 1, 3, 2)
    velocities: np.ndarray  # (steps, 3, 2), from positions[n]
    forces: np.ndarray  # (steps, 3, 2) total bead forces F_i
    active: np.ndarray  # (steps, 3) active arm forces f12, f13, f23

    @property
    def steps(self) -> int:
        return len(self.velocities)

    @property
    def time(self) -> np.ndarray:
        """Times of positions[n]."""
        return np.arange(self.steps + 1) * self.params.dt

    @property
    def arm_lengths(self) -> np.ndarray:
        """l12, l13, l23 at every recorded position, shape (steps + 1, 3)."""
        d = self.positions[:, ARMS[:, 0]] - self.positions[:, ARMS[:, 1]]
        return np.linalg.norm(d, axis=-1)


def _start(params: Params, pos0: np.ndarray | None, noise: float, seed: int) -> np.ndarray:
    if pos0 is None:
        pos0 = params.initial_positions(noise, np.random.default_rng(seed))
    pos0 = np.array(pos0, dtype=float)
    if pos0.shape != (3, 2):
        raise ValueError(f"initial positions must have shape (3, 2), got {pos0.shape}")
    check_no_overlap(pos0, params.radii)
    return pos0


def _check_steps(steps: int) -> None:
    if steps < 1:
        raise ValueError(f"number of steps must be positive, got {steps}")


def simulate(
    policy: Policy, params: Params, steps: int, pos0: np.ndarray | None = None, noise: float = 0.0, seed: int = 0
) -> Trajectory:
    """Simulate one swimmer and record its whole trajectory.

    Args:
        policy: the active-force policy.
        params: swimmer parameters.
        steps: number of Euler steps.
        pos0: initial positions (3, 2); default the paper's initial shape.
        noise: std of Gaussian noise added to pos0's default (ignored if pos0 is given).
        seed: seed of that noise.
    """
    _check_steps(steps)
    pos = _start(params, pos0, noise, seed)[None]
    rec = np.empty((steps + 1, 3, 2)), np.empty((steps, 3, 2)), np.empty((steps, 3, 2)), np.empty((steps, 3))
    failed = _record_run(
        pos, policy.kind, policy.ints, policy.floats, kernel_constants(params), np.empty(policy.buffer_size), *rec
    )
    if failed >= 0:
        raise FloatingPointError(f"bead velocities became NaN or infinite at step {failed}")
    return Trajectory(params, *rec)


def population_displacements(
    policies: list[Policy], params: Params, pos0: np.ndarray, steps: int, threads: int | None = None
) -> np.ndarray:
    """x1(T_T) - x1(0) of every swimmer, each driven by its own policy, in one parallel call.

    Args:
        policies: one policy per swimmer.
        params: swimmer parameters (shared).
        pos0: initial positions, (3, 2) shared by all swimmers or (len(policies), 3, 2).
        steps: Euler steps per swimmer.
        threads: numba threads (None: leave the current setting).
    """
    _check_steps(steps)
    pos0 = np.asarray(pos0, dtype=float)
    pos = np.array(np.broadcast_to(pos0, (len(policies), 3, 2)))
    for p in pos0.reshape(-1, 3, 2):
        check_no_overlap(p, params.radii)
    packed = pack(policies)
    failed = np.empty(len(policies), dtype=np.int64)
    if threads is not None:
        set_threads(threads)
    _population_run(
        pos, packed.kinds, packed.ints, packed.int_offsets, packed.floats, packed.float_offsets,
        packed.buffer_size, kernel_constants(params), steps, failed,
    )
    bad = np.flatnonzero(failed >= 0)
    if bad.size:
        raise FloatingPointError(f"swimmer {bad[0]}: bead velocities became NaN or infinite at step {failed[bad[0]]}")
    return pos[:, 0, 0] - np.broadcast_to(pos0, pos.shape)[:, 0, 0]
