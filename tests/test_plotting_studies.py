"""The studies' figures (notebooks 08, 09) draw what they are given."""

from types import SimpleNamespace

import numpy as np
import pytest
from test_plotting import same_png

from biflag.analysis import flows, noise
from biflag.figures import plotting, studies


def _row(rb, mode, scale):
    keys = ("efficiency", "speed", "power_ratio", "frequency")
    return {"rb": rb, "mode": mode, **{k: scale * 0.01 for k in keys},
            **{f"speed_trained_{k}": scale * 0.008 for k in keys}}


def test_efficiency_figure_draws_s_as_lines_and_n_as_points(tmp_path):
    rows = [_row(rb, "S", 1.0) for rb in (3.0, 4.0, 5.0)] + [_row(5.0, "N", 1.5)]
    analytic = [{"rb": rb, "efficiency": 0.002, "speed": 0.01} for rb in (3.0, 5.0)]
    fig = studies.fig_efficiency(rows, analytic)
    efficiency = fig.axes[0]
    drawn = {line.get_label(): line for line in efficiency.lines}
    assert list(drawn["trained for efficiency"].get_xdata()) == [3.0, 4.0, 5.0]
    assert list(drawn["N, trained for efficiency"].get_ydata()) == [100 * 1.5 * 0.01]
    assert list(drawn["N, trained for speed"].get_ydata()) == [100 * 1.5 * 0.008]
    assert "N, trained for efficiency" not in {line.get_label() for line in
                                               studies.fig_efficiency(rows[:3], analytic).axes[0].lines}
    assert all(p.stat().st_size > 1000 for p in plotting.save(fig, tmp_path, "eff"))


def test_window_means_figure_draws_the_series_and_both_scatters(tmp_path):
    t = np.linspace(0, 100, 500)
    series = {"time": t, "p": 30 * np.sin(t), "weights": 2 * np.sin(np.pi * t / 100) ** 2, "window_mean": -2.1,
              "tapered_mean": 1.7, "stroke_mean": 1.68, "dipole_max": -2.0}
    dipoles = [{"dipole_max": x, "window_dipole": x - 0.3, "stroke_dipole": x + 3} for x in (-2.0, 0.0, 3.0)]
    efficiencies = [{"window_efficiency": 0.003, "tapered_efficiency": 0.002, "stroke_efficiency": e}
                    for e in (0.002, None)]
    fig = studies.fig_window_means(series, dipoles, efficiencies)
    a, b, c = (ax for ax in fig.axes if ax.get_xlabel())
    assert {"plain window mean: -2.10", "strokes' $\\bar p$: +1.68", "tapered running mean"} <= {
        line.get_label() for line in a.lines}
    assert a.get_ylim()[0] < -2.1 and a.get_ylim()[1] > 1.7 and "spans -30 to +30" in a.get_title()
    assert len(b.lines[1].get_xdata()) == 3 and len(c.lines[0].get_xdata()) == 1  # the run without a stroke left out
    assert all(p.stat().st_size > 1000 for p in plotting.save(fig, tmp_path, "windows"))


def test_noise_speed_figure_draws_every_level_and_marks_where_every_realization_overlapped(tmp_path):
    def row(kT, overlapping, speed):
        return {"kT": kT, "realizations": 4, "overlapping": overlapping, "overlap_fraction": overlapping / 40,
                "fitness": 0.01 - kT, "fitness_se": 1e-4, "speed": speed, "speed_se": 1e-4, "frequency": 0.03,
                "frequency_se": 1e-4}
    rows = [row(0.0, 0, 0.010), row(1e-3, 0, 0.009), row(3e-3, 2, 0.008), row(1e-2, 4, 0.002)]
    fig = studies.fig_noise_speed({(5.0, "S"): rows})
    speed, overlaps = fig.axes[1], fig.axes[3]
    assert speed.get_ylabel().startswith("stroke-averaged speed")
    assert np.allclose(speed.lines[0].get_ydata(), [0.9, 0.8, 0.2])  # every noisy level, relative to kT = 0
    points = [line for line in overlaps.lines if line.get_marker() == "o" and len(line.get_xdata())]
    filled, hollow = ({tuple(line.get_xdata()): line.get_ydata() for line in points if
                       (line.get_markerfacecolor() == "white") == open_} for open_ in (False, True))
    assert list(filled) == [(1e-3, 3e-3)] and np.allclose(filled[(1e-3, 3e-3)], [0.0, 0.05])
    assert list(hollow) == [(1e-2,)]  # every realization overlapped there
    assert all(p.stat().st_size > 1000 for p in plotting.save(fig, tmp_path, "noise"))


def test_noise_training_figure_draws_a_column_per_body_size_and_mode_and_the_fitted_boundary(tmp_path):
    def row(rb, mode, kT, seeds_gain_se=1e-4):
        fits = {f"{prefix}_{key}": value for prefix in ("fit", "quiet_fit")
                for key, value in (("l_b", 8.0), ("l23_at_l_b", 6.5), ("c_a", 1.4))}
        return {"rb": rb, "mode": mode, "kT": kT, "trained": 0.012, "trained_se": 1e-4, "quiet": 0.011,
                "quiet_se": 1e-4, "gain": 0.001, "gain_se": 5e-5, "seeds_gain": 0.0005, "seeds_gain_se": seeds_gain_se,
                **fits, "fit_l23_at_l_b": 6.5 + kT}
    rows = [row(5.0, "S", kT) for kT in (1e-2, 4e-4)] + [row(8.0, "N", 3e-3, float("nan"))]
    fig = studies.fig_noise_training(rows)
    assert len(fig.axes) == 8 and [ax.get_title() for ax in fig.axes[:2]] == ["$R_b = 5$, S", "$R_b = 8$, N"]
    thresholds = {line.get_label(): line for line in fig.axes[4].lines}
    boundary = thresholds["$l_{23}$ of the $f_{12}$ boundary at $l_b$ (noise-trained)"]
    assert list(boundary.get_xdata()) == [4e-4, 1e-2] and list(boundary.get_ydata()) == [6.5004, 6.51]  # by kT
    assert all(p.stat().st_size > 1000 for p in plotting.save(fig, tmp_path, "trained"))


def _study_inputs(rng):
    """Per study figure, its data and its parameters, shaped like the notebooks' (noisy values, nothing round)."""
    levels = (0.0, 4.1e-4, 3e-3, 1e-2, 4.1e-2)

    def robust_row(kT, rb):
        u = rng.random(9)
        overlapping = int(32 * min(1.0, 30 * kT))
        return {"kT": kT, "realizations": 32, "overlapping": overlapping, "overlap_fraction": overlapping * u[0] / 320,
                "fitness": 0.012 * (1 - 20 * kT * u[1]) / rb, "fitness_se": 1e-4 * u[2], "speed": 0.01 - kT * u[3],
                "speed_se": 1e-4 * u[4], "frequency": 0.03 * (1 + kT * u[5]), "frequency_se": 1e-4 * u[6],
                "locking": 1 - 10 * kT * u[7], "slips_per_stroke": 10 * kT * u[8] if kT > 1e-3 else 0.0,
                "differences": rng.normal(0, 0.3 + 30 * kT, 400)}
    robust = {(rb, "N"): [robust_row(kT, rb) for kT in levels] for rb in (5.0, 8.0)}

    def comparison(rb, mode, kT):
        fits = {f"{prefix}_{key}": value * (1 + 0.05 * rng.standard_normal()) for prefix in ("fit", "quiet_fit")
                for key, value in (("l_b", 8.0), ("l23_at_l_b", 6.5), ("c_a", 1.4))}
        return {"rb": rb, "mode": mode, "kT": kT, **fits, **{k: s * rng.random() for k, s in (
            ("trained", 0.012), ("trained_se", 1e-4), ("quiet", 0.011), ("quiet_se", 1e-4), ("gain", 1e-3),
            ("gain_se", 1e-4), ("seeds_gain", 5e-4), ("seeds_gain_se", 1e-4))}}
    comparisons = [comparison(8.0, "N", kT) for kT in levels[1:4]]
    selection = [noise.SelectionNoise(rb, mode, kT, 10, 32, 1e-3 * (1 + rng.random()), 3e-4 * (1 + rng.random()))
                 for rb in (5.0, 8.0) for mode in ("S", "N") for kT in levels[1:4]]

    def stroke(rb, mode):
        keys = ("efficiency", "speed", "power_ratio", "frequency")
        return {"rb": rb, "mode": mode, **{k: 0.01 * rng.random() for k in keys},
                **{f"speed_trained_{k}": 0.01 * rng.random() for k in keys}}
    rows = [stroke(rb, "S") for rb in (3.0, 4.0, 5.0, 6.0)] + [stroke(5.0, "N")]
    analytic = [{"rb": rb, "efficiency": 0.004 * rng.random(), "speed": 0.01 * rng.random()} for rb in (3.0, 4.0, 5.0)]

    t = np.arange(10_000) * 0.1
    series = {"time": t, "p": 300 * np.sin(t) * rng.random(len(t)), "weights": 2 * np.sin(np.pi * t / t[-1]) ** 2,
              "window_mean": rng.normal(-1, 1), "tapered_mean": rng.normal(3, 1), "stroke_mean": rng.normal(3, 1),
              "dipole_max": -1.0}
    dipoles = [{"dipole_max": x, "window_dipole": x - rng.random(), "stroke_dipole": x + 3 * rng.random()}
               for x in (-2.0, -1.0, 0.0, 1.5, 3.0) for _ in range(5)]
    efficiencies = [{"window_efficiency": 0.004 * rng.random(), "tapered_efficiency": 0.003 * rng.random(),
                     "stroke_efficiency": 0.003 * rng.random()} for _ in range(20)]

    phase = np.linspace(0, 2 * np.pi, 300)
    gaits = {label: SimpleNamespace(arm_orbit=np.stack([8 + a * np.cos(phase), 8 + a * np.cos(phase),
                                                        7 + a * np.sin(phase)], axis=1),
                                    force_orbit=np.stack([np.tanh(5 * np.cos(phase + a))] * 3, axis=1))
             for label, a in (("trained for efficiency", 1.3 + rng.random()), ("trained for speed", 2 + rng.random()))}

    fronts = {rb: [{"dipole_max": x, "dipole_mean": x - rng.random(), "speed": 0.01 * rng.random(),
                    "analytic_dipole_mean": x - rng.random(), "analytic_speed": 0.01 * rng.random()}
                   for x in (3.0, 1.5, 0.0, -1.0)] for rb in (5.0, 8.0)}
    pushers = {rb: {"dipole_mean": 5 + rng.random(), "speed": 0.012 * rng.random()} for rb in fronts}

    grid = flows.body_grid(30.0, 40)
    r = np.linalg.norm(grid, axis=-1)[..., None]
    averaged = {"stroke": (grid, rng.normal(1, 0.1) * grid * (grid[..., :1] ** 2 / r**2 - 1 / 3) / r**3,
                           np.array([5.0, 1.0, 1.0]))}
    return {studies.fig_noise_speed: ((robust,), ()),
            studies.fig_synchrony: ((robust,), (5.0, levels[1:4])),
            studies.fig_noise_training: ((comparisons,), ()),
            studies.fig_selection_noise: ((selection,), ()),
            studies.fig_efficiency: ((rows, analytic), ()),
            studies.fig_window_means: ((series, dipoles, efficiencies), ()),
            studies.fig_orbits: ((gaits,), ()),
            studies.fig_dipole_front: ((fronts, pushers), ()),
            studies.fig_averaged_flows: ((averaged,), ())}


@pytest.mark.parametrize("figure", list(_study_inputs(np.random.default_rng(0))), ids=lambda f: f.__name__)
def test_study_figures_are_the_same_bytes_when_the_data_change_in_their_last_bits(figure, tmp_path, rng):
    """Another CPU may compute the studies' data differently in their last bits (numpy and its BLAS pick their
    kernels by CPU): the PNG must not change (an autoscaled limit moved fig_rewards_windows's axis box by a row)."""
    assert same_png(figure, *_study_inputs(rng)[figure], tmp_path)
