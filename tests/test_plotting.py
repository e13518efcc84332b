"""Every figure function draws on small inputs, labels its axes and writes PNG and PDF, the same PNG bytes from
data that differ in their last bits."""

import dataclasses
from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pytest

from biflag.figures import plotting
from biflag.model.kernel import simulate
from biflag.model.params import Params
from biflag.model.policies import sign_policy


@pytest.fixture(scope="module")
def stroke():
    return simulate(sign_policy(-5.0, 8.0, 1.5), Params(R_b=5.0), 6000)


@pytest.fixture(scope="module")
def comparison(stroke):
    from biflag.analysis import circular

    return circular.compare(stroke)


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


def test_circular_figure(tmp_path, comparison):
    _check(plotting.fig_circular({5.0: comparison, 6.0: comparison}, 5.0), tmp_path, "figcmp")


def test_policy_figure(tmp_path, stroke):
    from biflag.analysis import gaits, policy_maps

    p = stroke.params
    pol = sign_policy(-5.0, 8.0, 1.5)
    maps = {(5.0, "S"): policy_maps.policy_map(pol, p, n=30), (5.0, "N"): policy_maps.policy_map(pol, p, n=30)}
    orbit = gaits.Gait.from_trajectory(stroke).arm_orbit
    fig = plotting.fig_policy(maps, {(5.0, "N"): orbit}, p.f_max)
    assert len(fig.axes) == 7  # 2 x 3 maps and the colour bar
    _check(fig, tmp_path, "fig_policy")


#: Inputs that are parameters (exact everywhere), not computed: another CPU leaves them alone.
PARAMETERS = {"rb", "mode", "kT", "dipole_max", "realizations", "overlapping", "params"}


def perturbed(data):
    """data with every computed float scaled by 1 +- 1e-12: another CPU's last bits. The sign is the float's last
    bit, so that equal values stay equal (as the same arithmetic keeps them on any CPU: l12 = l13 of an S stroke)."""
    if isinstance(data, dict):
        return {k: v if k in PARAMETERS else perturbed(v) for k, v in data.items()}
    if isinstance(data, list | tuple):
        return type(data)(perturbed(v) for v in data)
    if isinstance(data, SimpleNamespace):
        return SimpleNamespace(**perturbed(vars(data)))
    if dataclasses.is_dataclass(data):
        return dataclasses.replace(data, **{f.name: perturbed(getattr(data, f.name))
                                            for f in dataclasses.fields(data) if f.name not in PARAMETERS})
    if isinstance(data, float | np.ndarray):
        last_bit = np.asarray(data, dtype=float).view(np.uint64) & 1
        return data * (1 + 1e-12 * np.where(last_bit, 1.0, -1.0))
    return data


def same_png(figure, data, parameters, folder) -> bool:
    """Whether figure(*data, *parameters) and figure(*perturbed(data), *parameters) save to the same PNG bytes."""
    drawn = []
    for name, inputs in (("exact", data), ("perturbed", perturbed(data))):
        fig = figure(*inputs, *parameters)
        drawn.append(plotting.save(fig, folder, name, formats=("png",))[0].read_bytes())
        plt.close(fig)
    return drawn[0] == drawn[1]


def _paper_inputs(stroke, comparison):
    """Per figure checked, its data and its parameters."""
    from biflag.analysis import gaits, policy_maps

    maps = {(5.0, "S"): policy_maps.policy_map(sign_policy(-5.0, 8.0, 1.5), stroke.params, n=30)}
    orbits = {(5.0, "S"): gaits.Gait.from_trajectory(stroke).arm_orbit}
    return {plotting.fig_arm_lengths: (({"S": stroke},), ()),
            plotting.fig_circular: (({5.0: comparison, 6.0: comparison},), (5.0,)),
            plotting.fig_policy: ((maps, orbits), (stroke.params.f_max,))}


@pytest.mark.parametrize("figure", [plotting.fig_arm_lengths, plotting.fig_circular, plotting.fig_policy],
                         ids=lambda f: f.__name__)
def test_figures_are_the_same_bytes_when_the_data_change_in_their_last_bits(figure, stroke, comparison, tmp_path):
    """Another CPU may compute the data differently in their last bits (numpy and its BLAS pick their kernels by
    CPU): the PNG must not change (an autoscaled limit moved an axis box's edge by a pixel). The kinds of axes the
    studies' figures lack: 3D, a constrained layout with a colour bar, a bar chart and an aspect ratio fixed. Not
    drawn here, to save time: the others, whose kinds of axes are these or the studies' (fig. 5's streamlines are
    the studies' flow figure's)."""
    assert same_png(figure, *_paper_inputs(stroke, comparison)[figure], tmp_path)
