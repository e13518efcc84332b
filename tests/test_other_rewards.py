"""The rewards study's analysis: grouping of shipped runs, the analytic optimum for a reward."""

import pytest

from biflag.analysis import other_rewards, policy_maps
from biflag.data import results
from biflag.model import rewards
from biflag.model.kernel import population_integrals
from biflag.model.metrics import stroke_metrics
from biflag.model.params import Params
from biflag.model.policies import sign_policy

STUDY = results.DATA / "rewards"
DIPOLE = other_rewards.DIPOLE_REWARD
EFFICIENCY = other_rewards.EFFICIENCY_REWARD


def test_analytic_optimum_for_efficiency_climbs_from_a_poor_start_and_reports_its_reward():
    """From a sign policy of 0.17 % (l_a = -3, l_b = 9, c_a = 1.2 at R_b = 5) CMA-ES reaches the family's
    efficiency optimum, 0.26 % (the notebook's, from the speed optimum with 480 evaluations); "fitness" is the
    reward's, which over the window is the strokes' efficiency to 3e-3 (`windows`' test), not stroke_metrics' speed."""
    start, p = (-3.0, 9.0, 1.2), Params(R_b=5.0)
    at_start = rewards.fitness(EFFICIENCY, population_integrals([sign_policy(*start)], p, p.initial_positions(),
                                                                10_000))[0]
    best = other_rewards.analytic_optimum(5.0, EFFICIENCY, start=start, evaluations=160)
    assert at_start < 0.0018 and best["efficiency"] > 0.0025
    assert best["fitness"] == pytest.approx(best["efficiency"], rel=0.02)


@pytest.mark.skipif(not other_rewards.trained(STUDY, "efficiency"), reason="data/rewards holds no efficiency runs")
def test_stroke_rows_put_the_speed_trained_best_beside_the_efficiency_trained_best():
    for r in other_rewards.stroke_rows(STUDY, "efficiency"):
        trained = results.best_run(r.rb, r.mode, STUDY, reward="efficiency")
        assert r.seed == trained.spec.seed and r.runs == len(results.runs(r.rb, r.mode, STUDY, reward="efficiency"))
        assert r.efficiency == stroke_metrics(trained.trajectory())["efficiency"] and r.analytic_efficiency is None
        quiet = stroke_metrics(results.best_run(r.rb, r.mode).trajectory())
        assert r.speed_trained_efficiency == quiet["efficiency"] != r.efficiency
        assert r.speed_trained_power_ratio == quiet["power_ratio"]


@pytest.mark.skipif(not other_rewards.trained(STUDY, "speed-dipole"), reason="data/rewards holds no speed-dipole runs")
def test_the_tapered_window_dipole_is_the_strokes_the_plain_one_is_not():
    """Why speed-stroke-dipole exists: over the same training window, the tapered mean of p is the strokes' p_bar
    after the transient (within 0.1: the taper's leakage, about 1e-3 of p's swing of ~50, and the slow drift of a
    few strokes between the window and the later steps), while the plain mean, which the speed-dipole runs were
    trained to bound, misses it by more than 1 at R_b = 8, where it met the bound X without the strokes meeting it."""
    rows = [r for r in other_rewards.windows(STUDY, "speed-dipole") if r.stroke_dipole is not None]
    assert len(rows) >= 10
    for r in rows:
        assert abs(r.tapered_dipole - r.stroke_dipole) < 0.1, r
    at_8 = [r for r in rows if r.rb == 8.0]
    assert max(r.stroke_dipole - r.window_dipole for r in at_8) > 1.0
    assert all(r.stroke_dipole > r.dipole_max for r in at_8 if r.dipole_max <= 1.5)


@pytest.mark.skipif(not other_rewards.trained(STUDY, "efficiency"), reason="data/rewards holds no efficiency runs")
def test_the_tapered_window_efficiency_is_the_strokes_the_plain_one_is_not():
    """Why stroke-efficiency exists: the tapered window efficiency is the strokes' (to 1 %: the taper's leakage and
    the slow drift of a stroke between the window and the later steps the stroke metrics average, 3e-3 at most in
    the first 40 runs), the plain one, inflated by the start's transient, exceeds it by more than 20 % in the slow
    strokes NEAT found at R_b = 3 and 4; and each run's training fitness is its plain window efficiency (the same
    sums in another order)."""
    rows = [r for r in other_rewards.windows(STUDY, "efficiency") if r.stroke_efficiency is not None]
    assert len(rows) >= 10
    for r in rows:
        assert r.tapered_efficiency == pytest.approx(r.stroke_efficiency, rel=0.01)
        assert r.fitness == pytest.approx(r.window_efficiency, rel=1e-10)  # its speed stayed above the floor
    slow = [r for r in rows if r.rb in (3.0, 4.0)]
    assert slow and all(r.window_efficiency > 1.2 * r.stroke_efficiency for r in slow)


@pytest.mark.skipif(not (other_rewards.trained(STUDY, "speed-dipole") and other_rewards.trained(STUDY, DIPOLE)),
                    reason="data/rewards holds runs of only one dipole reward")
def test_fastest_puller_searches_the_named_reward_only_and_finds_its_fastest_puller():
    """The two dipole rewards trained the same (R_b, bound) groups: each search returns a run of its own reward,
    and no run of that reward swims forward faster with p_bar < 0 (brute force over every run of it)."""
    for reward in ("speed-dipole", DIPOLE):
        puller = other_rewards.fastest_puller(STUDY, [8.0], reward=reward)
        assert puller is not None and puller.spec.reward == reward and puller.spec.rb == 8.0
        found = stroke_metrics(puller.trajectory())
        assert found["dipole_mean"] < 0 < found["speed"]
        for _, _, args in [g for g in other_rewards.trained(STUDY, reward) if g[:2] == (8.0, "S")]:
            for run in results.runs(8.0, "S", STUDY, reward=reward, reward_args=args):
                m = other_rewards._stroke_metrics(run.trajectory())
                assert not (m and m["dipole_mean"] < 0 and m["speed"] > found["speed"]), run.spec


@pytest.mark.skipif(not other_rewards.trained(STUDY, "speed-dipole"), reason="data/rewards holds no speed-dipole runs")
def test_dipole_front_reads_the_named_reward_at_each_of_its_bounds():
    """The front of the first (plain-mean) reward: one row per bound it trained, each its best run by fitness."""
    bounds = sorted({args["dipole_max"] for rb, mode, args in other_rewards.trained(STUDY, "speed-dipole")
                     if (rb, mode) == (8.0, "S")}, reverse=True)
    front = other_rewards.dipole_front(STUDY, 8.0, evaluations=8, reward="speed-dipole")
    assert [r.dipole_max for r in front] == bounds and {r.reward for r in front} == {"speed-dipole"}
    for r in front:
        best = results.best_run(8.0, "S", STUDY, reward="speed-dipole", reward_args={"dipole_max": r.dipole_max})
        assert r.seed == best.spec.seed


@pytest.mark.skipif(not other_rewards.trained(STUDY, DIPOLE), reason="data/rewards holds no speed-stroke-dipole runs")
def test_the_analytic_front_continued_down_the_bounds_meets_each_and_reaches_pullers():
    """Started from the speed optimum at every bound, CMA-ES ends without a periodic stroke from X = 1.5 down at
    R_b = 5; continued from the looser bound's optimum it finds a stroke at each. Each meets its bound to 0.1 (the
    tapered mean the reward bounds is within 0.044 of the strokes' p_bar in the shipped runs; 0.1 leaves room for the
    penalty's soft edge), and the tightest is a puller swimming forward."""
    front = other_rewards.dipole_front(STUDY, 5.0)
    assert [r.dipole_max for r in front] == sorted((r.dipole_max for r in front), reverse=True)
    for r in front:
        assert r.analytic_speed and r.analytic_speed > 0, r
        assert r.analytic_dipole_mean <= r.dipole_max + 0.1, r
    assert front[-1].dipole_max < 0 and front[-1].analytic_dipole_mean < 0


def test_reward_optima_keep_the_better_start():
    """Each R_b after the first also starts from the optimum before it: its optimum is no worse than from its own
    speed optimum or from the optimum before alone."""
    optima = other_rewards.reward_optima([7.0, 6.0], EFFICIENCY, evaluations=48)
    assert [a["rb"] for a in optima] == [6.0, 7.0]
    fast = policy_maps.optimise_analytic(Params(R_b=7.0), evaluations=48)
    starts = [(fast.l_a, fast.l_b, fast.c_a), tuple(optima[0][k] for k in ("l_a", "l_b", "c_a"))]
    for start in starts:  # no worse than from either start alone
        alone = other_rewards.analytic_optimum(7.0, EFFICIENCY, start=start, evaluations=48)
        assert ("efficiency" in optima[1], optima[1]["fitness"]) >= ("efficiency" in alone, alone["fitness"])
