"""The equivalent circular stroke: force balance, zero area, reversal, centre construction, shoelace, compare()."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from biflag.analysis.circular import (
    MIN_NET,
    MIN_RADIUS,
    circle_center,
    circle_kinematics,
    circular_stroke,
    compare,
    enclosed_area,
    mirrored,
    stroke_path,
)
from biflag.model.kernel import simulate
from biflag.model.params import Params
from biflag.model.policies import sign_policy
from biflag.model.trajectory import Trajectory

PARAMS = Params(R_b=5)
RADIUS, CENTER, PERIOD = 3.0, (7.5, 5.5), 50.0


def ring(n: int, radius: float = 1.0, center: tuple[float, float] = (0.0, 0.0), sense: int = 1) -> np.ndarray:
    """n points equispaced on a circle, traversed counter-clockwise (sense +1) or clockwise (-1), shape (n, 2)."""
    phi = sense * 2 * np.pi * np.arange(n) / n
    return np.asarray(center) + radius * np.column_stack([np.cos(phi), np.sin(phi)])


@pytest.fixture(scope="module")
def sign_stroke() -> Trajectory:
    return simulate(sign_policy(-5, 8, 1.5), PARAMS, 13000)


def test_solved_forces_sum_to_zero_and_the_stroke_swims_straight() -> None:
    stroke = circle_kinematics(PARAMS, RADIUS, CENTER, PERIOD)
    t = np.linspace(0, PERIOD, 37)
    v1, F = stroke.solve(t)
    assert np.abs(F).max() > 0.1
    np.testing.assert_allclose(F.sum(axis=1), 0, atol=1e-13 * np.abs(F).max())
    np.testing.assert_allclose(F[:, 2], F[:, 1] * [1, -1], rtol=1e-12, atol=1e-14)  # mirror-symmetric forces
    np.testing.assert_allclose(v1[:, 1], 0, atol=1e-15)
    # the prescribed velocities are the time derivatives of the prescribed positions
    h = 1e-5
    numeric = (stroke.position(t + h) - stroke.position(t - h)) / (2 * h)
    np.testing.assert_allclose(stroke.velocity(t), numeric, atol=1e-8)


def test_speed_scales_with_the_area_down_to_the_smallest_radius() -> None:
    """Speed / R_c^2 = a + b R_c^2 + O(R_c^4): a and b from R_c = 0.01, 0.02 predict MIN_RADIUS's to rounding
    (found: 2e-12 relative), which has not spoilt it there."""
    s = {r: circular_stroke(5, r, CENTER, PERIOD)["speed"] / r**2 for r in (0.01, 0.02, 0.04, MIN_RADIUS)}
    assert s[0.02] > 0
    assert s[0.04] == pytest.approx(s[0.02], rel=0.01)
    b = (s[0.02] - s[0.01]) / (0.02**2 - 0.01**2)
    assert s[MIN_RADIUS] == pytest.approx(s[0.01] + b * (MIN_RADIUS**2 - 0.01**2), rel=1e-10)


@pytest.mark.parametrize("radius", [0.0, 5e-324, MIN_RADIUS * (1 - 1e-9)])
def test_a_circle_too_small_to_move_the_body_is_refused(radius: float) -> None:
    with pytest.raises(ValueError, match=f"at least {MIN_RADIUS:g} R_f"):
        circular_stroke(5, radius, CENTER, PERIOD)


def test_a_stroke_too_slow_for_a_float_is_refused() -> None:
    """Stokes flow: the displacement per period does not depend on the period, so a period of 1e308 leaves a
    speed below the smallest normal float (there 2.6e-309); 1e300 still gives the same displacement."""
    per_period = circular_stroke(5, RADIUS, CENTER, PERIOD)["speed"] * PERIOD
    assert circular_stroke(5, RADIUS, CENTER, 1e300)["speed"] * 1e300 == pytest.approx(per_period, rel=1e-12)
    with pytest.raises(ValueError, match="does not move the body"):
        circular_stroke(5, RADIUS, CENTER, 1e308)


def test_a_circle_so_far_that_its_speed_is_lost_to_rounding_is_refused() -> None:
    """Far from the body the net displacement falls as 1/distance^2 while the body's back and forth does not: at
    10^5 R_f the stroke reversed swims back as fast (a speed, if a small one), at 10^6 R_f the net is below MIN_NET
    of the back and forth, and at 6.7e153 R_f it was rounding printed as a speed of 5e-17."""
    near = circular_stroke(3, 1.0, (0.0, 1e5), 1.0)
    assert near["speed"] * 1.0 > MIN_NET * (near["d_power"] + near["d_recov"])
    back = circle_kinematics(Params(R_b=3), 1.0, (0.0, 1e5), 1.0, -near["sense"]).body_displacement()[1][-1, 0]
    assert back == pytest.approx(-near["speed"], rel=1e-5, abs=0)
    for distance in (1e6, 6.7e153):
        with pytest.raises(ValueError, match=rf"per period, less than {MIN_NET:g} of its .* back and forth, too near "
                                             "its rounding to be a speed: give a circle nearer the body$"):
            circular_stroke(3, 1.0, (0.0, distance), 1.0)


def test_a_stroke_so_fast_that_it_would_outrun_v0_is_refused() -> None:
    """The same displacement per period: below the period displacement / v0 the speed would reach v0 (a lone
    flagellum bead dragged with f_max), which no swimmer outruns (issue 34.9: --period 1e-300 printed a speed of
    4.7e298). The refusal names a period, rounded up, that is taken: typed back, it swims below v0."""
    shortest = circular_stroke(5, RADIUS, CENTER, PERIOD)["speed"] * PERIOD / PARAMS.v0
    assert 0.99 * PARAMS.v0 < circular_stroke(5, RADIUS, CENTER, shortest * 1.001)["speed"] < PARAMS.v0
    for period in (shortest * 0.999, shortest, 1e-300):
        with pytest.raises(ValueError, match=rf"not below v0 = {PARAMS.v0:.4g} .* longer than (\S+)$") as refusal:
            circular_stroke(5, RADIUS, CENTER, period)
        named = float(str(refusal.value).rsplit(" ", 1)[1])
        assert shortest <= named < shortest * 1.001
        assert circular_stroke(5, RADIUS, CENTER, math.nextafter(named, math.inf))["speed"] < PARAMS.v0


@st.composite
def circles(draw: st.DrawFn) -> tuple[float, float, tuple[float, float]]:
    """(R_b, R_c, centre): mostly circles clear of the body and the mirror axis by a gap from just below 0 (a
    refusal) up to 20 R_f, in front of the body or behind it; else any numbers."""
    if draw(st.booleans()) and draw(st.booleans()):
        return draw(st.floats(2.5, 21.0)), draw(st.floats(5e-324, 1e3)), (draw(st.floats()), draw(st.floats()))
    rb, radius = draw(st.floats(2.7, 20.0)), draw(st.floats(1e-3, 10.0))
    cy = radius + 1 + draw(st.floats(-0.1, 20.0))
    reach = rb + 1 + radius + draw(st.floats(-0.1, 20.0))  # |c|, if the circle is not already farther
    return rb, radius, (draw(st.sampled_from([1.0, -1.0])) * math.sqrt(max(reach**2 - cy**2, 0.0)), cy)


@settings(max_examples=150, derandomize=True, database=None, deadline=None)
@given(circle=circles(), period=st.one_of(st.floats(5e-324, 1e308), st.floats(1e-3, 1e3)))
@example(circle=(5.0, 2.5, (9.0, 3.5)), period=1e-300)  # issue 34.9: a speed of 4.7e298
@example(circle=(3.0, 1.0, (0.0, 6.7e153)), period=1.0)  # a "speed" of 5e-17, rounding only
def test_every_circular_stroke_taken_swims_below_v0_and_others_are_refused(circle, period) -> None:
    """Any body, circle and period: a refusal, or a finite stroke that swims slower than v0 = f_max mu_f (no
    swimmer outruns a lone flagellum bead dragged with f_max), whose distances per period are its speed's, and
    whose speed is no rounding: the stroke reversed swims back as fast. A refusal is a ValueError, or under numpy's
    raise mode (this suite's and the command line's, which says it in one line) a FloatingPointError."""
    rb, radius, center = circle
    try:
        c = circular_stroke(rb, radius, center, period, samples=64)
    except (ValueError, FloatingPointError):
        return
    assert all(math.isfinite(v) for v in c.values() if isinstance(v, float)), c
    assert abs(c["speed"]) < Params(R_b=rb).v0, c
    assert c["d_power"] - c["d_recov"] == pytest.approx(c["speed"] * c["period"], rel=1e-9), c
    back = circle_kinematics(Params(R_b=rb), radius, center, period, -c["sense"]).body_displacement(64)[1][-1, 0]
    assert back == pytest.approx(-c["speed"] * period, rel=1e-4, abs=0), c


def test_back_and_forth_stroke_encloses_no_area_and_has_no_circle() -> None:
    """A synthetic stroke: body at rest, bead 2 sliding to and fro along a line, bead 3 its mirror image."""
    steps, period = 4000, 300 * PARAMS.dt
    t = np.arange(steps + 1) * PARAMS.dt
    bead2 = np.array([8.0, 3.0]) + (2 * np.sin(2 * np.pi * t / period))[:, None] * np.array([1.0, 0.5])
    positions = np.concatenate([np.zeros((steps + 1, 1, 2)), mirrored(bead2)], axis=1)
    zeros = np.zeros((steps, 3, 2))
    traj = Trajectory(PARAMS, positions, zeros, zeros, np.zeros((steps, 3)))
    _, rel = stroke_path(traj, transient=500)
    assert abs(enclosed_area(rel[:, 0])) < 1e-12
    with pytest.raises(ValueError, match="no area"):
        compare(traj, transient=500)


def test_reversing_the_rotation_reverses_the_swimming_direction() -> None:
    ccw, cw = (circle_kinematics(PARAMS, RADIUS, CENTER, PERIOD, sense) for sense in (1, -1))
    v_ccw, v_cw = ccw.mean_velocity(), cw.mean_velocity()
    assert v_ccw[0] > 1e-4
    np.testing.assert_allclose(v_cw, -v_ccw, rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(cw.stroke_distances(), ccw.stroke_distances()[::-1], rtol=1e-10)
    # circular_stroke picks the forward sense: counter-clockwise for the upper circle,
    # clockwise for the lower one (the same stroke with beads 2 and 3 swapped)
    upper, lower = (circular_stroke(5, RADIUS, (CENTER[0], y), PERIOD) for y in (CENTER[1], -CENTER[1]))
    assert (upper["sense"], lower["sense"]) == (1, -1)
    assert upper["speed"] == pytest.approx(v_ccw[0], rel=1e-12)
    assert lower["speed"] == pytest.approx(upper["speed"], rel=1e-10)
    # halving the period doubles the speed and leaves the distances per period unchanged
    fast = circular_stroke(5, RADIUS, CENTER, PERIOD / 2)
    assert fast["speed"] == pytest.approx(2 * upper["speed"], rel=1e-10)
    assert fast["d_power"] == pytest.approx(upper["d_power"], rel=1e-10)


@pytest.mark.parametrize(("radius", "mean_l23", "min_l12"), [(3.0, 11.6, 6.2), (0.5, 3.2, 9.0), (4.0, 20.0, 7.0)])
def test_center_reproduces_mean_l23_and_min_l12(radius: float, mean_l23: float, min_l12: float) -> None:
    cx, cy = circle_center(PARAMS, radius, mean_l23, min_l12)
    assert cx > 0
    n = 200_000
    rel = circle_kinematics(PARAMS, radius, (cx, cy), PERIOD).position(np.arange(n) * (PERIOD / n))
    assert np.linalg.norm(rel[:, 0] - rel[:, 1], axis=-1).mean() == pytest.approx(mean_l23, rel=1e-12)
    assert np.linalg.norm(rel[:, 0], axis=-1).min() == pytest.approx(min_l12, abs=1e-8)


def test_shoelace_area_of_a_sampled_circle() -> None:
    for n in (3, 6, 50):  # a regular n-gon inscribed in the circle, exactly
        assert enclosed_area(ring(n, 2.0, (4.0, -7.0))) == pytest.approx(n / 2 * 4.0 * math.sin(2 * math.pi / n))
    path = ring(20_000, 2.5, (9.0, 6.0))
    assert enclosed_area(path) == pytest.approx(math.pi * 2.5**2, rel=1e-7)
    assert enclosed_area(np.vstack([path, path[:1]])) == pytest.approx(enclosed_area(path), rel=1e-14)
    assert enclosed_area(ring(20_000, 2.5, sense=-1)) == pytest.approx(-math.pi * 2.5**2, rel=1e-7)
    line = np.linspace([1.0, 2.0], [4.0, 3.0], 30)
    assert enclosed_area(np.vstack([line, line[::-1]])) == pytest.approx(0, abs=1e-12)


def test_compare_on_the_sign_policy_stroke(sign_stroke: Trajectory) -> None:
    result = compare(sign_stroke)
    rl, circ = result["rl"], result["circular"]
    assert circ["speed"] > 0
    for stroke in (rl, circ):
        assert all(math.isfinite(stroke[k]) and stroke[k] > 0 for k in ("d_power", "d_recov"))
        assert stroke["d_power"] - stroke["d_recov"] == pytest.approx(stroke["speed"] * stroke["period"], rel=1e-9)
    # the circle has the stroke's area, mean l23, min l12 and period, and turns the same way
    assert math.pi * rl["radius"] ** 2 == pytest.approx(abs(rl["area"]), rel=1e-12)
    for key in ("area", "mean_l23", "min_l12", "period", "sense"):
        assert circ[key] == pytest.approx(rl[key], rel=1e-12)
    assert rl["sense"] == 1
    # the paper's finding (fig. 2b, cmp): the simulated stroke outswims its circle, with larger d_power and d_recov
    assert rl["speed"] > circ["speed"] and rl["d_power"] > circ["d_power"] and rl["d_recov"] > circ["d_recov"]
    rl_path, circle_path = result["rl_path"], result["circle_path"]
    assert rl_path.shape[1:] == circle_path.shape[1:] == (2, 2)
    np.testing.assert_allclose(circle_path[-1], circle_path[0], atol=1e-12)
    np.testing.assert_allclose(rl_path[-1], rl_path[0], atol=0.1)  # one period closes the path
    np.testing.assert_allclose(rl_path[:, 1], rl_path[:, 0] * [1, -1], atol=1e-9)  # a mirror-symmetric stroke


def test_circular_stroke_returns_plain_json_values() -> None:
    result = circular_stroke(5, RADIUS, CENTER, PERIOD, samples=64)
    assert json.loads(json.dumps(result)) == result
    assert {"speed", "d_power", "d_recov"} <= result.keys()
    assert result["center"] == list(CENTER) and result["frequency"] == pytest.approx(1 / PERIOD)


@pytest.mark.parametrize(
    ("radius", "center", "period", "message"),
    [
        (-1.0, CENTER, PERIOD, "radius"),
        (math.nan, CENTER, PERIOD, "radius"),
        (RADIUS, CENTER, 0.0, "period"),
        (RADIUS, CENTER, -PERIOD, "period"),
        (RADIUS, (2.0, 4.5), PERIOD, "body and flagellum beads overlap"),
        (RADIUS, (9.0, 3.5), PERIOD, "flagella beads overlap"),
        (RADIUS, (9.0, math.inf), PERIOD, "centre"),
    ],
)
def test_bad_circular_stroke_input_is_rejected(radius: float, center: tuple, period: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        circular_stroke(5, radius, center, period)


@pytest.mark.parametrize(
    ("mean_l23", "min_l12", "message"),
    [(7.0, 8.0, "flagella beads overlap"), (12.0, 5.5, "body and flagellum beads overlap"), (30.0, 8.0, "no circle")],
)
def test_infeasible_centre_is_rejected(mean_l23: float, min_l12: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        circle_center(PARAMS, RADIUS, mean_l23, min_l12)


def test_bad_sense_and_samples_are_rejected() -> None:
    with pytest.raises(ValueError, match="sense"):
        circle_kinematics(PARAMS, RADIUS, CENTER, PERIOD, sense=0)
    with pytest.raises(ValueError, match="samples"):
        circular_stroke(5, RADIUS, CENTER, PERIOD, samples=2)
