import math

import numpy as np
import pytest

from biflag.params import Params, Units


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
        ({"R_b": 1.0}, "must exceed"),
        ({"R_b": 0.5}, "must exceed"),
        ({"R_b": float("nan")}, "finite"),
        ({"k": float("inf")}, "finite"),
        ({"eta": -1.0}, "positive"),
        ({"f_max": "10"}, "finite number"),
    ],
)
def test_bad_parameters_are_rejected_with_their_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Params(**kwargs)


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
