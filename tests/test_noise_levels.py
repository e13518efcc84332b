"""The heavy noise study: brackets from synthetic levels; a small study runs, resumes to the same bytes, refines
an undecided level, and reads back checked against its manifest."""

import shutil

import numpy as np
import pytest

from biflag.analysis import noise, noise_levels, synchrony
from biflag.analysis.noise_levels import CRITERIA, Level, bracket
from biflag.data import results
from biflag.storage import read_json, write_json

SLIPS = next(c for c in CRITERIA if c.name == "slips begin")
HALVES = next(c for c in CRITERIA if c.name == "speed halves")


def _level(kT: float, slip_rate=(0.0, 0.0), fitness=(1.0, 0.01)) -> Level:
    zero = (0.0, 0.0)
    return Level(kT=kT, realizations=64, fitness=fitness, locking=(1.0, 0.0), slip_rate=slip_rate,
                 net_slip_rate=zero, flip_rate=zero, loop_slip_rate=zero, D=zero)


QUIET = _level(0.0, fitness=(1.0, 0.0))


def test_a_bracket_is_the_last_level_significantly_without_and_the_first_significantly_with():
    levels = [_level(0.001), _level(0.002, (2e-4, 1e-4)), _level(0.004, (5e-3, 1e-3)), _level(0.008, (2e-2, 2e-3))]
    b = bracket(SLIPS, QUIET, levels)
    assert (b.below, b.above, b.resolved, b.undecided) == (0.002, 0.004, True, ())


def test_a_level_where_neither_holds_at_2_se_leaves_the_bracket_unresolved_and_names_it():
    levels = [_level(0.001), _level(0.002, (1e-3, 1e-3)), _level(0.004, (5e-3, 1e-3))]
    b = bracket(SLIPS, QUIET, levels)
    assert (b.below, b.above, b.resolved, b.undecided) == (0.001, 0.004, False, (0.002,))


def test_absent_at_every_level_is_resolved_as_nowhere_in_range_but_undecided_at_the_top_is_not():
    assert bracket(SLIPS, QUIET, [_level(0.001), _level(0.002)]) == noise_levels.Bracket(
        "slips begin", 0.002, None, True, ())
    b = bracket(SLIPS, QUIET, [_level(0.001), _level(0.002, (1.5e-3, 1e-3))])
    assert (b.above, b.resolved, b.undecided) == (None, False, (0.002,))


def test_the_speed_line_is_half_the_noise_free_fitness_and_showing_from_the_first_level_brackets_from_zero():
    levels = [_level(0.001, fitness=(0.3, 0.05)), _level(0.002, fitness=(0.2, 0.05))]
    assert bracket(HALVES, QUIET, levels) == noise_levels.Bracket("speed halves", 0.0, 0.001, True, ())
    assert bracket(HALVES, _level(0.0, fitness=(0.5, 0.0)), levels).above is None  # line 0.25: 0.3, 0.2 undecided


@pytest.fixture(scope="module")
def small_study(tmp_path_factory):
    """R_b = 5 S at two levels, 4 records of 20 000 steps each, at most 8 where a bracket is undecided."""
    if not results.available():
        pytest.skip("no runs shipped")
    folder = tmp_path_factory.mktemp("levels")
    args = dict(rbs=[5.0], modes=["S"], folder=folder, kTs=(0.01, 0.3), realizations=4, most=8, steps=20_000,
                workers=1, check_realizations=2, check_steps=20_000)
    noise_levels.run(**args)
    return folder, args


def test_the_time_step_check_runs_at_the_brackets_ends_and_the_top_and_reads_back_checked(small_study):
    folder, args = small_study
    found = noise_levels.levels(5.0, "S", folder, args["kTs"], args["steps"])
    checked = noise_levels.time_steps(5.0, "S", folder, args["kTs"], args["steps"], args["check_steps"])
    assert [c.kT for c in checked] == noise_levels.checked_levels(found) and checked[-1].kT == 0.3
    assert all([v.realizations for v in c.refinements] == [2, 2, 2] for c in checked)
    assert all([v.realizations for v in c.quiet] == [1, 1, 1] and c.quiet[0].kT == 0 for c in checked)
    assert set(checked[0].agrees) == set(noise_levels.AGREEING)


def test_a_small_study_is_written_with_its_manifest_and_read_back(small_study, tmp_path):
    folder, args = small_study
    found = noise_levels.levels(5.0, "S", folder, args["kTs"], args["steps"])
    assert [v.kT for v in found] == [0.0, 0.01, 0.3]
    assert found[0].realizations == 1 and all(v.realizations in (4, 8) for v in found[1:])
    assert found[0].fitness[0] > 0 and found[0].slip_rate == (0.0, 0.0) and found[0].flip_rate == (0.0, 0.0)
    tampered = shutil.copytree(folder, tmp_path / "tampered")  # the module's study stays as written
    (tampered / "rb5_S" / "kT0.01.json").write_text((tampered / "rb5_S" / "kT0.01.json").read_text() + " ")
    with pytest.raises(results.TamperedData):
        noise_levels.levels(5.0, "S", tampered, args["kTs"], args["steps"])


def test_a_rerun_computes_nothing_and_a_lost_file_is_remade_to_the_same_bytes(small_study, tmp_path):
    folder, args = small_study
    copy = tmp_path / "copy"
    noise_levels.run(**{**args, "folder": copy})
    before = {p.relative_to(copy): p.read_bytes() for p in copy.rglob("*.json")}
    (copy / "rb5_S" / "kT0.3.json").unlink()
    noise_levels.run(**{**args, "folder": copy})
    assert {p.relative_to(copy): p.read_bytes() for p in copy.rglob("*.json")} == before


def test_checked_levels_are_the_noisy_ends_of_every_bracket_and_the_top():
    levels = [QUIET, _level(0.001), _level(0.002, (2e-4, 1e-4)), _level(0.004, (5e-3, 1e-3)), _level(0.008)]
    ends = {kT for c in CRITERIA for kT in (bracket(c, QUIET, levels[1:]).below, bracket(c, QUIET, levels[1:]).above)}
    assert noise_levels.checked_levels(levels) == sorted({kT for kT in ends if kT} | {0.008}) == [0.002, 0.004, 0.008]


def test_a_pair_is_read_whole_from_the_study(small_study):
    folder, args = small_study
    p = noise_levels.pair(5.0, "S", folder, args["kTs"], args["steps"], args["check_steps"])
    assert p.run == results.best_run(5.0, "S").folder.name and 30 < p.stroke < 80  # a stroke at R_b 5: ~50
    assert [v.kT for v in p.levels] == [0.0, *args["kTs"]] and [b.name for b in p.brackets] == [
        c.name for c in CRITERIA]
    assert [t.kT for t in p.time_steps] == noise_levels.checked_levels(p.levels)


def test_the_slips_own_diffusion_is_that_of_a_random_walk_of_whole_turns():
    """Phase differences that move only by slips (whole turns, either way, at random, at r per stroke) give the
    estimator's D = 2 pi^2 r / T; 64 records of 2000 strokes, each D_r from ~2000 x r = 40 slips: the mean's
    relative error is about sqrt(2 / 40) / 8 = 2.8 %, and the check allows 4 of its standard errors."""
    rng = np.random.default_rng(35)
    period, dt, rate = 50, 0.1, 0.02  # samples per stroke, time per sample, slips per stroke
    steps = 2000 * period
    jumps = rng.random((64, steps)) < rate / period
    differences = np.cumsum(np.where(jumps, rng.choice([-2 * np.pi, 2 * np.pi], (64, steps)), 0.0), axis=1)
    D, se = synchrony.diffusion(differences, dt, period)
    p = noise_levels.Pair(5.0, "S", "synthetic", period * dt, (QUIET,), (), ())
    expected, _ = p.slip_diffusion(_level(0.01, slip_rate=(rate, 0.0)))
    assert abs(D - expected) < 4 * se and se < 0.05 * expected


def test_the_loop_phase_disagrees_where_its_slips_differ_beyond_two_standard_errors():
    zero = (0.0, 0.0)
    def level(kT, loop):
        return Level(kT=kT, realizations=64, fitness=(1.0, 0.01), locking=(1.0, 0.0), slip_rate=(0.01, 0.001),
                     net_slip_rate=zero, flip_rate=zero, loop_slip_rate=loop, D=zero)
    p = noise_levels.Pair(5.0, "S", "synthetic", 50.0, (QUIET, level(0.01, (0.012, 0.001)),
                                                      level(0.02, (0.0135, 0.001))), (), ())
    assert p.disagreements == (0.02,) and [v.kT for v in p.slipping] == [0.01, 0.02]


def test_a_finer_step_agrees_within_two_combined_standard_errors_and_not_beyond():
    base = _level(0.01, fitness=(1.0, 0.01))
    near = _level(0.01, fitness=(1.0 + 1.9 * np.hypot(0.01, 0.01), 0.01))
    far = _level(0.01, fitness=(1.0 + 2.1 * np.hypot(0.01, 0.01), 0.01))
    quiet = (_level(0.0, fitness=(2.0, 0.0)),) * 3
    assert noise_levels.TimeStep(0.01, (base, near, near), quiet).agrees["fitness"]
    agrees = noise_levels.TimeStep(0.01, (base, near, far), quiet).agrees
    assert not agrees["fitness"] and agrees["locking"] and agrees["slip_rate"]


def test_the_fitness_is_compared_as_the_noises_change_of_it():
    """A finer step that moves the noise-free fitness as much as the noisy one agrees; one that moves only the
    noisy fitness by the same amount does not."""
    shift = 3 * np.hypot(0.01, 0.01)
    base, moved = _level(0.01, fitness=(1.0, 0.01)), _level(0.01, fitness=(1.0 + shift, 0.01))
    quiet, quiet_moved = _level(0.0, fitness=(2.0, 0.0)), _level(0.0, fitness=(2.0 + shift, 0.0))
    assert noise_levels.TimeStep(0.01, (base, moved), (quiet, quiet_moved)).agrees["fitness"]
    assert not noise_levels.TimeStep(0.01, (base, moved), (quiet, quiet)).agrees["fitness"]


def test_a_refined_record_spans_the_same_time_in_realizations_of_its_own():
    """At dt / 2 and dt / 4 over the same time the stroke count is the same (within one at the ends), and without
    noise the fitness converges: each halving of dt changes it less than the one before, the first by under 2 %
    (measured at R_b 5 S: -1.0 %, then -0.7 %; the sign policy's switching makes the Euler error first order with
    an irregular constant); with noise every refinement, and the check at dt itself, meets other kicks than the
    study's record."""
    quiet = [noise_levels.record(5.0, "S", 0.0, -1, 0, 20_000, results.DATA, n) for n in (1, 2, 4)]
    assert all(abs(q["strokes"] - quiet[0]["strokes"]) <= 1 for q in quiet) and quiet[0]["strokes"] > 20
    first, second = (quiet[0]["fitness"] - quiet[1]["fitness"]), (quiet[1]["fitness"] - quiet[2]["fitness"])
    assert abs(second) < abs(first) < 0.02 * quiet[0]["fitness"]
    noisy = [noise_levels.record(5.0, "S", 0.05, 0, 0, 20_000, results.DATA, n) for n in (None, 1, 2)]
    assert len({r["fitness"] for r in noisy}) == 3


def test_the_study_record_at_dt_is_the_one_the_study_wrote():
    """A record (refinement None) recomputes a shipped (or pending) sample bit for bit."""
    shipped = next((p for p in (noise_levels.FOLDER, results.DATA.parent / "pending" / "noise_levels")
                    if (p / "rb4_S").is_dir()), None)
    if shipped is None:
        pytest.skip("no records shipped")
    kT = noise.KT_LEVELS[4]
    saved = read_json(shipped / "rb4_S" / f"kT{kT:.3g}.json")
    again = noise_levels.record(4.0, "S", kT, 4, 0, saved["steps"], results.DATA)
    written = {k: v[0] for k, v in saved["samples"].items()}
    # bit for bit, but D: a least-squares fit (LAPACK), whose last bits differ between machines' numpy builds
    assert {k: v for k, v in again.items() if k != "D"} == {k: v for k, v in written.items() if k != "D"}
    assert again["D"] == pytest.approx(written["D"], rel=1e-12)


@pytest.mark.parametrize("rb, mode", [(8.0, "S"), (6.0, "N"), (4.0, "S")])
def test_the_period_is_the_noise_free_strokes_and_the_arms_beat_once_in_it(rb, mode):
    """The study's period is the metrics' stroke period (to a step), and over it each arm's phase turns once: the
    noise-free record counts as many strokes as the metrics' period ends. (A period taken from the arms' phases with a
    guess of 200 steps came out half the stroke's at R_b 6 to 8, and the arms' second harmonic was counted.)"""
    from biflag.model import metrics
    from biflag.model.kernel import simulate
    from biflag.model.params import TRANSIENT

    _, policy, params, start, period = noise_levels._swimmer(rb, mode, results.DATA)
    quiet = simulate(policy, params, 40_000, start)
    ends = metrics.stroke_crossings(quiet, TRANSIENT)
    assert abs(period - (ends[-1] - ends[0]) / (len(ends) - 1) / params.dt) <= 0.5
    s = synchrony.synchrony(quiet, period, TRANSIENT)
    assert s.frequency * period * params.dt == pytest.approx(1.0, abs=0.01) and s.slips == 0


def test_a_level_file_of_another_stroke_period_is_refused_naming_it(small_study, tmp_path):
    folder, args = small_study
    stale = shutil.copytree(folder, tmp_path / "stale")
    path = stale / "rb5_S" / "kT0.01.json"
    saved = read_json(path)
    write_json(path, {**saved, "period_steps": saved["period_steps"] // 2})
    with pytest.raises(ValueError, match=r"kT0\.01\.json: written for a stroke period of \d+ steps, not the \d+"):
        noise_levels.run(**{**args, "folder": stale})


def test_records_of_other_lengths_are_refused_naming_the_file(small_study):
    folder, args = small_study
    with pytest.raises(ValueError, match=r"kT0\.json: written for other records \(steps 20000\)"):
        noise_levels.levels(5.0, "S", folder, args["kTs"], 30_000, check=False)


def test_each_level_swims_in_realizations_of_its_own():
    a = noise_levels.record(5.0, "S", 0.05, 0, 0, 20_000, results.DATA)
    b = noise_levels.record(5.0, "S", 0.05, 1, 0, 20_000, results.DATA)
    assert a["fitness"] != b["fitness"] and np.isfinite([a["fitness"], b["fitness"]]).all()


def test_a_finished_study_is_shipped_whole_with_its_manifest(small_study, tmp_path):
    work, args = small_study
    shipped = tmp_path / "data" / "noise_levels"
    noise_levels.ship(work, shipped)
    assert sorted(p.relative_to(shipped) for p in shipped.rglob("*.json")) == sorted(
        p.relative_to(work) for p in work.rglob("*.json"))
    assert [v.realizations for v in noise_levels.levels(5.0, "S", shipped, args["kTs"], args["steps"])]
    assert not list(tmp_path.glob("data/.*"))  # no staging left behind
