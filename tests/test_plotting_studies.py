"""The studies' figures (notebooks 08, 09) draw what they are given."""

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
