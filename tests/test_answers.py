"""The studies' answers (`analysis.answers`): their rows' verdicts (`noise`, `other_rewards`), their words and
their cache (`analysis.cache`)."""

import json
import math

import numpy as np
import pytest

import biflag
from biflag.analysis import answers, cache, noise, other_rewards, text
from biflag.analysis.noise import NoiseStudy, NoiseTraining
from biflag.analysis.noise import Verdict as V
from biflag.analysis.other_rewards import DipoleBound, Efficiency, RewardsStudy, Window
from biflag.analysis.other_rewards import Verdict as R
from biflag.model.params import ROOM_KT

NAN = float("nan")


def level(kT, fitness, locking=0.99, slips=0.0, slips_se=0.0, frequency=0.03) -> noise.Level:
    """One `robustness` level (kT = 0: one exact realization)."""
    return noise.Level(kT, 1 if not kT else 32, fitness, 0.0 if not kT else 1e-4, fitness, 0.0, frequency, 1e-4,
                       locking, 0.0, slips, slips_se, 0, 0.0, 10 * kT, np.zeros(1))


def trained_row(**changes) -> NoiseTraining:
    row = {"rb": 8.0, "mode": "N", "kT": 0.003, "runs": 10, "ended_early": 0, "realizations": 32, "seed": 4,
           "quiet_seed": 7, "trained": 0.0109, "trained_se": 1.2e-4, "quiet": 0.0083, "quiet_se": 5.4e-4,
           "gain": 0.0026, "gain_se": 5.6e-4, "seeds_gain": 0.0019, "seeds_gain_se": 3e-4, "seeds_faster": 7,
           "seeds_slower": 1, "trained_overlapped": 1, "quiet_overlapped": 20,
           "fit": (-2.17, 8.4, 1.13, 7.32, 0.92, 0.81, 0.97), "quiet_fit": (-5.11, 8.03, 1.43, 6.37, 0.95, 0.94, 0.99)}
    return NoiseTraining(**row | changes)


def sample_noise(trained: bool = True) -> NoiseStudy:
    """A noise study of two (R_b, mode): at R_b = 5 S synchrony is lost (0.0131) after the speed halves (0.00737)."""
    robust = {(5.0, "S"): [level(0.0, 0.013), level(ROOM_KT, 0.0128), level(0.00737, 0.006),
                           level(0.0131, 0.004, 0.3, 0.05, 0.01), level(0.0233, 0.003, 0.1, 0.2, 0.05)],
              (8.0, "N"): [level(0.0, 0.011), level(ROOM_KT, 0.0109), level(0.00737, 0.0105, 0.4),
                           level(0.0131, 0.007, 0.2, 0.1, 0.01)]}
    steps = (noise.TimeStep(5.0, "S", 0.0131, (1, 2, 4), (0.0040, 0.0041, 0.0039), (1e-4,) * 3),)
    diffusion = tuple(noise.Diffusion(5.0, "S", kT, 16, 100_000, d, se)
                      for kT, d, se in ((ROOM_KT, 1e-6, 2e-6), (0.0131, 3e-3, 2e-4)))
    comparisons = (trained_row(), trained_row(kT=0.01, trained=0.0095, quiet=0.0029),
                   trained_row(kT=ROOM_KT, seeds_gain=-0.0004, seeds_gain_se=0.0003)) if trained else ()
    return NoiseStudy(tuple(noise.summary(rb, mode, rows) for (rb, mode), rows in sorted(robust.items())), steps,
                      diffusion, comparisons)


def window(rb, efficiency=(NAN, NAN, None), dipole=(NAN, NAN, None), dipole_max=None) -> Window:
    """One run's `windows` row: (plain, tapered, strokes') efficiency and mean dipole."""
    return Window(rb, "S", "efficiency" if dipole_max is None else "speed-dipole", dipole_max, 0, 0.01, 0.01, 0.01,
                  0.01, *efficiency, *dipole)


def sample_rewards() -> RewardsStudy:
    efficiency = tuple(Efficiency(rb, mode, 10, 0, e, 0.0097, 0.0154, 0.355, 3.85, 0.00243, 0.01296, 0.02, 0.3, a)
                       for rb, mode, e, a in ((5.0, "S", 0.00298, 0.0026), (6.0, "S", 0.00306, 0.0031),
                                              (5.0, "N", 0.0027, None)))
    runs = [window(3.0, (0.002, 0.001, None))] + [window(4.0, e) for e in ((0.0031, 0.0019, 0.0018),
                                                                           (0.0033, 0.0021, 0.0020))]
    dipoles = [window(8.0, dipole=d, dipole_max=-2.0) for d in ((-2.1, 1.7, 1.62), (-2.3, -2.5, None),
                                                                (-2.5, 1.3, 1.3))]
    fronts = {5.0: [DipoleBound(5.0, *b, "S", "speed-stroke-dipole", 0)
                    for b in ((3.0, 2.9, 0.0127, 2.98, 0.0123), (-1.0, -1.01, 0.0104, None, None),
                              (-2.0, -2.0, 0.0096, -2.03, 0.0083))],
              8.0: [DipoleBound(8.0, 0.0, 0.2, 0.0101, None, None, "S", "speed-stroke-dipole", 0)]}
    pushers = {5.0: {"speed": 0.013, "dipole_mean": 5.16}, 8.0: {"speed": 0.0106, "dipole_mean": 3.77}}
    return RewardsStudy(efficiency, other_rewards.efficiency_windows(runs), other_rewards.dipole_windows(dipoles),
                        tuple(b for rows in fronts.values() for b in rows),
                        tuple(other_rewards.puller(rows, pushers[rb]) for rb, rows in fronts.items()))


def test_temperatures_are_in_kelvin_with_their_kT():
    assert text.temperature(ROOM_KT) == "300 K (kT = 4.1×10⁻⁴)"
    assert text.temperature(0.0131) == "9,500 K (kT = 1.3×10⁻²)"  # 0.0131 / 4.14e-4 x 300 K = 9488 K
    assert text.temperatures(ROOM_KT, 0.0131) == "300–9,500 K (kT = 4.1×10⁻⁴–1.3×10⁻²)"
    assert text.scientific(2.5) == "2.5" and text.scientific(1234.0) == "1.2×10³"


def test_robustness_rows_read_the_levels_and_whether_synchrony_goes_first():
    s, n = sample_noise().robustness
    # 5 S: halves at 0.00737 (0.006 < 0.0065), slips from 0.0131 (0.05 > 2 x 0.01), gone at 0.0233 (< 0.25 x 0.013)
    assert (s.speed_halved, s.slips_begin, s.sync_lost, s.stroke_gone) == (0.00737, 0.0131, 0.0131, 0.0233)
    assert s.verdict is V.AFTER and s.fitness[s.at(ROOM_KT)] == pytest.approx(0.0128 / 0.013)
    # 8 N: locking 0.4 < 0.5 at 0.00737, and the speed never halves (0.007 > 0.0055): synchrony goes first
    assert (n.sync_lost, n.speed_halved) == (0.00737, None) and n.verdict is V.BEFORE


def test_synchrony_kept_while_the_speed_halves_is_said_so():
    """No loss of synchrony in the range, the speed halving: "not lost", and no "before" clause to contradict it."""
    study = NoiseStudy((noise.summary(5.0, "S", [level(0.0, 0.013), level(ROOM_KT, 0.0128), level(0.00737, 0.006)]),))
    (r,) = study.robustness
    assert (r.sync_lost, r.speed_halved, r.verdict) == (None, 0.00737, V.NOT_LOST)
    third = answers.robustness_answer(study)[-1]
    assert third.startswith("Synchrony holds in the range studied, while the speed halves at 5,300 K")
    assert "before" not in third


def test_time_step_and_diffusion_verdicts():
    study = sample_noise()
    assert [t.verdict for t in study.time_steps] == [V.AGREES]  # 1e-4 and 1e-4 apart, 2 x 1.4e-4 allowed
    assert [d.verdict.value for d in study.diffusion] == ["D ~ 0", "D > 0"]  # 1e-6 +- 2e-6; 3e-3 +- 2e-4
    off = noise.TimeStep(5.0, "S", 0.0131, (1, 2), (0.004, 0.0045), (1e-4, 1e-4))
    assert off.verdict.value == "depends on dt"  # 5e-4 apart, 2 x 1.4e-4 allowed


def test_noise_training_verdicts_use_the_paired_rule():
    rows = sample_noise().training
    assert [r.verdict for r in rows] == [V.FASTER, V.FASTER, V.SAME]  # 0.0019 +- 3e-4; -0.0004 +- 3e-4
    assert rows[0].best_verdict is V.FASTER and rows[0].ratio == pytest.approx(0.0109 / 0.0083)
    untested = trained_row(seeds_gain_se=NAN, quiet=-0.001)
    assert untested.verdict is V.UNTESTED and math.isnan(untested.ratio)
    answer = answers.training_answer(sample_noise())
    assert answer.startswith("Yes at 2 of 3 (R_b, mode, kT), from 2,200 K")  # 0.003: 2173 K
    assert "by 6.3 s.e. or more" in answer and "1.31 to 3.28 times" in answer  # 0.0019 / 3e-4; 0.0095 / 0.0029
    exact = (trained_row(seeds_gain_se=0.0),)
    assert exact[0].verdict is V.FASTER  # a gain without spread: stated without a count of s.e.
    assert "beats its twin. There" in answers.training_answer(NoiseStudy(training=exact))


def test_noise_training_that_never_pays_counts_where_it_costs():
    rows = (trained_row(seeds_gain=-0.0009), trained_row(kT=0.01, seeds_gain=-0.0001),
            trained_row(kT=ROOM_KT, seeds_gain=-0.002))
    answer = answers.training_answer(NoiseStudy(training=rows))  # s.e. 3e-4: slower, same, slower
    assert answer.startswith("No: at none of 3 (R_b, mode, kT)") and "; at 2 it is slower" in answer
    assert "typical gain -24.1 to -1.2 % of the best twin's fitness" in answer  # -0.002 and -0.0001 of 0.0083
    assert "slower" not in answers.training_answer(NoiseStudy(training=rows[1:2]))
    single = NoiseStudy(training=(trained_row(seeds_gain_se=NAN),))  # one seed: no spread
    assert answers.training_answer(single).startswith("Untested")


def test_runs_that_ended_early_are_counted_in_the_runs_column():
    markdown = answers.training_markdown([trained_row(), trained_row(kT=0.01, ended_early=1)])
    assert "| 10 (1 ended early) |" in markdown and markdown.count("ended early) |") == 1


def test_noise_training_not_yet_trained_says_so():
    study = sample_noise(trained=False)
    assert answers.training_answer(study) == answers.NOT_TRAINED
    assert answers.NOT_TRAINED in answers.noise_markdown(study)


def test_rewards_rows_and_verdicts():
    study = sample_rewards()
    assert [(r.rb, r.mode, r.verdict) for r in study.efficiency] == [
        (5.0, "S", R.ABOVE), (6.0, "S", R.BELOW), (5.0, "N", R.UNTESTED)]  # N: not optimised
    assert [(w.rb, w.runs, w.verdict) for w in study.efficiency_windows] == [(3.0, 1, R.NO_STROKE), (4.0, 2, R.GAMED)]
    (w,) = study.dipole_windows
    assert (w.runs, w.with_stroke, w.above, w.verdict) == (3, 2, 2, R.GAMED)
    assert w.window == pytest.approx(-2.3) and w.strokes == pytest.approx(1.46)  # no stroke in run 1: left out
    five, eight = study.pullers
    assert (five.verdict, five.fastest_bound, five.tightest_bound) == (R.PULLER, -1.0, -2.0)
    assert eight.verdict.value == "no puller"
    assert "at R_b = 5, p̄ = -1.01 at 0.80 of the pusher's speed" in answers.puller_answer(study)
    assert answers.efficiency_answer(study).startswith("The most efficient stroke reaches 0.31 % (R_b = 6, S")


def test_the_cache_round_trips_and_refuses_other_versions(tmp_path):
    for study in (sample_noise(), sample_rewards()):
        path = cache.write(tmp_path, study)
        assert repr(cache.read(tmp_path, path.stem.removeprefix("answers_"))) == repr(study)  # NaN != NaN
    assert cache.read(tmp_path / "none", "noise") is None
    cached = json.loads(path.read_text())
    path.write_text(json.dumps({**cached, "biflag": "0.0.1"}))
    with pytest.raises(cache.StaleAnswers, match=f"written by biflag 0.0.1, this is {biflag.__version__}"):
        cache.read(tmp_path, "rewards")
    del cached["rows"]["pullers"][0]["pusher_speed"]  # a field this version reads
    path.write_text(json.dumps(cached))
    with pytest.raises(cache.StaleAnswers, match="unreadable"):
        cache.read(tmp_path, "rewards")
    path.write_text("{not json")
    with pytest.raises(cache.StaleAnswers, match="unreadable"):
        cache.read(tmp_path, "rewards")


def test_the_cache_keeps_the_answers_not_what_the_figures_draw(tmp_path):
    """A study's figure data (the levels' phase differences, say) is not written; it reads back as its default."""
    drawn = NoiseStudy(sample_noise().robustness, levels={(5.0, "S"): [level(0.0, 0.013)]}, shown_rb=5.0)
    cache.write(tmp_path, drawn)
    kept = json.loads((tmp_path / "answers_noise.json").read_text())["rows"]
    assert set(kept) == {"robustness", "time_steps", "diffusion", "training", "selection"}
    back = cache.read(tmp_path, "noise")
    assert back.robustness == drawn.robustness and back.levels == {} and back.shown_rb == 0.0
