"""The three-bead swimmer: arm forces, Euler time loop, one swimmer or a whole population.

Sign convention (paper Sec. 2 text; its eqs. 1-2 carry the opposite sign): a positive
arm force extends the arm. Arm ij with unit vector r_hat_ij = (r_i - r_j)/l_ij puts
+f r_hat_ij on bead i and -f r_hat_ij on bead j, so the swimmer is force- and
torque-free by construction. The restoring force -k (l - l_max) above l_max and
-k (l - l_min) below l_min pushes the arm back into [l_min, l_max]; against a held
|f^a| = f_max it settles at l_max + f_max/k or l_min - f_max/k (= +-1 R_f here).

One step (`_advance`): arm lengths, active forces from the policy, bead forces
(`_bead_forces`: the place for a new force term), velocities v = M F (`_velocities`),
x += dt v. Beads are numbered as in the paper: 1 is the body, 2 and 3 the flagella.
The lane layout is `biflag.lanes`'; `reference.py` has the same step written plainly.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from biflag import lanes
from biflag._jit import jit, jit_inline, jit_parallel, prange, set_threads
from biflag.hydro import check_no_overlap, pair_mobility
from biflag.params import Params
from biflag.policies import LanePolicies, PackedPolicies, Policy, lane_forces, lane_policies, pack
from biflag.rewards import Integrals
from biflag.trajectory import Trajectory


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
    a2_12: float  # R_1^2 + R_2^2, of the Rotne-Prager pair block 12
    a2_13: float
    a2_23: float
    mu1: float  # self mobility 1/(6 pi eta R_1)
    mu2: float
    mu3: float


def mechanics(params: Params) -> Mechanics:
    """The step's constants of these parameters."""
    (r1, r2, r3), lim = params.radii, params.arm_limits
    eta = params.eta
    return Mechanics(
        eta, params.f_max, params.k, params.dt, *lim.ravel(),
        r1 * r1 + r2 * r2, r1 * r1 + r3 * r3, r2 * r2 + r3 * r3,
        1.0 / (6.0 * math.pi * eta * r1), 1.0 / (6.0 * math.pi * eta * r2), 1.0 / (6.0 * math.pi * eta * r3),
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
def _bead_forces(
    x1: float, y1: float, x2: float, y2: float, x3: float, y3: float,
    l12: float, l13: float, l23: float, f12: float, f13: float, f23: float, m: Mechanics,
) -> tuple[float, float, float, float, float, float]:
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
def _velocities(
    x1: float, y1: float, x2: float, y2: float, x3: float, y3: float, l12: float, l13: float, l23: float,
    F: tuple[float, float, float, float, float, float], m: Mechanics,
) -> tuple[float, float, float, float, float, float]:
    """Bead velocities v = M F with the Rotne-Prager blocks (whose pair separations are the arm vectors)."""
    F1x, F1y, F2x, F2y, F3x, F3y = F
    axx, axy, ayy = pair_mobility(x1 - x2, y1 - y2, 1.0 / l12, m.a2_12, m.eta)
    bxx, bxy, byy = pair_mobility(x1 - x3, y1 - y3, 1.0 / l13, m.a2_13, m.eta)
    cxx, cxy, cyy = pair_mobility(x2 - x3, y2 - y3, 1.0 / l23, m.a2_23, m.eta)
    return (
        m.mu1 * F1x + axx * F2x + axy * F2y + bxx * F3x + bxy * F3y,
        m.mu1 * F1y + axy * F2x + ayy * F2y + bxy * F3x + byy * F3y,
        m.mu2 * F2x + axx * F1x + axy * F1y + cxx * F3x + cxy * F3y,
        m.mu2 * F2y + axy * F1x + ayy * F1y + cxy * F3x + cyy * F3y,
        m.mu3 * F3x + bxx * F1x + bxy * F1y + cxx * F2x + cxy * F2y,
        m.mu3 * F3y + bxy * F1x + byy * F1y + cxy * F2x + cyy * F2y,
    )


@jit_inline
def _lane_mechanics(S: np.ndarray, l: int, m: Mechanics) -> tuple:
    """(velocities, forces) of lane l of the lane state S, each a 6-tuple (x1, y1, x2, y2, x3, y3 order)."""
    x1, y1, x2, y2, x3, y3 = S[lanes.X1, l], S[lanes.Y1, l], S[lanes.X2, l], S[lanes.Y2, l], S[lanes.X3, l], S[
        lanes.Y3, l]
    l12, l13, l23 = S[lanes.L12, l], S[lanes.L13, l], S[lanes.L23, l]
    F = _bead_forces(x1, y1, x2, y2, x3, y3, l12, l13, l23, S[lanes.F12, l], S[lanes.F13, l], S[lanes.F23, l], m)
    return _velocities(x1, y1, x2, y2, x3, y3, l12, l13, l23, F, m), F


@jit
def _advance(
    S: np.ndarray, net: LanePolicies, m: Mechanics, nsteps: int,
    rec_pos: np.ndarray, rec_vel: np.ndarray, rec_force: np.ndarray, rec_active: np.ndarray,
) -> None:
    """Advance the swimmer of every lane of S (policies net) nsteps Euler steps.

    Per step: arm lengths, active forces from the policy, `_lane_mechanics`, the sums
    of the power sum_i F_i . v_i and the force dipole p = F_1 . (r_1 - (r_2 + r_3)/2)
    (same definitions as `metrics`), then x += dt v. A lane whose velocities are not
    finite records the step in row FAILED and stops moving. If the rec_ arrays have
    rows, lane 0 is recorded at every step (and the loop ends when it fails); its
    mechanics are then computed a second time for the record, because the vectorized
    loop keeps nothing but the lane state. Written as loops over lanes on scalars:
    this is the cost of training.
    """
    w = S.shape[1]
    record = rec_vel.shape[0] > 0
    dt = m.dt
    for step in range(nsteps):
        failed_now = float(step)
        for l in range(w):
            dx12, dy12 = S[lanes.X1, l] - S[lanes.X2, l], S[lanes.Y1, l] - S[lanes.Y2, l]
            dx13, dy13 = S[lanes.X1, l] - S[lanes.X3, l], S[lanes.Y1, l] - S[lanes.Y3, l]
            dx23, dy23 = S[lanes.X2, l] - S[lanes.X3, l], S[lanes.Y2, l] - S[lanes.Y3, l]
            S[lanes.L12, l] = math.sqrt(dx12 * dx12 + dy12 * dy12)
            S[lanes.L13, l] = math.sqrt(dx13 * dx13 + dy13 * dy13)
            S[lanes.L23, l] = math.sqrt(dx23 * dx23 + dy23 * dy23)
        lane_forces(S, net, m.f_max)
        if record:
            v, F = _lane_mechanics(S, 0, m)
            for i in range(6):
                rec_pos[step, i // 2, i % 2] = S[lanes.X1 + i, 0]
                rec_vel[step, i // 2, i % 2] = v[i]
                rec_force[step, i // 2, i % 2] = F[i]
            for a in range(3):
                rec_active[step, a] = S[lanes.F12 + a, 0]
        for l in range(w):
            v, F = _lane_mechanics(S, l, m)
            v1x, v1y, v2x, v2y, v3x, v3y = v
            F1x, F1y, F2x, F2y, F3x, F3y = F
            S[lanes.POWER, l] += F1x * v1x + F1y * v1y + F2x * v2x + F2y * v2y + F3x * v3x + F3y * v3y
            S[lanes.DIPOLE, l] += (F1x * (S[lanes.X1, l] - (S[lanes.X2, l] + S[lanes.X3, l]) / 2)
                                   + F1y * (S[lanes.Y1, l] - (S[lanes.Y2, l] + S[lanes.Y3, l]) / 2))
            # selects, not branches, so that the loop vectorizes
            failed = S[lanes.FAILED, l]
            finite = abs(v1x + v1y + v2x + v2y + v3x + v3y) < math.inf
            failed = failed if finite else (failed_now if failed < 0.0 else failed)
            S[lanes.FAILED, l] = failed
            alive = failed < 0.0
            S[lanes.X1, l] = S[lanes.X1, l] + dt * v1x if alive else S[lanes.X1, l]
            S[lanes.Y1, l] = S[lanes.Y1, l] + dt * v1y if alive else S[lanes.Y1, l]
            S[lanes.X2, l] = S[lanes.X2, l] + dt * v2x if alive else S[lanes.X2, l]
            S[lanes.Y2, l] = S[lanes.Y2, l] + dt * v2y if alive else S[lanes.Y2, l]
            S[lanes.X3, l] = S[lanes.X3, l] + dt * v3x if alive else S[lanes.X3, l]
            S[lanes.Y3, l] = S[lanes.Y3, l] + dt * v3y if alive else S[lanes.Y3, l]
        if record and S[lanes.FAILED, 0] >= 0.0:
            return
    if record:
        for i in range(6):
            rec_pos[nsteps, i // 2, i % 2] = S[lanes.X1 + i, 0]


@jit
def _record_run(
    pos: np.ndarray, packed: PackedPolicies, m: Mechanics,
    rec_pos: np.ndarray, rec_vel: np.ndarray, rec_force: np.ndarray, rec_active: np.ndarray,
) -> int:
    """Integrate one swimmer pos (1, 3, 2) for len(rec_vel) steps in one lane, recording everything.

    Returns -1, or the first step whose velocities are not finite.
    """
    members = np.zeros(1, dtype=np.int64)
    net = lane_policies(packed, members)
    S = lanes.new_state(pos, members, net.n)
    _advance(S, net, m, rec_vel.shape[0], rec_pos, rec_vel, rec_force, rec_active)
    return int(S[lanes.FAILED, 0])


@jit_parallel
def _population_run(
    pos: np.ndarray, packed: PackedPolicies, order: np.ndarray, starts: np.ndarray, m: Mechanics, nsteps: int,
    sums: np.ndarray, failed: np.ndarray,
) -> None:
    """Advance every swimmer p (pos[p], its own policy p) nsteps, in parallel over groups of lanes.

    Group g advances swimmers order[starts[g]:starts[g + 1]] side by side, padded to a
    multiple of _SIMD lanes by repeating its last swimmer. sums[p] gets swimmer p's
    sums of the power and the dipole over the steps; failed[p] is -1, or the step at
    which its velocities stopped being finite.
    """
    no_record = np.empty((0, 3, 2))
    for g in prange(starts.shape[0] - 1):
        lo, hi = starts[g], starts[g + 1]
        width = (hi - lo + _SIMD - 1) // _SIMD * _SIMD
        members = np.empty(width, dtype=np.int64)
        for l in range(width):
            members[l] = order[min(lo + l, hi - 1)]
        net = lane_policies(packed, members)
        S = lanes.new_state(pos, members, net.n)
        _advance(S, net, m, nsteps, no_record, no_record, no_record, np.empty((0, 3)))
        for l in range(hi - lo):
            p = members[l]
            lanes.store_positions(S, l, pos, p)
            sums[p, 0] = S[lanes.POWER, l]
            sums[p, 1] = S[lanes.DIPOLE, l]
            failed[p] = int(S[lanes.FAILED, l])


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


def _start(params: Params, pos0: np.ndarray | None, jitter: float, seed: int) -> np.ndarray:
    if pos0 is None:
        pos0 = params.initial_positions(jitter, np.random.default_rng(seed))
    pos0 = np.array(pos0, dtype=float)
    if pos0.shape != (3, 2):
        raise ValueError(f"initial positions must have shape (3, 2), got {pos0.shape}")
    check_no_overlap(pos0, params.radii)
    return pos0


def _check_steps(steps: int) -> None:
    if steps < 1:
        raise ValueError(f"number of steps must be positive, got {steps}")


def simulate(
    policy: Policy, params: Params, steps: int, pos0: np.ndarray | None = None, jitter: float = 0.0, seed: int = 0
) -> Trajectory:
    """Simulate one swimmer and record its whole trajectory.

    Args:
        policy: the active-force policy.
        params: swimmer parameters.
        steps: number of Euler steps.
        pos0: initial positions (3, 2); default the paper's initial shape.
        jitter: std of Gaussian jitter added to pos0's default (ignored if pos0 is given).
        seed: seed of that jitter.
    """
    _check_steps(steps)
    pos = _start(params, pos0, jitter, seed)[None]
    rec = np.empty((steps + 1, 3, 2)), np.empty((steps, 3, 2)), np.empty((steps, 3, 2)), np.empty((steps, 3))
    failed = _record_run(pos, pack([policy]), mechanics(params), *rec)
    if failed >= 0:
        raise FloatingPointError(f"bead velocities became NaN or infinite at step {failed}")
    return Trajectory(params, *rec)


def population_integrals(
    policies: list[Policy], params: Params, pos0: np.ndarray, steps: int, threads: int | None = None
) -> Integrals:
    """What every swimmer, each driven by its own policy, integrates over `steps` steps, in one parallel call.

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
    sums = np.zeros((len(policies), 2))
    failed = np.empty(len(policies), dtype=np.int64)
    if threads is not None:
        set_threads(threads)
    order, starts = _lane_groups(policies, numba.get_num_threads())
    _population_run(pos, pack(policies), order, starts, mechanics(params), steps, sums, failed)
    bad = np.flatnonzero(failed >= 0)
    if bad.size:
        raise FloatingPointError(f"swimmer {bad[0]}: bead velocities became NaN or infinite at step {failed[bad[0]]}")
    start = np.broadcast_to(pos0, pos.shape)
    return Integrals(
        params=params, steps=steps, displacement=pos[:, 0, 0] - start[:, 0, 0], drift=pos[:, 0, 1] - start[:, 0, 1],
        work=sums[:, 0] * params.dt, dipole=sums[:, 1] * params.dt,
    )
