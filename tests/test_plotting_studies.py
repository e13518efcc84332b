"""The studies' figures (notebooks 08, 09) draw what they are given."""

from types import SimpleNamespace

import numpy as np
import pytest
from test_plotting import same_png

from biflag.analysis import flows, noise
from biflag.analysis.noise import FIT_KEYS, Level, NoiseTraining
from biflag.analysis.other_rewards import DipoleBound, Efficiency, Puller, Window
from biflag.figures import plotting, studies


def level(kT, realizations, fitness, fitness_se, speed, speed_se, frequency, frequency_se, locking=1.0, slips=0.0,
          overlapping=0, overlap_fraction=0.0, differences=np.zeros(0)) -> Level:
    """One `noise.robustness` level (the errors of locking and slips, the deepest overlap: 0)."""
    return Level(kT, realizations, fitness, fitness_se, speed, speed_se, frequency, frequency_se, locking, 0.0, slips,
                 0.0, overlapping, overlap_fraction, 0.0, differences)


def fit(l_b, l23_at_l_b, c_a) -> tuple[float, ...]:
    """A fitted analytic policy (`noise.FIT_KEYS`) with the numbers the figure draws (the others 0)."""
    given = {"l_b": l_b, "l23_at_l_b": l23_at_l_b, "c_a": c_a}
    return tuple(given.get(key, 0.0) for key in FIT_KEYS)


def comparison(rb, mode, kT, fitness, fitted, quiet_fit) -> NoiseTraining:
    """A `noise_training` row: fitness = (trained, its s.e., quiet, its s.e., gain, its s.e., seeds' gain, its s.e.)."""
    trained, trained_se, quiet, quiet_se, *gains = fitness
    return NoiseTraining(rb, mode, kT, 10, 0, 32, 0, 0, trained, trained_se, quiet, quiet_se, *gains, 5, 1, 0, 0,
                         fitted, quiet_fit)


def window(efficiency=(0.0, 0.0, None), dipole=(0.0, 0.0, None), dipole_max=None) -> Window:
    """One run's `windows` row: (plain, tapered, strokes') efficiency and mean dipole."""
    return Window(5.0, "S", "efficiency" if dipole_max is None else "speed-dipole", dipole_max, 0, 0.01, 0.01, 0.01,
                  0.01, *efficiency, *dipole)


def _row(rb, mode, scale):
    keys = ("efficiency", "speed", "power_ratio", "frequency")
    return stroke(rb, mode, {k: scale * 0.01 for k in keys}, {k: scale * 0.008 for k in keys})


def stroke(rb, mode, trained, quiet) -> Efficiency:
    """A `stroke_rows` row: the trained best's and the speed-trained best's metrics (efficiency, speed, frequency,
    power_ratio), by name."""
    quiet = {f"speed_trained_{k}": v for k, v in quiet.items()}
    return Efficiency(rb, mode, 10, 0, **trained, dipole_mean=3.0, **quiet)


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
    dipoles = [window(dipole=(x - 0.3, x, x + 3), dipole_max=x) for x in (-2.0, 0.0, 3.0)]
    efficiencies = [window(efficiency=(0.003, 0.002, e)) for e in (0.002, None)]
    fig = studies.fig_window_means(series, dipoles, efficiencies)
    a, b, c = (ax for ax in fig.axes if ax.get_xlabel())
    assert {"plain window mean: -2.10", "strokes' $\\bar p$: +1.68", "tapered running mean"} <= {
        line.get_label() for line in a.lines}
    assert a.get_ylim()[0] < -2.1 and a.get_ylim()[1] > 1.7 and "spans -30 to +30" in a.get_title()
    assert len(b.lines[1].get_xdata()) == 3 and len(c.lines[0].get_xdata()) == 1  # the run without a stroke left out
    assert all(p.stat().st_size > 1000 for p in plotting.save(fig, tmp_path, "windows"))


def test_noise_speed_figure_draws_every_level_and_marks_where_every_realization_overlapped(tmp_path):
    def row(kT, overlapping, speed):
        return level(kT, 4, 0.01 - kT, 1e-4, speed, 1e-4, 0.03, 1e-4, overlapping=overlapping,
                     overlap_fraction=overlapping / 40)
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
        return comparison(rb, mode, kT, (0.012, 1e-4, 0.011, 1e-4, 0.001, 5e-5, 0.0005, seeds_gain_se),
                          fit(8.0, 6.5 + kT, 1.4), fit(8.0, 6.5, 1.4))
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
        return level(kT, 32, 0.012 * (1 - 20 * kT * u[1]) / rb, 1e-4 * u[2], 0.01 - kT * u[3], 1e-4 * u[4],
                     0.03 * (1 + kT * u[5]), 1e-4 * u[6], 1 - 10 * kT * u[7], 10 * kT * u[8] if kT > 1e-3 else 0.0,
                     overlapping, overlapping * u[0] / 320, rng.normal(0, 0.3 + 30 * kT, 400))
    robust = {(rb, "N"): [robust_row(kT, rb) for kT in levels] for rb in (5.0, 8.0)}

    def compared(kT):
        fits = [fit(*(v * (1 + 0.05 * rng.standard_normal()) for v in (8.0, 6.5, 1.4))) for _ in range(2)]
        return comparison(8.0, "N", kT, tuple(s * rng.random() for s in (0.012, 1e-4, 0.011, 1e-4, 1e-3, 1e-4, 5e-4,
                                                                           1e-4)), *fits)
    comparisons = [compared(kT) for kT in levels[1:4]]
    selection = [noise.SelectionNoise(rb, mode, kT, 10, 32, 1e-3 * (1 + rng.random()), 3e-4 * (1 + rng.random()))
                 for rb in (5.0, 8.0) for mode in ("S", "N") for kT in levels[1:4]]

    def drawn(rb, mode):
        keys = ("efficiency", "speed", "power_ratio", "frequency")
        return stroke(rb, mode, {k: 0.01 * rng.random() for k in keys}, {k: 0.01 * rng.random() for k in keys})
    rows = [drawn(rb, "S") for rb in (3.0, 4.0, 5.0, 6.0)] + [drawn(5.0, "N")]
    analytic = [{"rb": rb, "efficiency": 0.004 * rng.random(), "speed": 0.01 * rng.random()} for rb in (3.0, 4.0, 5.0)]

    t = np.arange(10_000) * 0.1
    series = {"time": t, "p": 300 * np.sin(t) * rng.random(len(t)), "weights": 2 * np.sin(np.pi * t / t[-1]) ** 2,
              "window_mean": rng.normal(-1, 1), "tapered_mean": rng.normal(3, 1), "stroke_mean": rng.normal(3, 1),
              "dipole_max": -1.0}
    dipoles = [window(dipole=(x - rng.random(), x, x + 3 * rng.random()), dipole_max=x)
               for x in (-2.0, -1.0, 0.0, 1.5, 3.0) for _ in range(5)]
    efficiencies = [window(efficiency=(0.004 * rng.random(), 0.003 * rng.random(), 0.003 * rng.random()))
                    for _ in range(20)]

    phase = np.linspace(0, 2 * np.pi, 300)
    gaits = {label: SimpleNamespace(arm_orbit=np.stack([8 + a * np.cos(phase), 8 + a * np.cos(phase),
                                                        7 + a * np.sin(phase)], axis=1),
                                    force_orbit=np.stack([np.tanh(5 * np.cos(phase + a))] * 3, axis=1))
             for label, a in (("trained for efficiency", 1.3 + rng.random()), ("trained for speed", 2 + rng.random()))}

    bounds = [DipoleBound(rb, x, x - rng.random(), 0.01 * rng.random(), x - rng.random(), 0.01 * rng.random(), "S",
                          "speed-stroke-dipole", 0) for rb in (5.0, 8.0) for x in (3.0, 1.5, 0.0, -1.0)]
    pushers = [Puller(rb, 0.012 * rng.random(), 5 + rng.random(), None, None, None, -1.0, None, None)
               for rb in (5.0, 8.0)]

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
            studies.fig_dipole_front: ((bounds, pushers), ()),
            studies.fig_averaged_flows: ((averaged,), ())}


@pytest.mark.parametrize("figure", list(_study_inputs(np.random.default_rng(0))), ids=lambda f: f.__name__)
def test_study_figures_are_the_same_bytes_when_the_data_change_in_their_last_bits(figure, tmp_path, rng):
    """Another CPU may compute the studies' data differently in their last bits (numpy and its BLAS pick their
    kernels by CPU): the PNG must not change (an autoscaled limit moved fig_rewards_windows's axis box by a row)."""
    assert same_png(figure, *_study_inputs(rng)[figure], tmp_path)
