"""Thermal noise in the time loop: step by step against the obvious Euler-Maruyama loop on pygrpy's mobility (a test
dependency only), and statistical tests (seeded, tolerances from the sampling error, stated).

kT = 0 is the paper's model and keeps its bits (tests/test_data.py re-simulates every
shipped run exactly); here kT > 0.
"""

import math
from dataclasses import replace
from functools import partial

import numpy as np
import pytest
from test_hydro import _regimes, numeric_divergence, pygrpy_mobility

from biflag.model.hydro import in_plane_divergence, mobility_matrix, overlap_depth
from biflag.model.kernel import population_integrals, simulate, thermal_displacements
from biflag.model.params import ROOM_KT, Params, Units, thermal_kicks
from biflag.model.policies import compile_genome, passive, sign_policy
from biflag.model.reference import reference_forces, sign_forces
from biflag.model.rewards import Integrals, taper
from biflag.model.trajectory import ARMS

HELD_OPEN = sign_policy(l_a=1e9, l_b=-1e9, c_a=0.0)  # every arm pushed open with +f_max against its spring
HELD_CLOSED = sign_policy(l_a=-1e9, l_b=1e9, c_a=0.0)  # every arm pushed closed with -f_max against its spring
#: A soft spring (k = 4): held closed, every arm settles at l_min - f_max/k, 0.5 R_f into its pair's contact.
SOFT = Params(R_b=5.0, k=4.0)

#: A frozen shape per regime: beads apart (the paper's start, jittered) and overlapping (body and flagellum 2
#: 0.6 R_f deep, the flagella 0.5 R_f deep, flagellum 3 apart from the body).
SHAPES = {"apart": Params(R_b=5.0).initial_positions(0.3, np.random.default_rng(3)),
          "overlapping": np.array([[0.0, 0.0], [5.4, 0.0], [5.4, 1.5]])}


def _in_plane(M: np.ndarray) -> np.ndarray:
    keep = [3 * b + d for b in range(3) for d in range(2)]
    return M[np.ix_(keep, keep)]


def test_units_map_room_temperature():
    u = Units()
    assert ROOM_KT == pytest.approx(4.14e-4, rel=1e-3)  # k_B 300 K / (10 pN * 1 um)
    assert u.kelvin(u.kT(310.0)) == pytest.approx(310.0, rel=1e-12)
    with pytest.raises(ValueError, match="kT must be non-negative"):
        Params(kT=-1e-3)
    with pytest.raises(ValueError, match="finite"):
        Params(kT=float("nan"))


@pytest.mark.parametrize("shape", SHAPES)
def test_fluctuation_dissipation_at_a_frozen_shape(rng, shape):
    """Covariance of the thermal displacements = 2 kT M dt (M the generalized mobility), every entry within 4.5
    sampling errors, with the beads apart and overlapping.

    For N samples of a Gaussian vector the sample covariance c_ij has standard error
    sqrt((C_ii C_jj + C_ij^2) / N). 21 entries at 4.5 sigma: the chance that any fails for
    a correct kernel is at most 21 x 6.8e-6 = 1.4e-4 (a union bound; and the seed is fixed).
    """
    p = Params(R_b=5.0, kT=0.05)
    pos = SHAPES[shape]
    n = 200_000
    d = thermal_displacements(pos, p, rng.standard_normal((n, 6)))
    C = 2 * p.thermal_energy * p.dt * _in_plane(mobility_matrix(pos, p.radii, p.eta))
    found = np.cov(d, rowvar=False)
    se = np.sqrt((np.outer(np.diag(C), np.diag(C)) + C**2) / n)
    assert np.all(np.abs(found - C) < 4.5 * se), np.max(np.abs(found - C) / se)
    assert np.abs(C).min() < 1e-12 < np.abs(C[2, 0])  # zeros (x-y of one bead) and couplings both present


@pytest.mark.parametrize("shape", SHAPES)
def test_the_mean_step_is_the_drift_kT_div_M(shape):
    """With xi = 0 the thermal step is the Ito drift kT (div M) dt exactly (to rounding), beads apart or not."""
    p = Params(R_b=5.0, kT=0.2)
    pos = SHAPES[shape]
    drift = thermal_displacements(pos, p, np.zeros((1, 6)))[0]
    expected = p.thermal_energy * p.dt * in_plane_divergence(pos, p.radii, p.eta).ravel()
    np.testing.assert_allclose(drift, expected, rtol=1e-12, atol=1e-18)
    assert np.abs(expected).max() > 0


def test_each_normal_moves_the_beads_by_its_column_of_the_cholesky_factor(rng):
    """xi = e_k gives the drift plus sqrt(2 kT dt) times column k of L, L L^T = M: numpy's Cholesky factor of the
    numpy mobility, to rounding, at random shapes in every regime (the kernel factors M entry by entry)."""
    p = Params(R_b=4.0, kT=0.2)
    seen = set()
    for _ in range(300):
        pos = rng.uniform(-6, 6, size=(3, 2))
        seen.update(_regimes(pos, p.radii))
        drift, *columns = thermal_displacements(pos, p, np.vstack([np.zeros(6), np.eye(6)]))
        L = (np.array(columns).T - drift[:, None]) / math.sqrt(2 * p.thermal_energy * p.dt)
        np.testing.assert_allclose(L, np.linalg.cholesky(_in_plane(mobility_matrix(pos, p.radii, p.eta))), rtol=0,
                                   atol=1e-13)
    assert seen == {"far", "overlap", "inside"}


def test_coincident_beads_are_refused_before_the_cholesky():
    p = Params(R_b=5.0, kT=0.1)
    with pytest.raises(ValueError, match="beads 2 and 3 are at the same point"):
        thermal_displacements(np.array([[0.0, 0.0], [5.5, 0.0], [5.5, 0.0]]), p, np.zeros((1, 6)))


def _rigid_mobility(pos: np.ndarray, p: Params) -> tuple[np.ndarray, np.ndarray]:
    """Center of mobility (2,) and translational mobility there (2, 2) of the rigid bead cluster."""
    M = _in_plane(mobility_matrix(pos, p.radii, p.eta))
    K = np.zeros((6, 3))
    for b in range(3):
        K[2 * b : 2 * b + 2, :2] = np.eye(2)
        K[2 * b, 2], K[2 * b + 1, 2] = -pos[b, 1], pos[b, 0]  # Omega z x r about the origin
    mob = np.linalg.inv(K.T @ np.linalg.solve(M, K))
    A, B, C = mob[:2, :2], mob[:2, 2], mob[2, 2]
    return np.array([-B[1], B[0]]) / C, A - np.outer(B, B) / C


def test_a_held_swimmer_diffuses_as_its_rigid_body_mobility_predicts():
    """MSD of the center of mobility of the (nearly rigid) held-open triangle = 2 kT tr(A) t in the plane.

    Every arm is held at l_max + f_max/k by its spring (stiffness k, so the shape
    fluctuates by sqrt(kT/k) ~ 0.03 R_f: rigid to 0.2 %). The center of mobility is
    followed through its barycentric coordinates in the triangle. 64 realizations x 8
    non-overlapping windows: the mean of |dr|^2 (a chi^2 with 2 degrees of freedom) has a
    relative standard error 1/sqrt(512) = 4.4 %; tolerance 4 sigma = 18 %.
    """
    p = Params(R_b=5.0, kT=1e-3)
    start = simulate(HELD_OPEN, p, 3000).positions[-1]  # settled shape
    center, A = _rigid_mobility(start, p)
    T = np.vstack([start.T, np.ones(3)])
    weights = np.linalg.solve(T, np.append(center, 1.0))  # barycentric coordinates of the center
    windows, lag = 8, 2500
    sq = []
    for seed in range(64):
        traj = simulate(HELD_OPEN, p, windows * lag, pos0=start, seed=seed)
        c = np.einsum("b,nbd->nd", weights, traj.positions[::lag])
        sq.extend(np.sum(np.diff(c, axis=0) ** 2, axis=1))
    expected = 2 * 2 * p.thermal_energy * np.trace(A) / 2 * lag * p.dt  # 2 d D t, D = kT tr(A) / d, d = 2
    assert np.mean(sq) == pytest.approx(expected, rel=4 / math.sqrt(len(sq)))


@pytest.mark.parametrize("policy, params", [(HELD_OPEN, Params(R_b=5.0)), (HELD_CLOSED, SOFT)],
                         ids=["apart", "overlapping"])
def test_held_arm_lengths_have_the_boltzmann_variance_kT_over_k(policy, params):
    """Var(l) = kT / k for each arm held against its spring (harmonic well of stiffness k): held open (beads
    apart), and held closed against a soft spring, where every pair overlaps by about 0.5 R_f.

    A smaller time step (dt / 10) keeps the Euler-Maruyama bias of the variance,
    ~ k mu dt / 2 for a relaxation rate k mu, below 0.5 %. The arm relaxes in about
    1 / (k mu dt) ~ 200 steps: 64 realizations x 60000 steps give ~ 2 x 10^4 independent
    samples per arm, a relative standard error of sqrt(2 / 2e4) = 1 %; tolerance 4 sigma
    plus the bias: 5 %.
    """
    p = replace(params, kT=1e-3, dt_over_tau=0.0026)
    start = simulate(policy, replace(p, kT=0.0), 30_000).positions[-1]
    var, depth = [], []
    for seed in range(64):
        traj = simulate(policy, p, 60_000, pos0=start, seed=seed)
        var.append(traj.arm_lengths[5000:].var(axis=0))
        depth.append(overlap_depth(traj.positions, p.radii).min())
    np.testing.assert_allclose(np.mean(var, axis=0), p.thermal_energy / p.k, rtol=0.05)
    assert (min(depth) > 0.3) if policy is HELD_CLOSED else (max(depth) < -1.0)  # always overlapping, or never


def test_noisy_population_is_independent_of_grouping_threads_and_order(evolved, rng):
    """Each swimmer gets its own realization's bits, whatever its lane group, thread count or neighbours."""
    genomes, config = evolved["N"]
    p = Params(R_b=5.0, kT=0.01)
    policies = [compile_genome(g, config, "N") for g in genomes[:11]] + [sign_policy(-5.0, 8.0, 1.5), passive()]
    kicks = np.stack([thermal_kicks([s], 400) for s in range(3)])
    realization = rng.integers(0, 3, len(policies))
    pos0 = np.array([p.initial_positions(0.1, rng) for _ in policies])
    one = population_integrals(policies, p, pos0, 400, threads=1, kicks=kicks, realization=realization)
    two = population_integrals(policies, p, pos0, 400, threads=2, kicks=kicks, realization=realization)
    perm = rng.permutation(len(policies))
    shuffled = population_integrals([policies[i] for i in perm], p, pos0[perm], 400, kicks=kicks,
                                    realization=realization[perm])
    for name in ("displacement", "lateral", "work", "dipole", "tapered_dipole", "tapered_work", "tapered_displacement"):
        assert np.array_equal(getattr(one, name), getattr(two, name))
        assert np.array_equal(getattr(one, name)[perm], getattr(shuffled, name))
    trajectories = [simulate(pol, p, 400, pos0=x, kicks=kicks[r]) for pol, x, r in zip(policies, pos0, realization)]
    assert np.array_equal(one.displacement, np.array([t.positions[-1, 0, 0] - x[0, 0]
                                                      for t, x in zip(trajectories, pos0)]))
    recorded = [Integrals.of_trajectory(t, 400) for t in trajectories]  # the kicks' displacements tapered too
    scale = [np.abs(taper(400) * np.diff(t.positions[:, 0, 0])).sum() for t in trajectories]  # kicks cancel: atol
    np.testing.assert_allclose(one.tapered_displacement, [w.tapered_displacement[0] for w in recorded], rtol=0,
                               atol=1e-13 * max(scale))
    quiet = population_integrals(policies, replace(p, kT=0.0), pos0, 400)
    assert not np.array_equal(quiet.displacement, one.displacement)  # the noise really acts


def _euler_maruyama_with_pygrpy(forces, params: Params, pos0: np.ndarray, xi: np.ndarray):
    """The noisy time loop written the obvious way, sharing no hydrodynamics with biflag: positions (steps + 1, 3, 2).

    dr = M F dt + kT (div M) dt + sqrt(2 kT dt) L xi, with M pygrpy's generalized mobility,
    div M its in-plane divergence by central differences (`numeric_divergence`, h = 1e-5) and L numpy's Cholesky factor.
    """
    kT, dt, radii = params.thermal_energy, params.dt, params.radii
    mobility = partial(pygrpy_mobility, eta=params.eta)
    pos = np.array(pos0, dtype=float)
    out = [pos.copy()]
    for x in xi:
        arms = np.linalg.norm(pos[ARMS[:, 0]] - pos[ARMS[:, 1]], axis=1)
        M = _in_plane(mobility(pos, radii))
        div = numeric_divergence(pos, radii, dims=2, mobility=mobility)[:, :2].ravel()
        step = (dt * M @ reference_forces(pos, forces(arms), params).ravel() + kT * dt * div
                + math.sqrt(2 * kT * dt) * np.linalg.cholesky(M) @ x)
        pos = pos + step.reshape(3, 2)
        out.append(pos.copy())
    return np.array(out)


def test_the_noisy_kernel_steps_as_the_obvious_euler_maruyama_with_pygrpys_mobility():
    """Strong noise (kT = 0.05, beads overlapping in 20 steps): the kernel's trajectory is the reference's, given the
    same kicks, to 1e-9 R_f after 1500 steps.

    The reference's central differences (h = 1e-5) err by about 2e-13 R_f per step in kT (div M) dt (rounding
    eps |M| / h and truncation O(h^2) together, measured); added up over 1500 steps, 3e-10 at most (2e-12 seen).
    A drift of the wrong sign, a missing drift, kicks of the wrong scale or a transposed or reordered Cholesky factor
    each move the first step by 1e-4 R_f or more.
    """
    p, steps = Params(R_b=5.0, kT=0.05), 1500
    xi = thermal_kicks([4], steps)
    kernel = simulate(sign_policy(-5.0, 8.0, 1.5), p, steps, kicks=xi).positions
    ref = _euler_maruyama_with_pygrpy(sign_forces(-5.0, 8.0, 1.5, p.f_max), p, p.initial_positions(), xi)
    assert (overlap_depth(ref, p.radii) > 0).sum() >= 10  # the overlapping regime is really crossed (20 steps)
    np.testing.assert_allclose(kernel, ref, rtol=0, atol=1e-9)


def test_beads_that_overlap_keep_swimming_and_the_overlaps_are_counted():
    """The learned strokes bring a flagellum within a fraction of R_f of the body: strong noise makes beads overlap.

    The swimmer swims on (the generalized mobility, the arms' springs push the beads apart), and the kernel's
    counts are those of its recorded trajectory: the steps that began overlapping, and the deepest overlap.
    """
    p, steps = Params(R_b=5.0, kT=0.05), 5000
    policies = [sign_policy(-5.0, 8.0, 1.5), HELD_OPEN]
    w = population_integrals(policies, p, p.initial_positions(), steps, kicks=thermal_kicks([1], steps))
    depth = [overlap_depth(simulate(pol, p, steps, seed=1).positions[:-1], p.radii) for pol in policies]
    assert list(w.overlap_steps) == [int((d > 0).sum()) for d in depth]
    np.testing.assert_array_equal(w.deepest_overlap, [max(d.max(), 0.0) for d in depth])
    assert w.overlap_steps[0] > 0 and w.overlap_steps[1] == 0  # the held-open triangle keeps its distance
    assert w.speed[0] > 0.2 * population_integrals(policies[:1], replace(p, kT=0.0), p.initial_positions(),
                                                   steps).speed[0]  # still swimming
    assert population_integrals(policies, replace(p, kT=0.0), p.initial_positions(), 10).overlap_steps is None


def test_same_seed_same_noise_and_different_seeds_differ():
    p = Params(R_b=5.0, kT=0.001)
    a, b, c = (simulate(sign_policy(-5.0, 8.0, 1.5), p, 2000, seed=s).positions for s in (1, 1, 2))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.array_equal(thermal_kicks([3, 7], 100), thermal_kicks([3, 7], 200)[:100])  # counter-based: a prefix
    with pytest.raises(ValueError, match="kicks"):
        simulate(passive(), p, 100, kicks=np.zeros((50, 6)))
