"""A generation's start positions, thermal realizations and light directions: pure functions of (seed, generation,
realization); the fitness over K realizations and over the light directions."""

from dataclasses import replace

import numpy as np
import pytest

from biflag.model import metrics, rewards, sensors
from biflag.model.kernel import simulate
from biflag.model.policies import compile_genome, sign_policy
from biflag.model.reference import evolved_genomes
from biflag.training.protocol import generation_fitness, generation_kicks, generation_lights, generation_start
from biflag.training.runfiles import RunSpec

SPEC = RunSpec(rb=5.0, mode="S", seed=3, steps=500)


def test_the_start_is_the_papers_shape_jittered_the_same_way_every_time():
    assert np.array_equal(generation_start(SPEC, 7), generation_start(RunSpec(rb=5.0, mode="N", seed=3), 7))
    assert not np.array_equal(generation_start(SPEC, 7), generation_start(SPEC, 8))
    assert not np.array_equal(generation_start(SPEC, 7), generation_start(RunSpec(rb=5.0, mode="S", seed=4), 7))
    still = RunSpec(rb=5.0, mode="S", seed=3, jitter=0.0)
    assert np.array_equal(generation_start(still, 7), still.params.initial_positions())


def test_the_jitter_has_the_specs_standard_deviation():
    """1200 coordinates: the sample std of a Gaussian has a relative standard error of 1/sqrt(2 n) = 2 %."""
    paper = SPEC.params.initial_positions()
    offsets = np.array([generation_start(SPEC, g) - paper for g in range(200)])
    assert abs(offsets.mean()) < 5 * SPEC.jitter / np.sqrt(offsets.size)
    assert abs(offsets.std() / SPEC.jitter - 1) < 5 / np.sqrt(2 * offsets.size)


def test_kicks_only_under_noise_and_a_longer_draw_begins_with_the_window():
    assert generation_kicks(SPEC, 0) is None
    hot = RunSpec(rb=5.0, mode="S", seed=3, steps=500, kT=0.01)
    kicks = generation_kicks(hot, 4)
    assert kicks.shape == (500, 6)
    assert np.array_equal(generation_kicks(hot, 4, 2000)[:500], kicks)
    assert np.array_equal(kicks, generation_kicks(RunSpec(rb=7.0, mode="N", seed=3, steps=500, kT=0.05), 4))
    assert not np.array_equal(kicks, generation_kicks(hot, 5))
    normals = generation_kicks(hot, 4, 10_000)  # standard normals: mean 0, std 1, to 5 standard errors
    assert abs(normals.mean()) < 5 / np.sqrt(normals.size)
    assert abs(normals.std() - 1) < 5 / np.sqrt(2 * normals.size)


def test_the_k_th_realization_has_a_start_and_kicks_of_its_own_and_the_first_is_the_one_draw():
    hot = RunSpec(rb=5.0, mode="S", seed=3, steps=500, kT=0.01, realizations=4)
    one = RunSpec(rb=5.0, mode="S", seed=3, steps=500, kT=0.01)
    assert np.array_equal(generation_kicks(hot, 4, realization=0), generation_kicks(one, 4))
    assert np.array_equal(generation_start(hot, 4, 0), generation_start(one, 4))
    kicks = [generation_kicks(hot, 4, realization=k) for k in range(4)]
    starts = [generation_start(hot, 4, k) for k in range(4)]
    assert all(not np.array_equal(kicks[i], kicks[j]) and not np.array_equal(starts[i], starts[j])
               for i in range(4) for j in range(i))


def test_the_k_realization_fitness_is_the_mean_of_k_single_realization_swims_bit_for_bit():
    """Against the slow path: each policy swum alone by `simulate` in each realization, its fitness from the
    trajectory, numpy's mean over the K; the population call must give the same bits."""
    spec = RunSpec(rb=5.0, mode="N", seed=1, steps=600, kT=0.01, realizations=3)
    rng = np.random.default_rng(0)
    policies = [sign_policy(l_a=rng.uniform(-1, 1), l_b=rng.uniform(8, 10), c_a=rng.uniform(-1, 0)) for _ in range(5)]
    single = [[metrics.fitness(simulate(p, spec.params, spec.steps, generation_start(spec, 7, k),
                                        kicks=generation_kicks(spec, 7, realization=k)), spec.steps)
               for p in policies] for k in range(spec.realizations)]
    assert np.array_equal(generation_fitness(policies, spec, 7), np.mean(single, axis=0))
    assert not np.array_equal(np.mean(single, axis=0), single[0])  # the realizations differ: the mean is no copy


def test_a_policy_alone_gets_the_bits_it_gets_in_its_population_at_the_most_realizations():
    """A shipped K = 8 run's best genome is re-simulated alone, but was scored in its population of 100: the mean
    over the K rows must not depend on how many policies share them (numpy's mean of one policy's 8 values adds
    them pairwise, a population's rows in order: 1 ulp apart in 2 of 10 shipped K8 runs)."""
    spec = RunSpec(rb=5.0, mode="N", seed=2, steps=400, kT=0.01, realizations=8)
    rng = np.random.default_rng(8)
    policies = [sign_policy(l_a=rng.uniform(-1, 1), l_b=rng.uniform(8, 10), c_a=rng.uniform(-1, 0)) for _ in range(12)]
    together = generation_fitness(policies, spec, 3)
    alone = [generation_fitness([p], spec, 3)[0] for p in policies]
    assert np.array_equal(together, alone)


SENSED = RunSpec(rb=5.0, mode="N", seed=3, steps=300, reward="toward", sense="direction", directions=4)


def _psi(spec: RunSpec, generation: int, realization: int = 0) -> np.ndarray:
    """The angles of a generation's lights from the axis of its realization's start, in [0, 2 pi)."""
    start, lights = generation_start(spec, generation, realization), generation_lights(spec, generation, realization)
    axis = (start[1] + start[2]) / 2 - start[0]
    return np.mod(np.arctan2(lights[:, 1], lights[:, 0]) - np.arctan2(axis[1], axis[0]), 2 * np.pi)


def test_a_generation_s_lights_are_k_unit_vectors_evenly_spaced_about_the_start_s_axis():
    for k in (1, 3, 4, 7):
        spec = replace(SENSED, directions=k)
        lights = generation_lights(spec, 11)
        assert lights.shape == (k, 2)
        np.testing.assert_allclose(np.hypot(lights[:, 0], lights[:, 1]), 1.0, rtol=0, atol=1e-15)
        psi = _psi(spec, 11)
        np.testing.assert_allclose(np.diff(np.sort(psi)), 2 * np.pi / k, rtol=0, atol=1e-12)
    offsets = np.array([_psi(SENSED, g).min() for g in range(400)])  # the offset: uniform in [0, 2 pi / K)
    assert offsets.max() < np.pi / 2 and abs(offsets.mean() / (np.pi / 4) - 1) < 5 * 0.58 / np.sqrt(400)


def test_the_lights_depend_only_on_seed_and_generation():
    """Their angles from the start's axis: the same at another R_b, kT, realization, K of realizations; other at
    another seed or generation. The jitter, the kicks and an unsensed twin's draws are as they were."""
    psi = _psi(SENSED, 7)
    hot = replace(SENSED, rb=8.0, kT=0.01, realizations=3)
    for k in range(3):
        np.testing.assert_allclose(_psi(hot, 7, k), psi, rtol=0, atol=1e-12)
    assert not np.allclose(_psi(SENSED, 8), psi) and not np.allclose(_psi(replace(SENSED, seed=4), 7), psi)
    assert np.array_equal(generation_lights(SENSED, 7), generation_lights(SENSED, 7))
    twin = RunSpec(rb=5.0, mode="N", seed=3, steps=300)
    assert np.array_equal(generation_start(SENSED, 7), generation_start(twin, 7))


def _sensed_policies(count: int) -> list:
    genomes, config = evolved_genomes("N", 20, seed=5, inputs=sensors.inputs("direction"))
    return [compile_genome(g, config, "N") for g in genomes[:count]]


@pytest.mark.parametrize("spec", [SENSED, replace(SENSED, kT=0.01, realizations=2, directions=3)],
                         ids=["noise-free", "k-realizations"])
def test_the_sensed_fitness_is_the_mean_over_the_directions_of_single_swims_bit_for_bit(spec):
    """Against the slow path: each policy swum alone by `simulate` toward each light of each realization, the
    reward from its trajectory, numpy's mean over the directions, then over the realizations. One population
    call shares the generation's lights: a policy's fitness does not depend on the others."""
    policies = _sensed_policies(4)
    single = [[[rewards.fitness("toward", rewards.Integrals.of_trajectory(
        simulate(p, spec.params, spec.steps, generation_start(spec, 5, k), sensor="direction", light=d,
                 kicks=generation_kicks(spec, 5, realization=k)), spec.steps, d))[0] for p in policies]
        for d in generation_lights(spec, 5, k)] for k in range(spec.realizations)]
    expected = np.mean(np.mean(single, axis=1), axis=0) if spec.realizations > 1 else np.mean(single[0], axis=0)
    fitness = generation_fitness(policies, spec, 5)
    assert np.array_equal(fitness, expected)
    assert np.array_equal(generation_fitness(policies[2:3], spec, 5), fitness[2:3])
    assert len(set(np.array(single[0])[:, 0])) == spec.directions  # the directions differ: the mean is no copy
