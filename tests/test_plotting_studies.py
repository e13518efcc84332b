"""The studies' figures (notebooks 08, 09) draw what they are given."""

import numpy as np

from biflag import plotting, plotting_studies


def _row(rb, mode, scale):
    keys = ("efficiency", "speed", "power_ratio", "frequency")
    return {"rb": rb, "mode": mode, **{k: scale * 0.01 for k in keys},
            **{f"speed_trained_{k}": scale * 0.008 for k in keys}}


def test_efficiency_figure_draws_s_as_lines_and_n_as_points(tmp_path):
    rows = [_row(rb, "S", 1.0) for rb in (3.0, 4.0, 5.0)] + [_row(5.0, "N", 1.5)]
    analytic = [{"rb": rb, "efficiency": 0.002, "speed": 0.01} for rb in (3.0, 5.0)]
    fig = plotting_studies.fig_efficiency(rows, analytic)
    efficiency = fig.axes[0]
    drawn = {line.get_label(): line for line in efficiency.lines}
    assert list(drawn["trained for efficiency"].get_xdata()) == [3.0, 4.0, 5.0]
    assert list(drawn["N, trained for efficiency"].get_ydata()) == [100 * 1.5 * 0.01]
    assert list(drawn["N, trained for speed"].get_ydata()) == [100 * 1.5 * 0.008]
    assert "N, trained for efficiency" not in {line.get_label() for line in
                                               plotting_studies.fig_efficiency(rows[:3], analytic).axes[0].lines}
    assert all(p.stat().st_size > 1000 for p in plotting.save(fig, tmp_path, "eff"))


def test_window_means_figure_draws_the_series_and_both_scatters(tmp_path):
    t = np.linspace(0, 100, 500)
    series = {"time": t, "p": 30 * np.sin(t), "weights": 2 * np.sin(np.pi * t / 100) ** 2, "window_mean": -2.1,
              "tapered_mean": 1.7, "stroke_mean": 1.68, "dipole_max": -2.0}
    dipoles = [{"dipole_max": x, "window_dipole": x - 0.3, "stroke_dipole": x + 3} for x in (-2.0, 0.0, 3.0)]
    efficiencies = [{"window_efficiency": 0.003, "tapered_efficiency": 0.002, "stroke_efficiency": e}
                    for e in (0.002, None)]
    fig = plotting_studies.fig_window_means(series, dipoles, efficiencies)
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
    fig = plotting_studies.fig_noise_speed({(5.0, "S"): rows})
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
    fig = plotting_studies.fig_noise_training(rows)
    assert len(fig.axes) == 8 and [ax.get_title() for ax in fig.axes[:2]] == ["$R_b = 5$, S", "$R_b = 8$, N"]
    thresholds = {line.get_label(): line for line in fig.axes[4].lines}
    boundary = thresholds["$l_{23}$ of the $f_{12}$ boundary at $l_b$ (noise-trained)"]
    assert list(boundary.get_xdata()) == [4e-4, 1e-2] and list(boundary.get_ydata()) == [6.5004, 6.51]  # by kT
    assert all(p.stat().st_size > 1000 for p in plotting.save(fig, tmp_path, "trained"))
