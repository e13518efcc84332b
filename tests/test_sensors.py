"""Sensing: the `direction` sensor against its definition, sensed networks in the kernel against neat-python's
own activate in the slow reference loop, and mode S, which cannot turn."""

import math

import neat
import numpy as np
import pytest

from biflag.model import sensors
from biflag.model.kernel import population_integrals, simulate
from biflag.model.params import Params
from biflag.model.policies import compile_genome, sign_policy
from biflag.model.reference import direction_inputs, evolved_genomes, network_forces, reference_simulate

PARAMS = Params(R_b=5.0)


@pytest.fixture(scope="module")
def sensed_evolved() -> dict[str, tuple[list[neat.DefaultGenome], neat.Config]]:
    """Per mode, randomly evolved genomes of 5 inputs (the arm lengths, then the direction sensor's)."""
    return {mode: evolved_genomes(mode, 20, seed=5, inputs=sensors.inputs("direction")) for mode in ("S", "N")}


def _light(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def _heading(positions: np.ndarray) -> np.ndarray:
    """The polar angle of the axis (r2 + r3)/2 - r1 at every recorded step, unwrapped."""
    axis = (positions[:, 1] + positions[:, 2]) / 2 - positions[:, 0]
    return np.unwrap(np.arctan2(axis[:, 1], axis[:, 0]))


def test_direction_is_cos_and_sin_of_the_signed_angle_from_the_axis_to_the_light(rng):
    pos = rng.normal(0, 5, size=(200, 3, 2))
    light = np.array([_light(a) for a in rng.uniform(-math.pi, math.pi, 200)])
    expected = np.array([direction_inputs(p, d) for p, d in zip(pos, light)])
    np.testing.assert_allclose(sensors.sensed("direction", pos, light), expected, rtol=0, atol=1e-14)
    start = PARAMS.initial_positions()[None]  # axis along +x: light along +y is psi = +90 degrees
    np.testing.assert_allclose(sensors.sensed("direction", start, [0.0, 1.0]), [[0.0, 1.0]], atol=1e-15)


def test_a_swimmer_without_an_axis_senses_no_direction_and_swims_on(sensed_evolved):
    """a = 0: the flagella spread in one line through the body, a shape mode N reaches without noise (a run's
    random network at R_b 5 stopped its whole generation there). The inputs are (0, 0), and the time loop goes on."""
    line = np.array([[[0.0, 0.0], [0.0, 8.0], [0.0, -8.0]], [[1.0, 2.0], [4.0, 6.0], [-2.0, -2.0]]])
    np.testing.assert_array_equal(sensors.sensed("direction", line, [0.6, 0.8]), [[0.0, 0.0], [0.0, 0.0]])
    assert [direction_inputs(p, np.array([0.6, 0.8])) for p in line] == [[0.0, 0.0], [0.0, 0.0]]  # the reference too
    genomes, config = sensed_evolved["N"]
    policies = [compile_genome(g, config, "N") for g in genomes[:4]]
    w = population_integrals(policies, PARAMS, line[0], 300, sensor="direction", light=[0.6, 0.8])
    assert np.all(np.isfinite(w.displacement)) and np.all(w.work > 0)  # the arms work: the beads move


@pytest.mark.parametrize("mode", ["S", "N"])
def test_sensed_kernel_equals_neat_driven_reference(sensed_evolved, rng, mode):
    genomes, config = sensed_evolved[mode]
    pos0 = PARAMS.initial_positions(0.1, np.random.default_rng(2))
    for genome in genomes[:6]:
        light = _light(rng.uniform(-math.pi, math.pi))
        traj = simulate(compile_genome(genome, config, mode), PARAMS, 150, pos0=pos0, sensor="direction", light=light)
        net = neat.nn.FeedForwardNetwork.create(genome, config)
        ref = reference_simulate(network_forces(net, mode, PARAMS.f_max), PARAMS, pos0, 150, "direction", light)
        np.testing.assert_allclose(traj.positions, ref, rtol=0, atol=1e-9)


def test_population_over_directions_equals_single_runs(sensed_evolved, rng):
    """Each swimmer senses its own light, and its lane computes what it computes alone, bit for bit."""
    genomes, config = sensed_evolved["N"]
    policies = [compile_genome(g, config, "N") for g in genomes[:9]] + [sign_policy(-5.0, 8.0, 1.5)]
    light = np.array([_light(a) for a in rng.uniform(-math.pi, math.pi, len(policies))])
    pos0 = PARAMS.initial_positions()
    w = population_integrals(policies, PARAMS, pos0, 300, threads=2, sensor="direction", light=light)
    for p, policy in enumerate(policies):
        traj = simulate(policy, PARAMS, 300, pos0=pos0, sensor="direction", light=light[p])
        assert w.displacement[p] == traj.positions[-1, 0, 0] - pos0[0, 0]
        assert w.lateral[p] == traj.positions[-1, 0, 1] - pos0[0, 1]
    np.testing.assert_array_equal(w.light, light)


def test_the_sensor_drives_the_network(sensed_evolved):
    """The same network in two lights moves differently (the sensed rows are read)."""
    genomes, config = sensed_evolved["N"]
    policies = [compile_genome(g, config, "N") for g in genomes[:8]]
    light = np.array([_light(0.0)] * 8 + [_light(2.0)] * 8)
    w = population_integrals(policies * 2, PARAMS, PARAMS.initial_positions(), 200, sensor="direction", light=light)
    assert np.any(w.displacement[:8] != w.displacement[8:])


@pytest.mark.parametrize("psi", np.linspace(-math.pi, math.pi, 7))
def test_mode_S_cannot_turn(sensed_evolved, psi):
    """From the symmetric start shape f12 = f13 keeps the mirror symmetry, whatever is sensed: no net rotation.
    Mode N's networks, sensing the same, turn (what this test would see if S could)."""
    start = PARAMS.initial_positions()
    light = _light(psi)
    turns = {}
    for mode in ("S", "N"):
        genomes, config = sensed_evolved[mode]
        policies = [compile_genome(g, config, mode) for g in genomes[:5]]
        turns[mode] = [np.abs(_heading(simulate(p, PARAMS, 1500, pos0=start, sensor="direction",
                                                light=light).positions)).max() for p in policies]
    assert max(turns["S"]) < 1e-12
    assert max(turns["N"]) > 1e-3
    sign = simulate(sign_policy(-5.0, 8.0, 1.5), PARAMS, 1500, pos0=start, sensor="direction", light=light)
    assert np.abs(_heading(sign.positions)).max() < 1e-12


def test_check_refuses_a_sensor_with_mode_S_in_one_line():
    with pytest.raises(ValueError, match="mode S cannot turn") as refused:
        sensors.check("direction", "S")
    assert "\n" not in str(refused.value)
    assert sensors.check("direction", "N") is sensors.SENSORS["direction"]
    assert sensors.check(None, "S") is None
    with pytest.raises(ValueError, match="unknown sensor 'eye': choose from direction"):
        sensors.check("eye", "N")


def test_the_kernel_refuses_inputs_that_do_not_match(sensed_evolved, evolved):
    sensed, config = sensed_evolved["N"]
    policy5 = compile_genome(sensed[0], config, "N")
    policy3 = compile_genome(evolved["N"][0][0], evolved["N"][1], "N")
    pos0 = PARAMS.initial_positions()
    with pytest.raises(ValueError, match="policy 0 reads 5 inputs, sensor None gives it 3"):
        population_integrals([policy5], PARAMS, pos0, 10)
    with pytest.raises(ValueError, match="policy 1 reads 3 inputs, sensor 'direction' gives it 5"):
        population_integrals([policy5, policy3], PARAMS, pos0, 10, sensor="direction", light=[1.0, 0.0])
    with pytest.raises(ValueError, match="give its direction"):
        simulate(policy5, PARAMS, 10, sensor="direction")
    with pytest.raises(ValueError, match="unit vectors"):
        simulate(policy5, PARAMS, 10, sensor="direction", light=[1.0, 1.0])
    with pytest.raises(ValueError, match=r"one per swimmer \(2, 2\)"):
        population_integrals([policy5] * 2, PARAMS, pos0, 10, sensor="direction", light=np.ones((3, 2)))


def test_the_light_without_a_sensor_leaves_the_run_as_it_was():
    """An unsensed swimmer in a light (the reward toward's control) moves exactly as without one."""
    policy, pos0 = sign_policy(-5.0, 8.0, 1.5), PARAMS.initial_positions()
    plain = population_integrals([policy] * 3, PARAMS, pos0, 400)
    lit = population_integrals([policy] * 3, PARAMS, pos0, 400, light=_light(1.0))
    assert np.array_equal(plain.displacement, lit.displacement) and np.array_equal(plain.lateral, lit.lateral)
    assert plain.light is None and np.array_equal(lit.light, [_light(1.0)] * 3)
