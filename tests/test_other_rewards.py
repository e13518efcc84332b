"""The rewards study's analysis: grouping of shipped runs, the analytic optimum for a reward."""

import pytest

from biflag import results, rewards
from biflag.analysis import other_rewards
from biflag.metrics import stroke_metrics
from biflag.model import population_integrals
from biflag.params import Params
from biflag.policies import sign_policy

STUDY = results.DATA / "rewards"


def test_analytic_optimum_for_efficiency_is_no_worse_than_its_start_and_reports_the_stroke():
    start, p = (-5.0, 8.0, 1.5), Params(R_b=5.0)
    best = other_rewards.analytic_optimum(5.0, "efficiency", start=start, evaluations=32)
    at_start = rewards.fitness("efficiency", population_integrals([sign_policy(*start)], p, p.initial_positions(),
                                                                  10_000))[0]
    assert best["fitness"] >= at_start
    assert 0 < best["efficiency"] < 0.01 and best["speed"] > 0.003


@pytest.mark.skipif(not other_rewards.trained(STUDY, "efficiency"), reason="data/rewards holds no efficiency runs")
def test_stroke_rows_put_the_speed_trained_best_beside_the_efficiency_trained_best():
    for r in other_rewards.stroke_rows(STUDY, "efficiency"):
        trained = results.best_run(r["rb"], r["mode"], STUDY, reward="efficiency")
        assert r["seed"] == trained.spec.seed and r["min_speed"] == 0.003 and r["reward"] == "efficiency"
        assert r["efficiency"] == stroke_metrics(trained.trajectory())["efficiency"]
        quiet = stroke_metrics(results.best_run(r["rb"], r["mode"]).trajectory())
        assert r["speed_trained_efficiency"] == quiet["efficiency"] != r["efficiency"]


@pytest.mark.skipif(not other_rewards.trained(STUDY, "speed-dipole"), reason="data/rewards holds no speed-dipole runs")
def test_the_tapered_window_dipole_is_the_strokes_the_plain_one_is_not():
    """Why speed-stroke-dipole exists: over the same training window, the tapered mean of p is the strokes' p_bar
    after the transient (within 0.1: the taper's leakage, about 1e-3 of p's swing of ~50, and the slow drift of a
    few strokes between the window and the later steps), while the plain mean, which the speed-dipole runs were
    trained to bound, misses it by more than 1 at R_b = 8, where it met the bound X without the strokes meeting it."""
    rows = [r for r in other_rewards.windows(STUDY, "speed-dipole") if r["stroke_dipole"] is not None]
    assert len(rows) >= 10
    for r in rows:
        assert abs(r["tapered_dipole"] - r["stroke_dipole"]) < 0.1, r
    at_8 = [r for r in rows if r["rb"] == 8.0]
    assert max(r["stroke_dipole"] - r["window_dipole"] for r in at_8) > 1.0
    assert all(r["stroke_dipole"] > r["dipole_max"] for r in at_8 if r["dipole_max"] <= 1.5)


@pytest.mark.skipif(not other_rewards.trained(STUDY, "efficiency"), reason="data/rewards holds no efficiency runs")
def test_the_tapered_window_efficiency_is_the_strokes_the_plain_one_is_not():
    """Why stroke-efficiency exists: the tapered window efficiency is the strokes' (to 1 %: the taper's leakage and
    the slow drift of a stroke between the window and the later steps the stroke metrics average, 3e-3 at most in
    the first 40 runs), the plain one, inflated by the start's transient, exceeds it by more than 20 % in the slow
    strokes NEAT found at R_b = 3 and 4; and each run's training fitness is its plain window efficiency (the same
    sums in another order)."""
    rows = [r for r in other_rewards.windows(STUDY, "efficiency") if r["stroke_efficiency"] is not None]
    assert len(rows) >= 10
    for r in rows:
        assert r["tapered_efficiency"] == pytest.approx(r["stroke_efficiency"], rel=0.01)
        assert r["fitness"] == pytest.approx(r["window_efficiency"], rel=1e-10)  # its speed stayed above the floor
    slow = [r for r in rows if r["rb"] in (3.0, 4.0)]
    assert slow and all(r["window_efficiency"] > 1.2 * r["stroke_efficiency"] for r in slow)
