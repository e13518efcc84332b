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

import numba
import numpy as np

from biflag._jit import jit, jit_inline, jit_parallel, prange, set_threads
from biflag.hydro import check_no_overlap, pair_mobility
from biflag.params import Params
from biflag.policies import FORCE_ROW, NODE_ROW, Policy, lane_forces, lane_policies, pack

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


#: Rows of a lane state: positions x0, y0, x1, y1, x2, y2, the step at which the lane
#: failed (-1 while it has not), then the policy's lane buffer (`policies.lane_forces`).
#: One array for everything the time loop touches: with several, LLVM would need more
#: run-time aliasing checks than it allows and not vectorize the loop.
_FAILED = 6
_BUF = 7


@jit_inline
def _mechanics_constants(c: np.ndarray) -> tuple:
    """The constants of `_mechanics` from `kernel_constants`, as a tuple of scalars (hoisted out of the loops)."""
    eta = c[3]
    return (
        eta, c[4], c[5], c[7], c[8], c[9], c[10], c[11], c[12],
        c[0] ** 2 + c[1] ** 2, c[0] ** 2 + c[2] ** 2, c[1] ** 2 + c[2] ** 2,
        1.0 / (6.0 * math.pi * eta * c[0]), 1.0 / (6.0 * math.pi * eta * c[1]), 1.0 / (6.0 * math.pi * eta * c[2]),
    )


@jit_inline
def _mechanics(
    x0: float, y0: float, x1: float, y1: float, x2: float, y2: float,
    l01: float, l02: float, l12: float, fa01: float, fa02: float, fa12: float, m: tuple,
) -> tuple[float, float, float, float, float, float, float, float, float, float, float, float]:
    """Bead velocities and forces of one swimmer at these positions, arm lengths and active forces.

    Bead forces F_i = sum_j f_ij r_hat_ij, velocities v = M F with the Rotne-Prager
    blocks (whose pair separations are the arm vectors); m from `_mechanics_constants`.
    Returns (v0x, v0y, v1x, v1y, v2x, v2y, F0x, F0y, F1x, F1y, F2x, F2y).
    """
    eta, f_max, k = m[0], m[1], m[2]
    dx01, dy01 = x0 - x1, y0 - y1
    dx02, dy02 = x0 - x2, y0 - y2
    dx12, dy12 = x1 - x2, y1 - y2
    i01, i02, i12 = 1.0 / l01, 1.0 / l02, 1.0 / l12
    g01 = _arm_force(fa01, l01, f_max, k, m[3], m[4]) * i01
    g02 = _arm_force(fa02, l02, f_max, k, m[5], m[6]) * i02
    g12 = _arm_force(fa12, l12, f_max, k, m[7], m[8]) * i12
    F0x, F0y = g01 * dx01 + g02 * dx02, g01 * dy01 + g02 * dy02
    F1x, F1y = -g01 * dx01 + g12 * dx12, -g01 * dy01 + g12 * dy12
    F2x, F2y = -g02 * dx02 - g12 * dx12, -g02 * dy02 - g12 * dy12
    axx, axy, ayy = pair_mobility(dx01, dy01, i01, m[9], eta)
    bxx, bxy, byy = pair_mobility(dx02, dy02, i02, m[10], eta)
    cxx, cxy, cyy = pair_mobility(dx12, dy12, i12, m[11], eta)
    mu0, mu1, mu2 = m[12], m[13], m[14]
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
def _lane_mechanics(S: np.ndarray, l: int, m: tuple) -> tuple:
    """`_mechanics` of lane l of the lane state S (arm lengths and active forces from its buffer)."""
    f = _BUF + FORCE_ROW
    return _mechanics(
        S[0, l], S[1, l], S[2, l], S[3, l], S[4, l], S[5, l],
        S[_BUF, l], S[_BUF + 1, l], S[_BUF + 2, l], S[f, l], S[f + 1, l], S[f + 2, l], m,
    )


@jit
def _advance(
    S: np.ndarray, net: tuple, c: np.ndarray, nsteps: int,
    rec_pos: np.ndarray, rec_vel: np.ndarray, rec_force: np.ndarray, rec_active: np.ndarray,
) -> None:
    """Advance the swimmer of every lane (state S, policies net from `lane_policies`) nsteps Euler steps.

    Per step: arm lengths, active forces from the policy, `_mechanics`, then x += dt v.
    A lane whose velocities are not finite records the step in row _FAILED and stops
    moving. If the rec_ arrays have rows, lane 0 is recorded at every step (and the
    loop ends when it fails); its mechanics are then computed a second time for the
    record, because the vectorized loop keeps nothing but positions. Written as loops
    over lanes on scalars: this is the cost of training.
    """
    w = S.shape[1]
    record = rec_vel.shape[0] > 0
    buf = S[_BUF:]
    m = _mechanics_constants(c)
    f_max, dt = c[4], c[6]
    for step in range(nsteps):
        failed_now = float(step)
        for l in range(w):
            dx01, dy01 = S[0, l] - S[2, l], S[1, l] - S[3, l]
            dx02, dy02 = S[0, l] - S[4, l], S[1, l] - S[5, l]
            dx12, dy12 = S[2, l] - S[4, l], S[3, l] - S[5, l]
            S[_BUF, l] = math.sqrt(dx01 * dx01 + dy01 * dy01)
            S[_BUF + 1, l] = math.sqrt(dx02 * dx02 + dy02 * dy02)
            S[_BUF + 2, l] = math.sqrt(dx12 * dx12 + dy12 * dy12)
        lane_forces(buf, net, f_max)
        if record:
            s = _lane_mechanics(S, 0, m)
            for b in range(3):
                for d in range(2):
                    rec_pos[step, b, d] = S[2 * b + d, 0]
                    rec_vel[step, b, d] = s[2 * b + d]
                    rec_force[step, b, d] = s[6 + 2 * b + d]
            for a in range(3):
                rec_active[step, a] = S[_BUF + FORCE_ROW + a, 0]
        for l in range(w):
            s = _lane_mechanics(S, l, m)
            v0x, v0y, v1x, v1y, v2x, v2y = s[0], s[1], s[2], s[3], s[4], s[5]
            # selects, not branches, so that the loop vectorizes
            failed = S[_FAILED, l]
            finite = abs(v0x + v0y + v1x + v1y + v2x + v2y) < math.inf
            failed = failed if finite else (failed_now if failed < 0.0 else failed)
            S[_FAILED, l] = failed
            alive = failed < 0.0
            S[0, l] = S[0, l] + dt * v0x if alive else S[0, l]
            S[1, l] = S[1, l] + dt * v0y if alive else S[1, l]
            S[2, l] = S[2, l] + dt * v1x if alive else S[2, l]
            S[3, l] = S[3, l] + dt * v1y if alive else S[3, l]
            S[4, l] = S[4, l] + dt * v2x if alive else S[4, l]
            S[5, l] = S[5, l] + dt * v2y if alive else S[5, l]
        if record and S[_FAILED, 0] >= 0.0:
            return
    if record:
        for b in range(3):
            for d in range(2):
                rec_pos[nsteps, b, d] = S[2 * b + d, 0]


@jit_inline
def _lane_state(pos: np.ndarray, members: np.ndarray, n: int) -> np.ndarray:
    """Lane state of swimmers pos[members[l]], not failed, with a buffer for networks of n nodes."""
    S = np.zeros((_BUF + NODE_ROW + n, members.shape[0]))
    for l in range(members.shape[0]):
        for b in range(3):
            S[2 * b, l] = pos[members[l], b, 0]
            S[2 * b + 1, l] = pos[members[l], b, 1]
        S[_FAILED, l] = -1.0
    return S


@jit
def _record_run(
    pos: np.ndarray, kinds: np.ndarray, ints: np.ndarray, int_off: np.ndarray, floats: np.ndarray,
    float_off: np.ndarray, c: np.ndarray,
    rec_pos: np.ndarray, rec_vel: np.ndarray, rec_force: np.ndarray, rec_active: np.ndarray,
) -> int:
    """Integrate one swimmer pos (1, 3, 2) for len(rec_vel) steps in one lane, recording everything.

    Returns -1, or the first step whose velocities are not finite.
    """
    members = np.zeros(1, dtype=np.int64)
    net = lane_policies(kinds, ints, int_off, floats, float_off, members)
    S = _lane_state(pos, members, net[0])
    _advance(S, net, c, rec_vel.shape[0],
             rec_pos, rec_vel, rec_force, rec_active)
    return int(S[_FAILED, 0])


@jit_parallel
def _population_run(
    pos: np.ndarray, kinds: np.ndarray, ints: np.ndarray, int_off: np.ndarray, floats: np.ndarray,
    float_off: np.ndarray, order: np.ndarray, starts: np.ndarray, c: np.ndarray, nsteps: int, failed: np.ndarray,
) -> None:
    """Advance every swimmer p (pos[p], its own policy p) nsteps, in parallel over groups of lanes.

    Group g advances swimmers order[starts[g]:starts[g + 1]] side by side, padded to a
    multiple of _SIMD lanes by repeating its last swimmer. failed[p] is -1, or the
    step at which swimmer p's velocities stopped being finite.
    """
    no_record = np.empty((0, 3, 2))
    for g in prange(starts.shape[0] - 1):
        lo, hi = starts[g], starts[g + 1]
        lanes = (hi - lo + _SIMD - 1) // _SIMD * _SIMD
        members = np.empty(lanes, dtype=np.int64)
        for l in range(lanes):
            members[l] = order[min(lo + l, hi - 1)]
        net = lane_policies(kinds, ints, int_off, floats, float_off, members)
        S = _lane_state(pos, members, net[0])
        _advance(S, net, c, nsteps,
                 no_record, no_record, no_record, np.empty((0, 3)))
        for l in range(hi - lo):
            p = members[l]
            for b in range(3):
                pos[p, b, 0] = S[2 * b, l]
                pos[p, b, 1] = S[2 * b + 1, l]
            failed[p] = int(S[_FAILED, l])


#: A group's lanes are padded to a multiple of the SIMD width LLVM uses for doubles
#: on AVX2 machines (4: 256 bits), which spares the loops most scalar remainders; a
#: group has at most _MAX_LANES: enough to amortize each loop's set-up, few enough
#: that lanes whose networks have fewer nodes than their group's largest waste little.
_SIMD = 4
_MAX_LANES = 16


def _lane_groups(policies: list[Policy], threads: int) -> tuple[np.ndarray, np.ndarray]:
    """Swimmer order and group starts for `_population_run`.

    Swimmers sorted by network size are dealt to the threads in turn, so every thread
    gets an equal share of small and large networks (numba gives each thread an
    equal, contiguous range of groups); each share is cut into as few groups of at
    most _MAX_LANES as it takes, of near-equal sizes in whole _SIMD units, so a group
    holds networks of similar size and pads few lanes.
    """
    by_size = np.argsort([p.n_nodes for p in policies], kind="stable")
    order, starts = [], [0]
    for t in range(min(threads, len(policies))):
        share = by_size[t::threads]
        units = math.ceil(len(share) / _SIMD)
        groups = math.ceil(units * _SIMD / _MAX_LANES)
        for g in range(groups):
            order.extend(share[_SIMD * (units * g // groups) : _SIMD * (units * (g + 1) // groups)])
            starts.append(len(order))
    return np.array(order, dtype=np.int64), np.array(starts, dtype=np.int64)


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
    p = pack([policy])
    failed = _record_run(pos, p.kinds, p.ints, p.int_offsets, p.floats, p.float_offsets, kernel_constants(params), *rec)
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
    order, starts = _lane_groups(policies, numba.get_num_threads())
    _population_run(
        pos, packed.kinds, packed.ints, packed.int_offsets, packed.floats, packed.float_offsets,
        order, starts, kernel_constants(params), steps, failed,
    )
    bad = np.flatnonzero(failed >= 0)
    if bad.size:
        raise FloatingPointError(f"swimmer {bad[0]}: bead velocities became NaN or infinite at step {failed[bad[0]]}")
    return pos[:, 0, 0] - np.broadcast_to(pos0, pos.shape)[:, 0, 0]
