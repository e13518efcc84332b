import math
import re

import numpy as np
import pytest

from biflag.model.params import MAX_RB, MAX_THERMAL_STEP, PAPER_DT_OVER_TAU, ROOM_KT, Params, Units


def test_derived_lengths_follow_the_paper():
    p = Params(R_b=6.0)
    assert p.l_bf_min == 6 + 3
    assert p.l_ff_min == 4
    assert p.L_f == 18
    assert p.l_bf_max == 6 - 1 + 9
    assert p.l_ff_max == 18
    assert p.dt == pytest.approx(0.026 * 12 * math.pi / 10)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"R_b": 1.0}, r"R_b must exceed 2.667 .*got 1.0"),
        ({"R_b": 2.6}, r"R_b must exceed 2.667 .*got 2.6"),
        ({"R_b": float("nan")}, "R_b must be a finite number"),
        ({"k": float("inf")}, "k must be a finite number"),
        ({"eta": -1.0}, "eta must be positive, got -1.0"),
        ({"R_f": 0.0}, "R_f must be positive"),
        ({"R_f": -1.0, "R_b": -5.0}, "R_f must be positive"),  # the culprit, not the R_b its bound depends on
        ({"f_max": "10"}, "f_max must be a finite number"),
        ({"kT": -1e-3}, r"kT must be non-negative and at most 0.8653 \(.*R_f.*\), got -0.001"),
        ({"kT": 1e6}, r"kT must be non-negative and at most 0.8653 .*sqrt\(2 kT mu_f dt\).*got 1000000.0"),
    ],
)
def test_bad_parameters_are_rejected_with_their_name_value_and_range(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Params(**kwargs)


def test_the_smallest_body_leaves_the_arms_a_range():
    """R_b's bound, 8/3 R_f, is where the body-flagellum arm's range [l_min, l_max] closes (at any R_f)."""
    for R_f in (1.0, 0.5):
        bound = 8 / 3 * R_f
        p = Params(R_b=bound * (1 + 1e-9), R_f=R_f)
        assert 0 < p.l_bf_max - p.l_bf_min < 1e-8 and np.all(p.arm_limits[:, 0] < p.arm_limits[:, 1])
        with pytest.raises(ValueError, match="R_b must exceed"):
            Params(R_b=bound * (1 - 1e-9), R_f=R_f)


def test_the_largest_body_is_max_rb_radii_and_the_refusal_names_the_bound():
    """R_b up to MAX_RB R_f (at any R_f); beyond it, one message with both of R_b's bounds and why (issue 34.10: an
    R_b of 1e308 was accepted by the model, and train failed only after making its folder)."""
    for R_f in (1.0, 0.5):
        Params(R_b=MAX_RB * R_f, R_f=R_f)
        for rb in (math.nextafter(MAX_RB * R_f, math.inf), 1e308):
            with pytest.raises(ValueError) as refusal:
                Params(R_b=rb, R_f=R_f)
            found = re.fullmatch(r"parameter R_b must exceed (\S+) and be at most (\S+) \(8/3 R_f: .*; "
                                 rf"{MAX_RB:g} R_f: the largest .*\), got {re.escape(repr(rb))}", str(refusal.value))
            assert found, refusal.value
            assert float(found[1]) == pytest.approx(8 / 3 * R_f, rel=1e-3) and float(found[2]) == MAX_RB * R_f


def test_the_kT_bound_is_a_thermal_step_of_0_3_R_f_above_the_noise_studys_levels():
    from biflag.analysis.noise import KT_LEVELS

    p = Params()
    assert Params(kT=p.max_kT).thermal_step == pytest.approx(MAX_THERMAL_STEP * p.R_f, rel=1e-12)
    assert Params(kT=ROOM_KT).thermal_step == pytest.approx(2 * math.sqrt(ROOM_KT * p.dt_over_tau), rel=1e-12)
    with pytest.raises(ValueError, match="kT must"):
        Params(kT=math.nextafter(p.max_kT, math.inf))
    # the study's top level, at dt, dt/2 and dt/4 (`noise.time_step_check`), is inside; its next quarter decade is not
    assert max(KT_LEVELS) <= p.max_kT < max(KT_LEVELS) * 10**0.25
    for n in (1, 2, 4):
        assert Params(kT=max(KT_LEVELS), dt_over_tau=p.dt_over_tau / n).max_kT == p.max_kT


@pytest.mark.parametrize("dt_over_tau", [0.013, 1e-3, 1e-6])
def test_a_finer_step_admits_no_hotter_swimmer_than_the_papers(dt_over_tau):
    """The thermal step's bound grows as 1/dt, but nothing above the paper's bound has been checked at any dt: at
    dt_over_tau = 1e-6 it admitted kT = 2.25e4, where the swimmer's "speed" was 394 (issue 34)."""
    top = Params().max_kT
    assert Params(dt_over_tau=dt_over_tau).max_kT == top
    with pytest.raises(ValueError, match="at most 0.8653 .*at the paper's dt_over_tau 0.026; a finer step allows no"):
        Params(dt_over_tau=dt_over_tau, kT=math.nextafter(top, math.inf))
    with pytest.raises(ValueError, match="kT must"):
        Params(dt_over_tau=dt_over_tau, kT=MAX_THERMAL_STEP**2 / 4 / dt_over_tau)
    assert Params(dt_over_tau=4 * PAPER_DT_OVER_TAU).max_kT == pytest.approx(top / 4)  # a coarser step: its own bound


def test_the_range_in_a_message_is_itself_admitted():
    """The shown limits are rounded towards the allowed side: typing them back is accepted."""
    for kwargs, name in (({"kT": 1.0}, "kT"), ({"kT": 5.0, "dt_over_tau": 0.0123}, "kT"), ({"R_b": 1.0}, "R_b")):
        with pytest.raises(ValueError) as error:
            Params(**kwargs)
        limit = float(re.search(r"(?:at most|exceed) ([0-9.e+-]+)", str(error.value)).group(1))
        Params(**{**kwargs, name: limit})


def test_initial_positions_match_the_paper_and_jitter_is_seeded():
    p = Params(R_b=5.0)
    pos = p.initial_positions()
    l12 = np.linalg.norm(pos[1] - pos[0])
    assert l12 == pytest.approx((p.l_bf_min + p.l_bf_max) / 2)
    assert np.linalg.norm(pos[1] - pos[2]) == pytest.approx(p.l_ff_min)
    a = p.initial_positions(0.1, np.random.default_rng(3))
    b = p.initial_positions(0.1, np.random.default_rng(3))
    assert np.array_equal(a, b) and not np.array_equal(a, pos)
    assert 0.01 < np.std(a - pos) < 0.5
    with pytest.raises(ValueError, match="rng"):
        p.initial_positions(0.1)


def test_paper_unit_mapping():
    p, u = Params(R_b=5.0), Units()
    assert u.seconds(p.tau) == pytest.approx(0.0037, rel=0.02)
    assert u.um_per_s(p.v0) == pytest.approx(530, rel=0.01)
    assert u.hertz(1 / p.tau) == pytest.approx(1 / 0.00377, rel=0.01)


@pytest.mark.parametrize("fields, named", [(dict(R_f=5e-324, R_b=5e-324), "R_b must exceed"),
                                           (dict(R_f=1e308, R_b=1e308), "R_b must exceed"),
                                           (dict(dt_over_tau=1e308, kT=1e-300), "kT must be non-negative and at most")])
def test_a_bound_at_the_ends_of_the_float_range_is_still_named(fields, named):
    """Where rounding the limit for its message would divide by zero or overflow, the limit is shown as it is."""
    with pytest.raises(ValueError, match=named):
        Params(**fields)
