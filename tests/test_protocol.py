"""A generation's start positions and thermal realization: pure functions of (seed, generation)."""

import numpy as np

from biflag.protocol import generation_kicks, generation_start
from biflag.runfiles import RunSpec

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
