"""A generation's start positions and thermal realizations: pure functions of (seed, generation, realization);
the fitness over K realizations."""

import numpy as np

from biflag.model import metrics
from biflag.model.kernel import simulate
from biflag.model.policies import sign_policy
from biflag.training.protocol import generation_fitness, generation_kicks, generation_start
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
