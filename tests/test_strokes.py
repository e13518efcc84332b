"""The best strokes' table and the one speed optimum of the analytic policy (cached by its inputs)."""

import math

import pytest
from test_reproduction import fake_cma  # noqa: F401 (the fixture)

from biflag.analysis import other_rewards, strokes
from biflag.figures import widgets


def test_the_optimum_is_cached_by_its_inputs(tmp_path, fake_cma):
    cache = tmp_path / "cache"
    first = strokes.speed_optimum(5.0, (-5.0, 8.0, 1.5), 48, cache)
    assert strokes.speed_optimum(5.0, (-5.0, 8.0, 1.5), 48, cache) == first and len(fake_cma) == 1  # a hit
    strokes.speed_optimum(5.0, (-5.0, 8.0, 1.5), 96, cache)  # other evaluations: a miss
    strokes.speed_optimum(5.0, (-5.0, 8.0, math.nextafter(1.5, 2)), 48, cache)  # another start: a miss
    assert len(fake_cma) == 3 and len(list(cache.iterdir())) == 3


@pytest.mark.parametrize("damage", ["not json", "no speed", "another key", "a string"])
def test_a_damaged_cache_file_is_recomputed_not_trusted(tmp_path, fake_cma, damage):
    cache = tmp_path / "cache"
    strokes.speed_optimum(5.0, (-5.0, 8.0, 1.5), 48, cache)
    (path,) = cache.iterdir()
    stored = path.read_text()
    path.write_text({"not json": "{", "no speed": stored.replace('"speed"', '"sped"'),
                     "another key": stored.replace('"rb": 5.0', '"rb": 6.0'),
                     "a string": stored.replace('"l_a": -5.0', '"l_a": "-5.0"')}[damage])
    assert path.read_text() != stored
    assert strokes.speed_optimum(5.0, (-5.0, 8.0, 1.5), 48, cache)["l_a"] == -5.0
    assert len(fake_cma) == 2 and path.read_text() == stored  # recomputed and rewritten


def test_the_explorers_and_the_rewards_study_ask_the_one_speed_optimum(monkeypatch):
    asked = []

    def optimum(rb, start=strokes.PAPER_START, evaluations=480, cache=None):
        asked.append((rb, start, evaluations))
        return {"l_a": -rb, "l_b": 8.0, "c_a": 1.5, "speed": 0.01}

    monkeypatch.setattr(strokes, "speed_optimum", optimum)
    monkeypatch.setattr(other_rewards, "speed_optimum", optimum)
    assert widgets.analytic_optima([5.0, 6.0], evaluations=16) == {5.0: (-5.0, 8.0, 1.5), 6.0: (-6.0, 8.0, 1.5)}
    monkeypatch.setattr(other_rewards, "analytic_optimum", lambda rb, reward, start, evaluations: {
        "fitness": 1.0, "efficiency": 0.002, "l_a": start[0], "l_b": start[1], "c_a": start[2]})
    other_rewards.reward_optima([5.0], "stroke-efficiency", evaluations=16)
    assert asked == [(5.0, strokes.PAPER_START, 16), (6.0, strokes.PAPER_START, 16), (5.0, strokes.PAPER_START, 16)]
