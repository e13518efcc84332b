"""The noise study's analysis: phases, slips, robustness rows, paired comparisons."""

import json
import shutil

import numpy as np
import pytest

from biflag.analysis import noise
from biflag.data import results
from biflag.model.params import Params
from biflag.model.policies import sign_policy
from biflag.model.trajectory import Trajectory

P = Params(R_b=5.0)
SIGN = sign_policy(-5.0, 8.0, 1.5)


def _circling(steps: int, f2: float, f3: float) -> Trajectory:
    """Body fixed at the origin; beads 2 and 3 circle about mirror-image centres at frequencies f2 and f3."""
    t = np.arange(steps + 1) * P.dt
    pos = np.zeros((steps + 1, 3, 2))
    pos[:, 1] = np.stack([10 + np.cos(2 * np.pi * f2 * t), 3 + np.sin(2 * np.pi * f2 * t)], axis=1)
    pos[:, 2] = np.stack([10 + np.cos(2 * np.pi * f3 * t), -3 - np.sin(2 * np.pi * f3 * t)], axis=1)
    zeros = np.zeros((steps, 3, 2))
    return Trajectory(P, pos, zeros, zeros, np.zeros((steps, 3)))


def test_mirror_synchronous_beads_are_locked_and_the_frequency_is_found():
    s = noise.synchrony(_circling(20_000, 0.02, 0.02), period_steps=500, transient=0)
    assert s["frequency"] == pytest.approx(0.02, rel=1e-3)
    assert s["locking"] == pytest.approx(1.0, abs=1e-9) and s["slips_per_stroke"] == 0


def test_detuned_beads_slip_once_per_beat():
    """Frequencies 0.020 and 0.021: the difference gains a turn every 1/0.001 time units."""
    traj = _circling(40_000, 0.020, 0.021)
    s = noise.synchrony(traj, period_steps=500, transient=0)
    beats = 0.001 * 40_000 * P.dt
    assert abs(s["slips_per_stroke"] * 0.0205 * 40_000 * P.dt - beats) <= 1  # slips counted = beats, +-1 at the ends
    assert s["locking"] < 0.5


def test_jitter_about_half_a_turn_is_no_slip():
    rng = np.random.default_rng(0)
    jitter = 2 * np.pi * (0.5 + 0.05 * rng.standard_normal(5000))  # within 0.5 +- 0.2 turns (4 sigma)
    assert np.sum(np.diff(np.round(jitter / (2 * np.pi))) != 0) > 100  # plain rounding would count these
    assert noise.count_slips(jitter) == 0
    assert noise.count_slips(np.linspace(0, 2 * np.pi * 3, 5000)) == 3


def test_a_wander_of_half_a_turn_and_back_is_no_slip_and_a_turn_with_jitter_is_one():
    """The old count rounded where it started to a whole turn, so 0.2 -> 0.8 -> 0.2 turns counted two slips."""
    rng = np.random.default_rng(1)
    there_and_back = np.concatenate([np.linspace(0.2, 0.8, 500), np.linspace(0.8, 0.1, 500)])
    assert noise.count_slips(2 * np.pi * there_and_back) == 0
    jitter = 0.3 * rng.uniform(-1, 1, 3000)  # +-0.3 turns about the path, at every sample
    one_turn = np.concatenate([np.zeros(1000), np.linspace(0, 1, 1000), np.ones(1000)]) + jitter
    # over 100 samples the running mean's jitter is 0.3 / sqrt(3 x 100) = 0.017 turns, 1/15 of the 0.25 margin
    assert noise.count_slips(2 * np.pi * one_turn, window=100) == 1
    back_and_forth = np.concatenate([np.linspace(0, 1.05, 1000), np.linspace(1.05, -0.05, 1000)])
    assert noise.count_slips(2 * np.pi * back_and_forth) == 2  # a whole turn gained, then a whole turn lost


def test_robustness_rows_at_zero_and_tiny_noise_agree():
    rows = noise.robustness(SIGN, P, P.initial_positions(), kTs=(0.0, 1e-9), realizations=4)
    quiet, tiny = rows
    assert quiet.realizations == 1 and quiet.fitness_se == 0.0
    assert tiny.realizations == 4 and tiny.overlapping == 0 and tiny.deepest_overlap == 0.0
    # the sign policy's switching amplifies a 1e-9 perturbation to ~1e-3 of the speed (a shifted phase), no more
    assert tiny.fitness == pytest.approx(quiet.fitness, rel=5e-3)
    assert tiny.speed == pytest.approx(quiet.speed, rel=5e-3)
    assert quiet.locking == pytest.approx(1.0, abs=1e-3)  # the sign policy beats mirror-symmetrically


def test_head_to_head_pairs_realizations():
    """A policy against itself: identical fitness in every realization, so the paired difference is exactly 0."""
    fits = {n: c.fitness for n, c in noise.head_to_head({"a": SIGN, "b": SIGN}, Params(R_b=5.0, kT=1e-3),
                                                          realizations=6).items()}
    assert np.array_equal(fits["a"], fits["b"]) and np.std(fits["a"]) > 0
    assert noise.paired_difference(fits["a"], fits["b"]) == (0.0, 0.0)
    later = noise.head_to_head({"a": SIGN}, Params(R_b=5.0, kT=1e-3), realizations=3, first=3)["a"].fitness
    assert np.array_equal(later, fits["a"][3:])  # realization r is the same draw whichever block it is read in


NOISE_STUDY = results.DATA / "noise"


@pytest.mark.skipif(not noise.trained_levels(NOISE_STUDY, 8.0, "S"), reason="data/noise holds no R_b 8 S runs")
def test_noise_training_picks_both_bests_alike_in_realizations_held_out_from_the_comparison():
    """Each side's best (noise-trained runs; their noise-free twins, same seeds) is the best in realizations
    n .. 2n-1; the comparison, its gain and the seed-paired gains are read in realizations 0 .. n-1, all from the
    paper's start."""
    n, kT = 4, noise.trained_levels(NOISE_STUDY, 8.0, "S")[0]
    row = noise.noise_training(NOISE_STUDY, [8.0], ["S"], realizations=n)[0]
    params = Params(R_b=8.0, kT=kT)
    runs = {r.spec.seed: r.policy() for r in results.runs(8.0, "S", NOISE_STUDY, kT=kT)}
    twins = {r.spec.seed: r.policy() for r in results.runs(8.0, "S") if r.spec.seed in runs}
    assert len(twins) == len(runs) >= 2
    sides = {"trained": runs, "quiet": twins}
    held_out = {side: {s: c.fitness.mean() for s, c in noise.head_to_head(group, params, n, first=n).items()}
                for side, group in sides.items()}
    compared = {side: {s: c for s, c in noise.head_to_head(group, params, n).items()} for side, group in sides.items()}
    assert row.kT == kT and row.runs == len(runs) and row.realizations == n
    for side, seed in (("trained", row.seed), ("quiet", row.quiet_seed)):
        assert seed == max(held_out[side], key=held_out[side].get)
        assert getattr(row, side) == pytest.approx(compared[side][seed].fitness.mean(), rel=1e-12)
        assert getattr(row, f"{side}_overlapped") == compared[side][seed].overlapped.sum()
    gains = [compared["trained"][s].fitness.mean() - compared["quiet"][s].fitness.mean() for s in runs]
    assert row.seeds_gain == pytest.approx(np.mean(gains), rel=1e-9)
    assert row.seeds_gain_se == pytest.approx(np.std(gains, ddof=1) / np.sqrt(len(gains)), rel=1e-9)
    paired = [noise.paired_difference(compared["trained"][s].fitness, compared["quiet"][s].fitness) for s in runs]
    assert (row.seeds_faster, row.seeds_slower) == (sum(g > 2 * e for g, e in paired),
                                                    sum(g < -2 * e for g, e in paired))
    fit = dict(zip(noise.FIT_KEYS, row.fit))
    assert fit["l23_at_l_b"] == pytest.approx(fit["l_a"] + fit["c_a"] * fit["l_b"])
    assert 0.5 < row.quiet_fit[noise.FIT_KEYS.index("agreement_f12")] <= 1


@pytest.mark.skipif(not noise.trained_levels(NOISE_STUDY, 8.0, "S"), reason="data/noise holds no R_b 8 S runs")
def test_noise_training_counts_the_runs_that_ended_early(tmp_path):
    kT = noise.trained_levels(NOISE_STUDY, 8.0, "S")[0]
    for run in results.runs(8.0, "S", NOISE_STUDY, kT=kT)[:2]:
        shutil.copytree(run.folder, tmp_path / "runs" / run.folder.name)
    meta = tmp_path / "runs" / run.folder.name / "metadata.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "ended_early": "neat-python could not breed"}))
    results.write_index(tmp_path)
    results.write_manifest(tmp_path)
    assert [row.ended_early for row in noise.noise_training(tmp_path, [8.0], ["S"], realizations=2)] == [1]


@pytest.mark.skipif(not noise.trained_levels(NOISE_STUDY, 8.0, "S"), reason="data/noise holds no R_b 8 S runs")
def test_noise_training_names_missing_twins_and_skips_body_sizes_without_noise_runs(tmp_path):
    assert noise.noise_training(NOISE_STUDY, [3.0], ["S"], realizations=2, quiet_data=tmp_path) == []  # no twins read
    (tmp_path / "runs").mkdir()
    shutil.copytree(results.DATA / "runs" / "rb8_S_seed0", tmp_path / "runs" / "rb8_S_seed0")
    results.write_index(tmp_path)
    results.write_manifest(tmp_path)
    with pytest.raises(results.MissingResult, match=r"mode S, seeds \[1, 2, .*the twins of the runs trained at kT"):
        noise.noise_training(NOISE_STUDY, [8.0], ["S"], realizations=2, quiet_data=tmp_path)


def test_one_value_has_no_standard_error():
    assert noise._mean_se([0.3])[0] == 0.3 and np.isnan(noise._mean_se([0.3])[1])


def _level(kT, fitness, locking=1.0, slips=0.0, slips_se=0.0, frequency=0.03):
    return noise.Level(kT, 4, fitness, 0.0, fitness, 0.0, frequency, 1e-4, locking, 0.0, slips, slips_se, 0, 0.0, 0.0,
                       np.zeros(0))


def test_the_levels_where_slips_begin_synchrony_is_lost_the_speed_halves_and_the_stroke_is_gone():
    rows = [_level(0.0, 0.01), _level(1e-3, 0.009, slips=0.001, slips_se=0.001),  # a slip rate within 2 s.e.
            _level(3e-3, 0.006, 0.9, 0.003, 0.001), _level(5e-3, 0.004, 0.3, 0.2, 0.05),
            _level(1e-2, 0.002, 0.1, 0.5, 0.1), _level(3e-2, 0.004, frequency=0.0)]
    assert noise.slips_begin(rows) == 3e-3
    assert noise.sync_lost(rows) == 5e-3 and noise.sync_lost(rows, max_slips=0.5, min_locking=0.05) is None
    assert noise.speed_halved(rows) == 5e-3
    assert noise.stroke_gone(rows) == 1e-2  # below 25 % of the noise-free fitness
    assert noise.stroke_gone(rows[:5] + [_level(2e-2, 0.004)]) == 1e-2
    assert noise.stroke_gone(rows[:4]) is None and noise.stroke_gone([rows[0], rows[-1]]) == 3e-2  # no stroke
    assert noise.sync_lost(rows[:1] + rows[-1:]) is None  # synchrony is not judged where the stroke is gone


def test_time_steps_agree_within_two_combined_standard_errors():
    def check(fitness, se):
        return noise.TimeStep(5.0, "S", 0.01, (1, 2, 4)[:len(fitness)], fitness, se).verdict
    assert check((1.0, 1.08, 0.95), (0.03, 0.03, 0.04)) is noise.Verdict.AGREES  # 0.08 < 2 * 0.042
    assert check((1.0, 1.09), (0.03, 0.01)) is noise.Verdict.DEPENDS_ON_DT  # 0.09 > 2 * 0.032


def test_time_step_check_refines_over_the_same_window():
    row = noise.time_step_check(SIGN, P, 1e-9, realizations=3, refinements=(1, 2), mode="S")
    assert (row.rb, row.mode, row.refinements) == (P.R_b, "S", (1, 2))
    assert row.fitness[1] == pytest.approx(row.fitness[0], rel=0.02)  # Euler's error at dt: ~1 %


def test_the_phase_difference_diffuses_under_noise_and_not_without():
    """Without noise every realization is the same stroke: no spread, D = 0 exactly. Under strong noise
    (kT = 0.1, where the strokes slip) the phase difference wanders: D > 0 by more than 2 s.e. over 8
    realizations."""
    quiet, noisy = noise.phase_diffusion(SIGN, P, P.initial_positions(), (0.0, 0.1), realizations=8, steps=20_000)
    assert quiet.D == pytest.approx(0.0, abs=1e-15)
    assert noisy.D > 2 * noisy.D_se > 0 and noisy.verdict is noise.Verdict.DIFFUSES


def test_the_stop_rules_tables_are_shipped_and_checked():
    robust, trained = noise.stop_rule_tables()
    assert {r["mode"] for r in robust} == {"S", "N"} and len(trained) == 13
    assert {"collisions", "fitness"} <= set(robust[0]) and "trained_collided" in trained[0]  # the old columns


def test_the_running_mean_averages_exactly_its_window():
    x = np.arange(10.0)[:, None]
    assert noise._running_mean(x, 4)[5, 0] == np.mean([3, 4, 5, 6])  # samples i - 2 .. i + 1
    assert noise._running_mean(x, 3)[5, 0] == 5.0 and noise._running_mean(x, 3)[0, 0] == 0.5  # shorter at the ends


def test_a_paired_difference_is_decided_at_two_standard_errors():
    assert [noise.verdict(g, 1.0).value for g in (2.01, 1.99, -1.99, -2.01)] == ["faster", "same", "same", "slower"]
    assert noise.verdict(5.0, float("nan")) is noise.Verdict.UNTESTED  # one run: no spread, no decision


def test_selection_noise_is_one_policy_s_spread_over_realizations_against_the_policies_spread_in_one(monkeypatch):
    """Two policies whose fitness over three realizations is 1, 2, 3 and 11, 12, 13: each spreads by 1 over the
    realizations, the two by sd(1, 11) = 7.07 in each one; the draws a mean needs: (1 / 7.07)^2."""
    asked = []

    def contest(policies, params, realizations, first):
        asked.append((len(policies), params.kT, realizations, first))
        return {seed: noise.Contest(np.array([1.0, 2.0, 3.0]) + 10 * i, np.zeros(3, bool))
                for i, seed in enumerate(policies)}

    kT = noise.trained_levels(NOISE_STUDY, 8.0, "S")[0]
    monkeypatch.setattr(noise, "trained_levels", lambda data, rb, mode: [kT])
    monkeypatch.setattr(noise, "head_to_head", contest)
    monkeypatch.setattr(results, "runs", lambda rb, mode, data, kT: [type("R", (), {
        "spec": type("S", (), {"seed": s})(), "policy": lambda self: None})() for s in (0, 1)])
    row, = noise.selection_noise(NOISE_STUDY, [8.0], ["S"], realizations=3)
    assert (row.between_realizations, row.between_policies) == pytest.approx((1.0, np.sqrt(50)))
    assert row.draws_needed == pytest.approx(1 / 50)
    assert asked == [(2, kT, 3, noise.SELECTION_REALIZATIONS)]



def test_the_study_stops_on_a_deleted_noise_study_rather_than_dropping_its_section(tmp_path):
    """Issue 34.3: notebook 08's study asks which levels were trained (`trained_levels`) before it compares the
    noise-trained runs; with data/noise deleted from a data folder that lists it, that is tampered data, not "no
    runs", so the notebook stops instead of quietly leaving its noise-training section out."""
    data = shutil.copytree(results.DATA, tmp_path / "data")
    shutil.rmtree(data / "noise")
    with pytest.raises(results.TamperedData):
        noise.trained_levels(data / "noise", 5.0, "S")
    assert noise.trained_levels(results.DATA / "noise", 5.0, "S")  # the shipped study, intact, has its levels
