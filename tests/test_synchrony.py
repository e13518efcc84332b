"""The arms' phases: known slips, flips and diffusion recovered from synthetic signals; mirror images and coarser
sampling change nothing; a real noise-free stroke is locked."""

from dataclasses import replace

import numpy as np
import pytest

from biflag.analysis.synchrony import diffusion, mirror_flips, protophase, slips, synchrony
from biflag.model.kernel import simulate
from biflag.model.params import TRANSIENT, Params
from biflag.model.policies import sign_policy

PERIOD = 50  # samples per stroke of the synthetic signals
SIGN = (-5.0, 8.0, 1.5)  # a sign policy that swims at R_b = 5


def _smooth_steps(n: int, times: list[int], signs: list[int], width: float = 3 * PERIOD) -> np.ndarray:
    """Whole turns (radians) gained at the given samples, each over about `width` samples (a slip of a noisy
    swimmer takes a few strokes: one flagellum beats a little faster for a while)."""
    t = np.arange(n)
    return sum(np.pi * s * (1 + np.tanh((t - t0) / (width / 4))) for t0, s in zip(times, signs))


def _arm(phase: np.ndarray, rng: np.random.Generator, jitter: float = 0.1) -> np.ndarray:
    """An arm length beating with the given phase: a stroke with a harmonic, an offset and white jitter."""
    return 9.0 + np.cos(phase) + 0.3 * np.cos(2 * phase + 0.4) + jitter * rng.standard_normal(len(phase))


def test_known_slips_in_both_directions_are_counted_with_their_signs(rng):
    n = 40 * PERIOD
    base = 2 * np.pi * np.arange(n) / PERIOD
    lag = _smooth_steps(n, [8 * PERIOD, 18 * PERIOD, 30 * PERIOD], [1, 1, -1])
    phi2 = protophase(_arm(base + lag, rng), PERIOD)
    phi3 = protophase(_arm(base, rng), PERIOD)
    assert slips(phi2 - phi3, PERIOD) == (3, 1)


def test_a_wander_of_half_a_turn_and_back_and_jitter_are_no_slips(rng):
    n = 30 * PERIOD
    base = 2 * np.pi * np.arange(n) / PERIOD
    wander = _smooth_steps(n, [10 * PERIOD], [1]) / 2 - _smooth_steps(n, [14 * PERIOD], [1]) / 2
    difference = protophase(_arm(base + wander, rng, 0.3), PERIOD) - protophase(_arm(base, rng, 0.3), PERIOD)
    assert slips(difference, PERIOD) == (0, 0)


def test_a_record_subsampled_to_a_coarser_grid_gives_the_same_slips(rng):
    """The low-pass is set in strokes, not samples: four times finer sampling (a time step a quarter as long,
    with its jitter) finds the same slips."""
    fine = 4 * PERIOD
    n = 40 * fine
    base = 2 * np.pi * np.arange(n) / fine
    lag = _smooth_steps(n, [9 * fine, 25 * fine], [1, -1], width=3 * fine)
    a, b = _arm(base + lag, rng, 0.2), _arm(base, rng, 0.2)
    on_fine = slips(protophase(a, fine) - protophase(b, fine), fine)
    on_coarse = slips(protophase(a[::4], PERIOD) - protophase(b[::4], PERIOD), PERIOD)
    assert on_fine == on_coarse == (2, 0)


def test_a_known_phase_diffusion_is_recovered_within_its_error(rng):
    """64 realizations of a phase difference that diffuses with D = 2e-3 rad^2 per sample, read through the arms'
    phases. The estimate must lie within 3 of its standard errors (from the spread over realizations) of D, and
    that error must be small enough to tell D from 0 (below D / 4)."""
    D, n = 2e-3, 60 * PERIOD
    base = 2 * np.pi * np.arange(n) / PERIOD
    differences = []
    for _ in range(64):
        walk = np.cumsum(np.sqrt(2 * D) * rng.standard_normal(n))
        differences.append(protophase(_arm(base + walk, rng), PERIOD) - protophase(_arm(base, rng), PERIOD))
    estimate, se = diffusion(differences, 1.0, PERIOD)
    assert abs(estimate - D) < 3 * se and se < D / 4


def test_a_locked_difference_has_a_diffusion_consistent_with_zero_never_significantly_negative(rng):
    """Two arms locked to each other with jitter that does not accumulate (an Ornstein-Uhlenbeck offset that
    relaxes within a stroke): D within 2 standard errors of 0 (of either sign), in each of 5 seeded sets."""
    n = 40 * PERIOD
    base = 2 * np.pi * np.arange(n) / PERIOD
    for _ in range(5):
        differences = []
        for _ in range(32):
            offset = np.zeros(n)
            for i in range(1, n):
                offset[i] = 0.9 * offset[i - 1] + 0.05 * rng.standard_normal()
            differences.append(protophase(_arm(base + offset, rng), PERIOD) - protophase(_arm(base, rng), PERIOD))
        estimate, se = diffusion(differences, 1.0, PERIOD)
        assert abs(estimate) < 2 * se


def _triangle(area_sign: np.ndarray) -> np.ndarray:
    """Bead positions (n, 3, 2) whose triangle has the given orientation at each sample."""
    n = len(area_sign)
    pos = np.zeros((n, 3, 2))
    pos[:, 1, 0], pos[:, 1, 1] = 8.0, 1.5 * area_sign
    pos[:, 2, 0], pos[:, 2, 1] = 7.0, -1.5 * area_sign
    return pos


def test_a_sustained_mirror_flip_is_one_flip_and_a_brief_crossing_none():
    sign = np.ones(20 * PERIOD)
    sign[5 * PERIOD:5 * PERIOD + PERIOD // 3] = -1  # back within a third of a stroke: no flip
    sign[12 * PERIOD:] = -1  # and stays: one flip
    assert mirror_flips(_triangle(sign), PERIOD) == 1
    assert mirror_flips(_triangle(np.ones(10 * PERIOD)), PERIOD) == 0


@pytest.fixture(scope="module")
def noisy_stroke():
    params = Params(R_b=5.0, kT=0.05)
    return simulate(sign_policy(*SIGN), params, 20_000, params.initial_positions())


def _period_steps(traj) -> int:
    quiet = simulate(sign_policy(*SIGN), replace(traj.params, kT=0.0), 20_000)
    return int(round(1 / synchrony(quiet, 200, TRANSIENT).frequency / traj.params.dt))


def test_a_trajectory_and_its_mirror_image_have_the_same_phases_slips_and_flips(noisy_stroke):
    period = _period_steps(noisy_stroke)
    mirrored = replace(noisy_stroke, positions=noisy_stroke.positions * np.array([1.0, -1.0]))
    a, b = synchrony(noisy_stroke, period, TRANSIENT), synchrony(mirrored, period, TRANSIENT)
    assert np.allclose(a.difference, b.difference, rtol=0, atol=1e-9)
    assert (a.strokes, a.slips, a.net_slips, a.flips) == pytest.approx((b.strokes, b.slips, b.net_slips, b.flips))


def test_a_noise_free_stroke_is_locked_without_slips_or_flips():
    params = Params(R_b=5.0)
    traj = simulate(sign_policy(*SIGN), params, 20_000)
    s = synchrony(traj, 200, TRANSIENT)
    period = 1 / s.frequency / params.dt
    s = synchrony(traj, int(round(period)), TRANSIENT)
    assert s.locking > 0.999 and (s.slips, s.flips) == (0, 0) and s.strokes > 20
