"""Every figure function draws on small inputs, labels its axes and writes PNG and PDF."""

import numpy as np
import pytest

from biflag import plotting
from biflag.model import simulate
from biflag.params import Params
from biflag.policies import sign_policy


@pytest.fixture(scope="module")
def stroke():
    return simulate(sign_policy(-5.0, 8.0, 1.5), Params(R_b=5.0), 6000)


def _check(fig, tmp_path, name):
    axes = [ax for ax in fig.axes if ax.get_visible() and ax.axison]
    assert any(ax.get_xlabel() for ax in axes) and any(ax.get_ylabel() for ax in axes)
    assert all(ax.get_xlabel() or ax.get_ylabel() or ax.get_title() for ax in axes)  # shared axes: labelled once
    for path in plotting.save(fig, tmp_path, name):
        assert path.stat().st_size > 1000


def test_model_sketch(tmp_path):
    _check(plotting.fig_model_sketch(Params(R_b=6.0)), tmp_path, "fig1")


def test_training_curves(tmp_path, rng):
    curves = {(6.0, m): [np.cumsum(rng.random(50)) for _ in range(3)] for m in "SN"}
    fig = plotting.fig_training_curves(curves)
    assert len(fig.axes) == 2
    _check(fig, tmp_path, "figB")


def test_network_drawing(tmp_path, evolved):
    genomes, config = evolved["N"]
    genome = max(genomes, key=lambda g: len(g.nodes))
    fig = plotting.fig_network(genome, config, "N")
    labels = {t.get_text() for t in fig.axes[0].texts}
    assert {"$l_{12}$", "$l_{23}$", "$f^a_{12}$", "$f^a_{23}$"} <= labels
    for path in plotting.save(fig, tmp_path, "figBe"):
        assert path.stat().st_size > 1000


def test_performance(tmp_path):
    rows = [dict(rb=rb, mode=m, frequency=0.02 / rb, speed=0.01, power_ratio=0.7, efficiency=0.002)
            for rb in (4.0, 5.0, 6.0) for m in "SN"]
    _check(plotting.fig_performance(rows, {5.0: 0.005}), tmp_path, "fig2")


def test_gait_figures(tmp_path, stroke):
    _check(plotting.fig_trajectories(stroke), tmp_path, "figA")
    _check(plotting.fig_arm_lengths({"S": stroke}), tmp_path, "fig3")
    _check(plotting.fig_active_forces({"S": stroke}), tmp_path, "fig4")


def test_flow_figure(tmp_path, stroke):
    from biflag.analysis import flows

    grid = flows.body_grid(20.0, 30)
    coarse = flows.body_grid(20.0, 12)
    fig = plotting.fig_flows(flows.flow_snapshots(stroke, grid), grid, flows.averaged_flow(stroke, coarse), coarse,
                             flows.dipole_cycle(stroke), stroke.params.radii)
    assert len(fig.axes) >= 8
    _check(fig, tmp_path, "fig5")


def test_circular_figure(tmp_path, stroke):
    from biflag.analysis import circular

    cmp = circular.compare(stroke)
    _check(plotting.fig_circular({5.0: cmp, 6.0: cmp}, 5.0), tmp_path, "figcmp")


def test_policy_figure(tmp_path, stroke):
    from biflag.analysis import gaits, policy_maps

    p = stroke.params
    pol = sign_policy(-5.0, 8.0, 1.5)
    maps = {(5.0, "S"): policy_maps.policy_map(pol, p, n=30), (5.0, "N"): policy_maps.policy_map(pol, p, n=30)}
    orbit = gaits.Gait.from_trajectory(stroke).arm_orbit
    fig = plotting.fig_policy(maps, {(5.0, "N"): orbit}, p.f_max)
    assert len(fig.axes) == 7  # 2 x 3 maps and the colour bar
    _check(fig, tmp_path, "fig_policy")
