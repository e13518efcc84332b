import neat
import numpy as np
import pytest

from biflag.model.kernel import population_integrals, simulate
from biflag.model.params import Params
from biflag.model.policies import compile_genome, sign_policy
from biflag.model.reference import network_forces, reference_simulate, sign_forces
from biflag.model.rewards import Integrals

OPEN = sign_policy(l_a=1e9, l_b=-1e9, c_a=0.0)  # every arm pushed open with +f_max
CLOSED = sign_policy(l_a=-1e9, l_b=1e9, c_a=0.0)  # every arm pulled closed with -f_max


@pytest.mark.parametrize("rb", [3.0, 8.0])
def test_held_arms_settle_one_unit_beyond_their_limits(rb):
    p = Params(R_b=rb)
    for policy, column in ((OPEN, 1), (CLOSED, 0)):
        l_end = simulate(policy, p, 3000).arm_lengths[-1]
        sign = 1 if column == 1 else -1
        expected = p.arm_limits[:, column] + sign * p.f_max / p.k
        # the other arms' forces pull on each bead too, so "about" l +- 1 (paper Sec. 2)
        np.testing.assert_allclose(l_end, expected, atol=0.35)
        assert np.all(sign * (l_end - p.arm_limits[:, column]) > 0.5)


def test_forces_are_force_and_torque_free(rng):
    p = Params(R_b=4.0)
    traj = simulate(sign_policy(-5.0, 7.0, 1.5), p, 2000, jitter=0.3, seed=1)
    F, r = traj.forces, traj.positions[:-1]
    assert np.abs(F.sum(axis=1)).max() < 1e-12
    torque = r[..., 0] * F[..., 1] - r[..., 1] * F[..., 0]
    assert np.abs(torque.sum(axis=1)).max() < 1e-11
    assert np.abs(F).max() > 5  # the forces are not trivially zero


def test_kernel_equals_numpy_reference_with_sign_policy():
    p = Params(R_b=5.0)
    pos0 = p.initial_positions(0.2, np.random.default_rng(0))
    traj = simulate(sign_policy(-5.0, 8.0, 1.5), p, 400, pos0=pos0)
    ref = reference_simulate(sign_forces(-5.0, 8.0, 1.5, p.f_max), p, pos0, 400)
    np.testing.assert_allclose(traj.positions, ref, rtol=0, atol=1e-10)


@pytest.mark.parametrize("mode", ["S", "N"])
def test_kernel_equals_neat_driven_reference(evolved, mode):
    genomes, config = evolved[mode]
    p = Params(R_b=6.0)
    pos0 = p.initial_positions(0.1, np.random.default_rng(1))
    for genome in genomes[:6]:
        traj = simulate(compile_genome(genome, config, mode), p, 150, pos0=pos0)
        net = neat.nn.FeedForwardNetwork.create(genome, config)
        ref = reference_simulate(network_forces(net, mode, p.f_max), p, pos0, 150)
        np.testing.assert_allclose(traj.positions, ref, rtol=0, atol=1e-9)


def test_population_call_equals_single_runs_and_is_thread_independent(evolved, rng):
    genomes, config = evolved["N"]
    p = Params(R_b=5.0)
    policies = [compile_genome(g, config, "N") for g in genomes[:13]] + [sign_policy(-5.0, 8.0, 1.5)]
    pos0 = np.array([p.initial_positions(0.1, rng) for _ in policies])
    one = population_integrals(policies, p, pos0, 500, threads=1)
    two = population_integrals(policies, p, pos0, 500, threads=2)
    for name in _INTEGRALS:
        assert np.array_equal(getattr(one, name), getattr(two, name))
    single = [simulate(pol, p, 500, pos0=x).positions[-1, 0, 0] - x[0, 0] for pol, x in zip(policies, pos0)]
    assert np.array_equal(one.displacement.view(np.int64), np.array(single).view(np.int64))  # signs of zero too


_INTEGRALS = ("displacement", "lateral", "work", "dipole", "tapered_dipole", "tapered_work", "tapered_displacement")


def test_kernel_integrals_equal_those_of_the_recorded_trajectory(evolved, rng):
    """Work and dipoles summed in the lane loop = the same sums over the recorded steps (to rounding)."""
    genomes, config = evolved["S"]
    p = Params(R_b=4.5)
    policies = [compile_genome(g, config, "S") for g in genomes[:5]] + [sign_policy(-4.0, 7.0, 1.5)]
    pos0 = p.initial_positions(0.1, rng)
    kernel = population_integrals(policies, p, pos0, 1500)
    for i, policy in enumerate(policies):
        recorded = Integrals.of_trajectory(simulate(policy, p, 1500, pos0=pos0), 1500)
        assert kernel.displacement[i] == recorded.displacement[0]
        for name in ("lateral", "work", "dipole", "tapered_dipole", "tapered_work", "tapered_displacement"):
            np.testing.assert_allclose(getattr(kernel, name)[i], getattr(recorded, name)[0], rtol=1e-10, atol=1e-12)
    assert kernel.work.min() > 0 and np.abs(kernel.dipole).max() > 1  # really integrated


def test_population_result_does_not_depend_on_how_swimmers_share_lanes(evolved, rng):
    """Lanes are grouped by network size and padded: any order of the same swimmers gives the same bits."""
    genomes, config = evolved["S"]
    p = Params(R_b=6.0)
    policies = [compile_genome(g, config, "S") for g in genomes[:37]] + [sign_policy(-6.0, 9.0, 1.5)] * 3
    pos0 = np.array([p.initial_positions(0.1, rng) for _ in policies])
    forward = population_integrals(policies, p, pos0, 300, threads=2)
    perm = rng.permutation(len(policies))
    shuffled = population_integrals([policies[i] for i in perm], p, pos0[perm], 300, threads=1)
    for name in _INTEGRALS:
        assert np.array_equal(getattr(forward, name)[perm], getattr(shuffled, name))


def test_sign_policy_swims_forward_and_is_reproducible():
    p = Params(R_b=5.0)
    a = simulate(sign_policy(-5.0, 8.0, 1.5), p, 5000, jitter=0.1, seed=3)
    b = simulate(sign_policy(-5.0, 8.0, 1.5), p, 5000, jitter=0.1, seed=3)
    assert np.array_equal(a.positions, b.positions)
    assert a.positions[-1, 0, 0] - a.positions[0, 0, 0] > 3  # ~0.0126 x 490 time units


def test_bad_input_is_named():
    p = Params(R_b=5.0)
    pol = sign_policy(-5.0, 8.0, 1.5)
    with pytest.raises(ValueError, match="overlap"):
        simulate(pol, p, 10, pos0=np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 8.0]]))
    with pytest.raises(ValueError, match="NaN"):
        simulate(pol, p, 10, pos0=np.array([[0.0, np.nan], [9.0, 2.0], [9.0, -2.0]]))
    with pytest.raises(ValueError, match="steps"):
        simulate(pol, p, 0)
    with pytest.raises(ValueError, match="shape"):
        simulate(pol, p, 10, pos0=np.zeros((2, 2)))


def test_nan_during_integration_names_the_step(evolved):
    genomes, config = evolved["N"]
    p = Params(R_b=5.0)
    broken = compile_genome(genomes[0], config, "N")
    broken.floats[:] = np.nan  # a corrupt network: every bias and weight NaN
    with pytest.raises(FloatingPointError, match="at step 0"):
        simulate(broken, p, 10)
    with pytest.raises(FloatingPointError, match="swimmer 1: .* at step 0"):
        population_integrals([OPEN, broken], p, p.initial_positions(), 10)
