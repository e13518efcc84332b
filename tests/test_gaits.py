"""Gaits: the window is the metrics' window, orbits close, symmetry measures, physical units."""

from __future__ import annotations

import math

import neat
import numpy as np
import pytest
from neat.activations import tanh_activation
from neat.aggregations import sum_aggregation

from biflag.analysis.gaits import Gait, gait, physical
from biflag.data import results
from biflag.model.kernel import simulate
from biflag.model.metrics import NoStroke, stroke_crossings
from biflag.model.params import Params
from biflag.model.policies import Policy, compile_network, sign_policy

PARAMS = Params(R_b=5)
SIGN = (-5.0, 8.0, 1.5)


def threshold_network(l_a12: float, l_a13: float, l_b: float, c_a: float, gain: float = 10.0) -> Policy:
    """An N network close to the analytic policy, with its own threshold l_a for each body-flagellum arm.

    neat-python's node value is tanh(2.5 (bias + response * sum)): f12 ~ sign(c_a l12 + l_a12 - l23),
    f13 ~ sign(c_a l13 + l_a13 - l23), f23 ~ sign(l12 - l_b). Unequal l_a12, l_a13 give a lopsided stroke.
    """
    evals = [
        (0, tanh_activation, sum_aggregation, gain * l_a12, gain, [(-1, c_a), (-3, -1.0)]),
        (1, tanh_activation, sum_aggregation, gain * l_a13, gain, [(-2, c_a), (-3, -1.0)]),
        (2, tanh_activation, sum_aggregation, -gain * l_b, gain, [(-1, 1.0)]),
    ]
    return compile_network(neat.nn.FeedForwardNetwork([-1, -2, -3], [0, 1, 2], evals), "N")


@pytest.fixture(scope="module")
def sign_traj():
    return simulate(sign_policy(*SIGN), PARAMS, 13000)


@pytest.fixture(scope="module")
def gaits(sign_traj) -> dict[str, Gait]:
    return {
        "sign": Gait.from_trajectory(sign_traj),
        "symmetric network": gait(threshold_network(-5, -5, 8, 1.5), PARAMS),
        "lopsided network": gait(threshold_network(-5, -4, 8, 1.5), PARAMS),
    }


def test_window_is_the_metrics_window(sign_traj, gaits):
    g = gaits["sign"]
    np.testing.assert_array_equal(g.time[g.bounds], stroke_crossings(sign_traj, 3000))
    assert g.periods == g.metrics["periods"] >= 10
    inner = np.setdiff1d(np.arange(len(g.time)), g.bounds)
    steps = np.rint(g.time[inner] / PARAMS.dt).astype(int)
    np.testing.assert_allclose(g.time[inner], sign_traj.time[steps], rtol=1e-14)
    np.testing.assert_array_equal(g.positions[inner], sign_traj.positions[steps])
    np.testing.assert_allclose(g.arm_lengths[inner], sign_traj.arm_lengths[steps], rtol=1e-14)
    np.testing.assert_array_equal(g.active[inner], sign_traj.active[steps])
    assert np.all(np.diff(g.time) > 0) and np.all(np.diff(g.time) <= PARAMS.dt + 1e-9)


@pytest.mark.parametrize("name", ["sign", "lopsided network"])
def test_orbits_close_after_one_period(gaits, name):
    g = gaits[name]
    arms, forces = g.arm_orbit, g.force_orbit
    extent = np.ptp(arms, axis=0)
    assert np.all(extent > 5)  # a real stroke, not a shape at rest
    # One Euler step moves an arm by up to ~0.05 R_f: a boundary off by a step would show.
    np.testing.assert_allclose(arms[0], arms[-1], rtol=0, atol=1e-3 * extent.min())
    np.testing.assert_allclose(forces[0], forces[-1], rtol=0, atol=1e-6 * PARAMS.f_max)
    duration = g.time[g.period()][-1] - g.time[g.period()][0]
    assert duration == pytest.approx(g.metrics["period"], rel=2e-3)
    assert len(arms) == len(forces) == pytest.approx(g.metrics["period"] / PARAMS.dt, abs=2)


def test_symmetric_strokes_measure_zero_and_a_lopsided_one_does_not(gaits):
    for name in ("sign", "symmetric network"):
        assert max(gaits[name].symmetry.values()) < 1e-12, name
    lopsided = gaits["lopsided network"].symmetry
    assert min(lopsided.values()) > 0.2
    assert gaits["lopsided network"].metrics["speed"] > 0  # it still swims: a gait, not a failure


def test_a_tilted_start_is_symmetric_about_its_own_swimming_axis():
    """A noisy start turns the sign-policy swimmer off the lab x axis; its stroke stays mirror-symmetric."""
    g = gait(sign_policy(*SIGN), PARAMS, jitter=0.3, seed=4)
    y2, y3 = g.positions[:, 1, 1], g.positions[:, 2, 1]
    assert np.sqrt(np.mean((y2 + y3) ** 2)) > 0.05  # in the lab frame the flagella are not mirror images
    assert max(g.symmetry.values()) < 1e-8


def test_body_frame_does_not_depend_on_the_lab_frame():
    """Rotating and shifting the initial shape rotates and shifts the lab paths but not the body-frame ones."""
    policy = threshold_network(-5, -4, 8, 1.5)
    pos0 = PARAMS.initial_positions(0.1, np.random.default_rng(1))
    angle = 0.5
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    g0 = gait(policy, PARAMS, pos0=pos0)
    g1 = gait(policy, PARAMS, pos0=pos0 @ rot.T + [3.0, -2.0])
    assert g1.positions.shape == g0.positions.shape
    assert np.abs(g1.positions - g0.positions).max() > 1
    np.testing.assert_allclose(g1.body_frame, g0.body_frame, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(g0.body_frame[:, 0], 0)
    np.testing.assert_allclose(
        np.linalg.norm(g0.body_frame, axis=-1), np.linalg.norm(g0.positions - g0.positions[:, :1], axis=-1),
        rtol=1e-12, atol=1e-12,
    )
    # The body swims along +x of the body frame: the flagella lie ahead of it on average.
    assert g0.body_frame[:, 1:, 0].mean() > 0


def test_a_policy_without_a_stroke_is_refused():
    with pytest.raises(NoStroke, match=r"the swimmer stops \(arm amplitude .* R_f after step 3000\): no stroke"):
        gait(sign_policy(-6.0, 7.5, 1.6), PARAMS)


_RB5_S = results.DATA / "runs" / "rb5_S_seed0"


@pytest.mark.skipif(not _RB5_S.exists(), reason="data/ holds no trained runs")
def test_a_shipped_genome_that_stops_at_another_body_size_has_no_gait():
    """Issue 34: rb5_S_seed0 at R_b = 6 comes to rest (its arms flicker by rounding), once a 5.10 % efficient gait."""
    traj = simulate(results.Run(_RB5_S).policy(), Params(R_b=6), 13000)
    assert np.ptp(traj.arm_lengths[3000:], axis=0).max() < 1e-10
    with pytest.raises(NoStroke, match="the swimmer stops"):
        Gait.from_trajectory(traj)


def test_physical_units_are_the_papers():
    """Sec. 4.1: tau -> 0.0037 s and v0 -> 530 um/s; R_f -> 1 um."""
    m = {"period": PARAMS.tau, "frequency": 1 / PARAMS.tau, "speed": PARAMS.v0, "d_power": 2.0, "d_recov": 0.5}
    phys = physical(m)
    assert phys["period_s"] == pytest.approx(0.0037, abs=1e-4)
    assert phys["frequency_hz"] == pytest.approx(1 / phys["period_s"], rel=1e-12)
    assert phys["speed_um_s"] == pytest.approx(530, rel=2e-3)
    assert phys["d_power_um"] == pytest.approx(2.0) and phys["d_recov_um"] == pytest.approx(0.5)


def test_physical_stroke_of_the_analytic_policy_is_the_papers_order(gaits):
    """At R_b = 5 the paper finds ~21 1/s and ~11 um/s for trained networks; the analytic policy is close."""
    phys = physical(gaits["sign"].metrics)
    assert 10 < phys["frequency_hz"] < 40
    assert 5 < phys["speed_um_s"] < 20
