"""Policy maps, the fit of the analytic policy, and its CMA-ES optimisation."""

from __future__ import annotations

import neat
import numpy as np
import pytest
from neat.activations import tanh_activation
from neat.aggregations import sum_aggregation

from biflag.analysis.policy_maps import (
    MARGIN,
    AnalyticPolicy,
    best_thresholds,
    fit_analytic,
    optimise_analytic,
    policy_map,
)
from biflag.model.hydro import check_no_overlap
from biflag.model.kernel import simulate
from biflag.model.metrics import NoStroke, fitness, speed
from biflag.model.params import ANALYSIS_STEPS, Params
from biflag.model.policies import compile_genome, compile_network, forces_at, sign_policy

PARAMS = Params(R_b=5)
SIGN = (-5.0, 8.0, 1.5)


def test_map_of_the_sign_policy_is_its_formula():
    l_a, l_b, c_a = SIGN
    m = policy_map(sign_policy(*SIGN), PARAMS)
    assert m.forces.shape == (3, 200, 200)
    assert (m.l12[0], m.l12[-1]) == (PARAMS.l_bf_min - MARGIN, PARAMS.l_bf_max + MARGIN)
    assert (m.l23[0], m.l23[-1]) == (PARAMS.l_ff_min - MARGIN, PARAMS.l_ff_max + MARGIN)
    L12, L23 = np.meshgrid(m.l12, m.l23)
    ok = ~np.isnan(m.forces[0])
    assert 0.5 < ok.mean() < 1  # a real part is masked, most is not
    f_bf = -PARAMS.f_max * np.sign(L23 - c_a * L12 - l_a)
    np.testing.assert_array_equal(m.forces[0][ok], f_bf[ok])
    np.testing.assert_array_equal(m.forces[1][ok], f_bf[ok])
    np.testing.assert_array_equal(m.forces[2][ok], PARAMS.f_max * np.sign(L12 - l_b)[ok])
    assert np.all(np.isnan(m.forces[:, ~ok]))


def test_map_of_a_network_is_neat_pythons_activate(evolved, rng):
    genomes, config = evolved["N"]
    genome = max(genomes, key=lambda g: len(g.nodes))
    net = neat.nn.FeedForwardNetwork.create(genome, config)
    m = policy_map(compile_genome(genome, config, "N"), PARAMS, n=30)
    ok = np.argwhere(~np.isnan(m.forces[0]))
    for i, j in ok[rng.choice(len(ok), 40, replace=False)]:
        expected = PARAMS.f_max * np.array(net.activate([m.l12[j], m.l12[j], m.l23[i]]))
        np.testing.assert_allclose(m.forces[:, i, j], expected, rtol=0, atol=1e-12)


def test_masked_points_are_the_shapes_no_swimmer_has():
    """NaN exactly where no isosceles triangle l12 = l13, l23 of non-overlapping beads exists."""
    m = policy_map(sign_policy(*SIGN), PARAMS, n=60, l12_range=(2.0, 14.0), l23_range=(0.5, 20.0))
    impossible = np.zeros((60, 60), dtype=bool)
    for i, l23 in enumerate(m.l23):
        for j, l12 in enumerate(m.l12):
            if l23 / 2 > l12:
                impossible[i, j] = True
                continue
            x = np.sqrt(l12**2 - (l23 / 2) ** 2)
            try:
                check_no_overlap(np.array([[0, 0], [x, l23 / 2], [x, -l23 / 2]]), PARAMS.radii)
            except ValueError:
                impossible[i, j] = True
    assert 0.1 < impossible.mean() < 0.9
    np.testing.assert_array_equal(np.isnan(m.forces[0]), impossible)


def test_the_default_map_covers_every_shape_of_a_stroke():
    m = policy_map(sign_policy(*SIGN), PARAMS)
    arms = simulate(sign_policy(*SIGN), PARAMS, ANALYSIS_STEPS).arm_lengths
    assert m.l12[0] < arms[:, :2].min() and arms[:, :2].max() < m.l12[-1]
    assert m.l23[0] < arms[:, 2].min() and arms[:, 2].max() < m.l23[-1]


def test_best_thresholds_is_the_brute_force_optimum(rng):
    x = np.round(rng.normal(size=(4, 300)), 1)  # ties among the values
    above = rng.normal(size=300) + 0.8 * x[0] > 0
    thresholds, agreement = best_thresholds(x, above)
    for row, t, a in zip(x, thresholds, agreement):
        values = np.unique(row)
        candidates = (values[1:] + values[:-1]) / 2
        brute = max(np.mean((row > c) == above) for c in candidates)
        assert a == pytest.approx(brute, abs=1e-15)
        assert np.mean((row > t) == above) == pytest.approx(a, abs=1e-15)
        assert not np.any(row == t)


@pytest.mark.parametrize("truth", [SIGN, (-3.0, 8.2, 1.234)])  # the second slope is off the c_a grid
def test_fit_recovers_a_sign_policy_fitted_to_itself(truth):
    l_a, l_b, c_a = truth
    fit = fit_analytic(sign_policy(*truth), PARAMS)
    assert fit.agreement_f12 == fit.agreement_f13 == fit.agreement_f23 == 1.0
    # The stroke crosses each boundary in two places ~6 R_f apart, each pinned to an Euler step (~0.05 R_f).
    assert fit.l_b == pytest.approx(l_b, abs=0.02)
    assert fit.c_a == pytest.approx(c_a, abs=0.02)
    assert fit.l_a == pytest.approx(l_a, abs=0.25)
    assert fit.speed == speed(simulate(sign_policy(*truth), PARAMS, ANALYSIS_STEPS))
    assert fit.fitted_speed == pytest.approx(fit.speed, rel=1e-3)
    assert (fit.policy.floats == [fit.l_a, fit.l_b, fit.c_a]).all()


def test_fit_of_a_smooth_network_recovers_its_switching_lines():
    """A tanh network approximating the analytic policy is fitted back to the analytic one."""
    l_a, l_b, c_a, gain = -4.0, 8.5, 1.4, 4.0
    evals = [
        (0, tanh_activation, sum_aggregation, gain * l_a, gain, [(-1, c_a), (-3, -1.0)]),
        (1, tanh_activation, sum_aggregation, -gain * l_b, gain, [(-1, 1.0)]),
    ]
    net = compile_network(neat.nn.FeedForwardNetwork([-1, -2, -3], [0, 1], evals), "S")
    fit = fit_analytic(net, PARAMS)
    assert fit.agreement_f12 > 0.999 and fit.agreement_f23 > 0.999
    assert (fit.l_a, fit.l_b, fit.c_a) == pytest.approx((l_a, l_b, c_a), abs=0.3)
    assert fit.fitted_speed == pytest.approx(fit.speed, rel=0.05)


def test_the_fit_scores_an_n_policys_second_flagellum_on_its_own():
    """An N network whose f13 is its f12 negated: the (symmetric) fit describes arm 12 and misses arm 13 throughout."""
    l_a, l_b, c_a, gain = -4.0, 8.5, 1.4, 4.0
    evals = [
        (0, tanh_activation, sum_aggregation, gain * l_a, gain, [(-1, c_a), (-3, -1.0)]),
        (2, tanh_activation, sum_aggregation, -gain * l_a, gain, [(-1, -c_a), (-3, 1.0)]),
        (1, tanh_activation, sum_aggregation, -gain * l_b, gain, [(-1, 1.0)]),
    ]
    fit = fit_analytic(compile_network(neat.nn.FeedForwardNetwork([-1, -2, -3], [0, 2, 1], evals), "N"), PARAMS)
    assert fit.agreement_f12 > 0.999 and fit.agreement_f23 > 0.999 and fit.agreement_f13 < 0.001


def test_cma_optimisation_is_reproducible_and_never_worse_than_its_start():
    kwargs = dict(start=SIGN, evaluations=96, popsize=8)
    a, b = optimise_analytic(PARAMS, seed=3, **kwargs), optimise_analytic(PARAMS, seed=3, **kwargs)
    assert a == b
    c = optimise_analytic(PARAMS, seed=4, **kwargs)
    assert (a.l_a, a.l_b, a.c_a) != (c.l_a, c.l_b, c.c_a)  # the seed is used
    assert a.evaluations >= 96
    assert a.fitness > a.start_fitness  # (-5, 8, 1.5) is not the optimum: CMA must find better
    # The reported numbers are those of the reported parameters, from the paper's initial shape.
    traj = simulate(sign_policy(*SIGN), PARAMS, 10_000)
    assert a.start_fitness == pytest.approx(fitness(traj), rel=1e-12)
    assert a.fitness == pytest.approx(fitness(simulate(a.policy, PARAMS, 10_000)), rel=1e-12)
    assert a.speed == speed(simulate(a.policy, PARAMS, ANALYSIS_STEPS))
    assert a.start_speed == speed(simulate(sign_policy(*SIGN), PARAMS, ANALYSIS_STEPS))


def test_the_f12_boundary_at_l_b_is_that_of_the_policy():
    """l23_at_l_b is where the policy's f12 flips along l12 = l_b (AnalyticPolicy, shared by the fit and the optimum)."""
    analytic = AnalyticPolicy(l_a=-4.3, l_b=8.2, c_a=1.3)
    step = 1e-9
    below, above = (forces_at(analytic.policy, 1.0, np.array([[8.2, 8.2, analytic.l23_at_l_b + d]]))[0, 0]
                    for d in (-step, step))
    assert below == 1.0 and above == -1.0


def test_a_policy_at_rest_has_no_speed_and_nothing_to_fit():
    """Issue 34's sign policy comes to rest at R_b = 7: its stroke speed is NaN, never a number, and no fit."""
    params, still = Params(R_b=7), (-4.05, 8.97, -0.79)
    with pytest.raises(NoStroke, match="the swimmer stops"):
        fit_analytic(sign_policy(*still), params)
    optimum = optimise_analytic(params, start=still, evaluations=16, popsize=8)
    assert np.isnan(optimum.start_speed)
