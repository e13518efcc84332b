"""The studies' answers as typed rows (`analysis.answers`): their numbers, verdicts and cache."""

import json
import math

import pytest

import biflag
from biflag.analysis import answers
from biflag.model.params import ROOM_KT

NAN = float("nan")


def _robust_row(kT, fitness, locking=0.99, slips=0.0, slips_se=0.0, frequency=0.03):
    return {"kT": kT, "realizations": 1 if not kT else 32, "fitness": fitness, "fitness_se": 0.0 if not kT else 1e-4,
            "frequency": frequency, "frequency_se": 1e-4, "locking": locking, "slips_per_stroke": slips,
            "slips_per_stroke_se": slips_se, "deepest_overlap": 10 * kT, "differences": [0.0]}


def _trained_row(**changes):
    fits = {f"{prefix}_{key}": value for prefix, values in (("fit", (-2.17, 8.4, 1.13, 7.32, 0.92, 0.81, 0.97)),
                                                            ("quiet_fit", (-5.11, 8.03, 1.43, 6.37, 0.95, 0.94, 0.99)))
            for key, value in zip(answers.FIT_KEYS, values)}
    return {"rb": 8.0, "mode": "N", "kT": 0.003, "seed": 4, "quiet_seed": 7, "runs": 10, "ended_early": 0,
            "realizations": 32,
            "trained": 0.0109, "trained_se": 1.2e-4, "quiet": 0.0083, "quiet_se": 5.4e-4, "gain": 0.0026,
            "gain_se": 5.6e-4, "seeds_gain": 0.0019, "seeds_gain_se": 3e-4, "seeds_faster": 7, "seeds_slower": 1,
            "trained_overlapped": 1, "quiet_overlapped": 20, **fits, **changes}


def sample_noise(trained: bool = True) -> answers.NoiseStudy:
    """A noise study of two (R_b, mode): at R_b = 5 S synchrony is lost (0.0131) after the speed halves (0.00737)."""
    robust = {(5.0, "S"): [_robust_row(0.0, 0.013), _robust_row(ROOM_KT, 0.0128), _robust_row(0.00737, 0.006),
                           _robust_row(0.0131, 0.004, 0.3, 0.05, 0.01), _robust_row(0.0233, 0.003, 0.1, 0.2, 0.05)],
              (8.0, "N"): [_robust_row(0.0, 0.011), _robust_row(ROOM_KT, 0.0109), _robust_row(0.00737, 0.0105, 0.4),
                           _robust_row(0.0131, 0.007, 0.2, 0.1, 0.01)]}
    checks = [{"rb": 5.0, "mode": "S", "kT": 0.0131, "refinement": n, "fitness": f, "fitness_se": 1e-4}
              for n, f in ((1, 0.0040), (2, 0.0041), (4, 0.0039))]
    diffusion = [{"rb": 5.0, "mode": "S", "kT": kT, "realizations": 16, "steps": 100_000, "D": d, "D_se": se}
                 for kT, d, se in ((ROOM_KT, 1e-6, 2e-6), (0.0131, 3e-3, 2e-4))]
    comparisons = [_trained_row(), _trained_row(kT=0.01, trained=0.0095, quiet=0.0029),
                   _trained_row(kT=ROOM_KT, seeds_gain=-0.0004, seeds_gain_se=0.0003)] if trained else []
    return answers.NoiseStudy.of(robust, checks, diffusion, comparisons)


def sample_rewards() -> answers.RewardsStudy:
    strokes = [{"rb": rb, "mode": mode, "runs": 10, "efficiency": e, "speed": 0.0097, "frequency": 0.0154,
                "power_ratio": 0.355, "dipole_mean": 3.85, "speed_trained_efficiency": 0.00243,
                "speed_trained_speed": 0.01296, "speed_trained_frequency": 0.02}
               for rb, mode, e in ((5.0, "S", 0.00298), (6.0, "S", 0.00306), (5.0, "N", 0.0027))]
    strokes.append({"rb": 7.0, "mode": "S", "runs": 10})  # no periodic stroke: no row
    optima = [{"rb": 5.0, "efficiency": 0.0026}, {"rb": 6.0, "efficiency": 0.0031}]
    efficiency_windows = [{"rb": 3.0, "window_efficiency": 0.002, "tapered_efficiency": 0.001,
                           "stroke_efficiency": None}]
    efficiency_windows += [{"rb": 4.0, "window_efficiency": w, "tapered_efficiency": t, "stroke_efficiency": e}
                           for w, t, e in ((0.0031, 0.0019, 0.0018), (0.0033, 0.0021, 0.0020))]
    dipole_windows = [{"rb": 8.0, "dipole_max": -2.0, "window_dipole": w, "tapered_dipole": t, "stroke_dipole": p}
                      for w, t, p in ((-2.1, 1.7, 1.62), (-2.3, -2.5, None), (-2.5, 1.3, 1.3))]
    fronts = {5.0: [{"dipole_max": x, "dipole_mean": p, "speed": v, "analytic_dipole_mean": a, "analytic_speed": av}
                    for x, p, v, a, av in ((3.0, 2.9, 0.0127, 2.98, 0.0123), (-1.0, -1.01, 0.0104, None, None),
                                           (-2.0, -2.0, 0.0096, -2.03, 0.0083))],
              8.0: [{"dipole_max": 0.0, "dipole_mean": 0.2, "speed": 0.0101, "analytic_dipole_mean": None,
                     "analytic_speed": None}]}
    pushers = {5.0: {"speed": 0.013, "dipole_mean": 5.16}, 8.0: {"speed": 0.0106, "dipole_mean": 3.77}}
    return answers.RewardsStudy.of(strokes, optima, efficiency_windows, dipole_windows, fronts, pushers)


def test_temperatures_are_in_kelvin_with_their_kT():
    assert answers.temperature(ROOM_KT) == "300 K (kT = 4.1×10⁻⁴)"
    assert answers.temperature(0.0131) == "9,500 K (kT = 1.3×10⁻²)"  # 0.0131 / 4.14e-4 x 300 K = 9488 K
    assert answers.temperatures(ROOM_KT, 0.0131) == "300–9,500 K (kT = 4.1×10⁻⁴–1.3×10⁻²)"
    assert answers.scientific(2.5) == "2.5" and answers.scientific(1234.0) == "1.2×10³"


def test_robustness_rows_read_the_levels_and_whether_synchrony_goes_first():
    s, n = sample_noise().robustness
    # 5 S: halves at 0.00737 (0.006 < 0.0065), slips from 0.0131 (0.05 > 2 x 0.01), gone at 0.0233 (< 0.25 x 0.013)
    assert (s.speed_halved, s.slips_begin, s.sync_lost, s.stroke_gone) == (0.00737, 0.0131, 0.0131, 0.0233)
    assert s.verdict == "after" and s.fitness[s.at(ROOM_KT)] == pytest.approx(0.0128 / 0.013)
    # 8 N: locking 0.4 < 0.5 at 0.00737, and the speed never halves (0.007 > 0.0055): synchrony goes first
    assert (n.sync_lost, n.speed_halved) == (0.00737, None) and n.verdict == "before"


def test_synchrony_kept_while_the_speed_halves_is_said_so():
    """No loss of synchrony in the range, the speed halving: "not lost", and no "before" clause to contradict it."""
    rows = [_robust_row(0.0, 0.013), _robust_row(ROOM_KT, 0.0128), _robust_row(0.00737, 0.006)]
    study = answers.NoiseStudy.of({(5.0, "S"): rows}, [], [], [])
    (r,) = study.robustness
    assert (r.sync_lost, r.speed_halved, r.verdict) == (None, 0.00737, "not lost")
    third = answers.robustness_answer(study)[-1]
    assert third.startswith("Synchrony holds in the range studied, while the speed halves at 5,300 K")
    assert "before" not in third


def test_time_step_and_diffusion_verdicts():
    study = sample_noise()
    assert [t.verdict for t in study.time_steps] == ["agrees"]
    assert [d.verdict for d in study.diffusion] == ["D ~ 0", "D > 0"]  # 1e-6 +- 2e-6; 3e-3 +- 2e-4
    off = answers.TimeStep(5.0, "S", 0.0131, (1, 2), (0.004, 0.0045), (1e-4, 1e-4))
    assert off.verdict == "depends on dt"  # 5e-4 apart, 2 x 1.4e-4 allowed


def test_noise_training_verdicts_use_the_paired_rule():
    rows = sample_noise().training
    assert [r.verdict for r in rows] == ["faster", "faster", "same"]  # 0.0019 +- 3e-4; -0.0004 +- 3e-4
    assert rows[0].best_verdict == "faster" and rows[0].ratio == pytest.approx(0.0109 / 0.0083)
    untested = answers.NoiseTraining.of(_trained_row(seeds_gain_se=NAN, quiet=-0.001))
    assert untested.verdict == "untested" and math.isnan(untested.ratio)
    answer = answers.training_answer(sample_noise())
    assert answer.startswith("Yes at 2 of 3 (R_b, mode, kT), from 2,200 K")  # 0.003: 2173 K
    assert "by 6.3 s.e. or more" in answer and "1.31 to 3.28 times" in answer  # 0.0019 / 3e-4; 0.0095 / 0.0029
    exact = answers.NoiseStudy.of({}, [], [], [_trained_row(seeds_gain_se=0.0)]).training
    assert exact[0].verdict == "faster"  # a gain without spread: stated without a count of s.e.
    assert "beats its twin. There" in answers.training_answer(answers.NoiseStudy((), (), (), exact))


def test_noise_training_that_never_pays_counts_where_it_costs():
    rows = [_trained_row(seeds_gain=-0.0009), _trained_row(kT=0.01, seeds_gain=-0.0001), _trained_row(kT=ROOM_KT,
                                                                                                  seeds_gain=-0.002)]
    answer = answers.training_answer(answers.NoiseStudy.of({}, [], [], rows))  # s.e. 3e-4: slower, same, slower
    assert answer.startswith("No: at none of 3 (R_b, mode, kT)") and "; at 2 it is slower" in answer
    assert "typical gain -24.1 to -1.2 % of the best twin's fitness" in answer  # -0.002 and -0.0001 of 0.0083
    assert "slower" not in answers.training_answer(answers.NoiseStudy.of({}, [], [], rows[1:2]))
    single = answers.NoiseStudy.of({}, [], [], [_trained_row(seeds_gain_se=NAN)])  # one seed: no spread
    assert answers.training_answer(single).startswith("Untested")


def test_runs_that_ended_early_are_counted_in_the_runs_column():
    rows = answers.NoiseStudy.of({}, [], [], [_trained_row(), _trained_row(kT=0.01, ended_early=1)]).training
    text = answers.training_markdown(rows)
    assert "| 10 (1 ended early) |" in text and text.count("ended early) |") == 1


def test_noise_training_not_yet_trained_says_so():
    study = sample_noise(trained=False)
    assert answers.training_answer(study) == answers.NOT_TRAINED
    assert answers.NOT_TRAINED in answers.noise_markdown(study)


def test_rewards_rows_and_verdicts():
    study = sample_rewards()
    assert [(r.rb, r.mode, r.verdict) for r in study.efficiency] == [
        (5.0, "S", "above"), (6.0, "S", "below"), (5.0, "N", "untested")]  # N: not optimised
    assert [(w.rb, w.runs, w.verdict) for w in study.efficiency_windows] == [(3.0, 1, "no stroke"), (4.0, 2, "gamed")]
    (w,) = study.dipole_windows
    assert (w.runs, w.with_stroke, w.above, w.verdict) == (3, 2, 2, "gamed")
    assert w.window == pytest.approx(-2.3) and w.strokes == pytest.approx(1.46)  # no stroke in run 1: left out
    five, eight = study.pullers
    assert (five.verdict, five.fastest_bound, five.tightest_bound) == ("puller", -1.0, -2.0)
    assert eight.verdict == "no puller"
    assert "at R_b = 5, p̄ = -1.01 at 0.80 of the pusher's speed" in answers.puller_answer(study)
    assert answers.efficiency_answer(study).startswith("The most efficient stroke reaches 0.31 % (R_b = 6, S")


def test_the_cache_round_trips_and_refuses_other_versions(tmp_path):
    for study in (sample_noise(), sample_rewards()):
        path = answers.write(tmp_path, study)
        assert repr(answers.read(tmp_path, path.stem.removeprefix("answers_"))) == repr(study)  # NaN != NaN
    assert answers.read(tmp_path / "none", "noise") is None
    cached = json.loads(path.read_text())
    path.write_text(json.dumps({**cached, "biflag": "0.0.1"}))
    with pytest.raises(answers.StaleAnswers, match=f"written by biflag 0.0.1, this is {biflag.__version__}"):
        answers.read(tmp_path, "rewards")
    del cached["rows"]["pullers"][0]["pusher_speed"]  # a field this version reads
    path.write_text(json.dumps(cached))
    with pytest.raises(answers.StaleAnswers, match="unreadable"):
        answers.read(tmp_path, "rewards")
    path.write_text("{not json")
    with pytest.raises(answers.StaleAnswers, match="unreadable"):
        answers.read(tmp_path, "rewards")
