"""The studies' answers in words: REPRODUCTION.md's opening sentences and the studies' Markdown tables.

The words are made here only: `REPRODUCTION.md` (`biflag.figures.reproduction`) and the notebooks (08, 09) both
render the typed rows that `noise.study` and `other_rewards.study` return (and `analysis.cache` keeps), in the
formatting of `analysis.text`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from biflag.analysis import report
from biflag.analysis.noise import NoiseStudy, NoiseTraining, Robustness
from biflag.analysis.noise import Verdict as Noise
from biflag.analysis.noise import verdict as gain_verdict
from biflag.analysis.other_rewards import RewardsStudy
from biflag.analysis.other_rewards import Verdict as Rewards
from biflag.analysis.report import Claims
from biflag.analysis.report import Verdict as ClaimsVerdict
from biflag.analysis.text import level, percent, pm, ratio, scientific, signed, span, table, temperature, temperatures
from biflag.model.params import ROOM_KT

#: A question whose notebook has not cached its answers.
NOT_COMPUTED = "Not yet computed (notebook {}, `make paper`)."
#: Noise training with no noise-trained runs shipped in data/noise.
NOT_TRAINED = "No noise-trained runs in `data/noise/` (`make sweep-noise` trains them)."


def claims_answer(claims: Claims, link: str = "#the-papers-statements-next-to-ours") -> str:
    """The paper's claims in one sentence."""
    if claims.verdict is ClaimsVerdict.NO_DATA:
        return "No trained runs in `data/`: no claim of the paper checked."
    differ = "" if not claims.differ else f"; not: {', '.join(claims.differ)}"
    return f"{claims.agree} of the paper's {claims.total} checkable claims agree with ours ([table]({link})){differ}."


def robustness_answer(study: NoiseStudy | None) -> list[str]:
    """Robustness and synchrony in three sentences: the fitness kept at 300 K, where slips begin, and where
    synchrony is lost against where the speed halves."""
    if study is None or not study.robustness:
        return [NOT_COMPUTED.format("08")]
    rows = study.robustness
    room = [r for r in rows if r.at(ROOM_KT) is not None]
    kept = [r.fitness[r.at(ROOM_KT)] for r in room]
    se = max(r.fitness_se[r.at(ROOM_KT)] for r in room) if room else math.nan
    first = (f"At {temperature(ROOM_KT)} the noise-free strokes keep {span([100 * k for k in kept], '.1f')} %"
             f" of their fitness (s.e. ≤ {100 * se:.1f} %)." if room else "")
    slips = [r.slips_begin for r in rows if r.slips_begin is not None]
    second = (f"Phase slips begin at {temperatures(min(slips), max(slips))}." if slips
              else "No phase slips in the range studied.")
    halves = [r.speed_halved for r in rows if r.speed_halved is not None]
    lost = [r.sync_lost for r in rows if r.sync_lost is not None]
    before = sum(r.verdict is Noise.BEFORE for r in rows)
    halving = f"the speed halves at {temperatures(min(halves), max(halves))}" if halves else ""
    if not lost:
        third = "Synchrony holds in the range studied" + (f", while {halving}." if halves else
                                                         ", and the speed never halves there.")
    else:
        third = f"Synchrony is lost at {temperatures(min(lost), max(lost))}" + (
            f", before {halving}, in {before} of {len(rows)} (R_b, mode)." if halves else
            ", and the speed never halves there.")
    return [s for s in (first, second, third) if s]


def training_answer(study: NoiseStudy | None) -> str:
    """Does training under noise change the optimal policy? One sentence."""
    if study is None:
        return NOT_COMPUTED.format("08")
    rows = study.training
    if not rows:
        return NOT_TRAINED
    faster = [r for r in rows if r.verdict is Noise.FASTER]
    tested = [r for r in rows if r.verdict is not Noise.UNTESTED]
    if not tested:
        return f"Untested: no standard error at any of {len(rows)} (R_b, mode, kT) (a single seed each)."
    if not faster:
        slower = sum(r.verdict is Noise.SLOWER for r in rows)
        gains = [100 * r.seeds_gain / r.quiet for r in tested if r.quiet > 0]
        return (f"No: at none of {len(tested)} (R_b, mode, kT) is a typical noise-trained run faster than its twin"
                + (f"; at {slower} it is slower" if slower else "")
                + (f" (typical gain {span(gains, '+.1f')} % of the best twin's fitness)." if gains else "."))
    ratios = [r.ratio for r in faster if not math.isnan(r.ratio)]
    sigmas = [r.seeds_gain / r.seeds_gain_se for r in faster if r.seeds_gain_se > 0]  # s.e. 0: no spread to count
    by = f", by {min(sigmas):.1f} s.e. or more" if sigmas else ""
    return (f"Yes at {len(faster)} of {len(tested)} (R_b, mode, kT), from {temperature(min(r.kT for r in faster))}:"
            f" a typical noise-trained run beats its twin{by}."
            + (f" There the best is {span(ratios, '.2f')} times the best twin's." if ratios else ""))


def efficiency_answer(study: RewardsStudy | None) -> str:
    """How efficient can a stroke be? One sentence."""
    if study is None:
        return NOT_COMPUTED.format("09")
    rows = study.efficiency
    if not rows:
        return "Not yet trained (`make sweep-rewards`)."
    best = max(rows, key=lambda r: r.efficiency)
    tested = [r for r in rows if r.verdict is not Rewards.UNTESTED]
    above = [r for r in tested if r.verdict is Rewards.ABOVE]
    versus = (f", above the analytic optimum at {len(above)} of {len(tested)} R_b" if tested else "")
    return (f"The most efficient stroke reaches {100 * best.efficiency:.2f} % (R_b = {best.rb:g}, {best.mode},"
            f" {best.speed / best.speed_trained_speed:.2f} of the speed-trained speed){versus};"
            f" the paper ~{report.CLAIMS['efficiency'].value:g} %, Tam & Hosoi {report.TAM_HOSOI_EFFICIENCY:g} %.")


def puller_answer(study: RewardsStudy | None) -> str:
    """Can the model swim forward as a puller, at what speed? One sentence."""
    if study is None:
        return NOT_COMPUTED.format("09")
    rows = study.pullers
    if not rows:
        return "Not yet trained (`make sweep-rewards`)."
    found = [r for r in rows if r.verdict is Rewards.PULLER]
    if not found:
        return f"No trained stroke swims forward as a puller (R_b = {', '.join(f'{r.rb:g}' for r in rows)})."
    return "The learned strokes push, but a puller swims forward too: " + "; ".join(
        f"at R_b = {r.rb:g}, p̄ = {r.fastest_dipole_mean:+.2f} at {r.fastest_speed / r.pusher_speed:.2f}"
        " of the pusher's speed" for r in found) + "."


def answers_markdown(claims: Claims, noise_study: NoiseStudy | None, rewards: RewardsStudy | None) -> str:
    """REPRODUCTION.md's opening: one bullet per question, one or two sentences each."""
    return "\n".join([
        f"- **The paper's claims.** {claims_answer(claims)}",
        f"- **Thermal noise: robustness and synchrony.** {' '.join(robustness_answer(noise_study))}"
        " ([section](#beyond-the-paper-thermal-noise))",
        f"- **Does training under noise change the optimal policy?** {training_answer(noise_study)}",
        f"- **Efficiency-optimal strokes.** {efficiency_answer(rewards)} ([section](#other-rewards-efficiency))",
        f"- **Pusher or puller?** {puller_answer(rewards)} ([section](#other-rewards-pusher-or-puller))",
        "",
    ])


def _phase_lines(study: NoiseStudy) -> list[str]:
    """The synchrony study: where slips begin, then a table of the lowest locking and one of the diffusion."""
    rows = study.robustness
    slips = [r.slips_begin for r in rows if r.slips_begin is not None]
    out = [f"Phase slips begin at {temperatures(min(slips), max(slips))}, by R_b and mode." if slips else
           "No phase slips in the range studied.", "",
           "The lowest phase locking while a stroke is left, and whether synchrony is lost before the speed halves:",
           ""]
    locking = []
    for r in rows:
        measured = [i for i, k in enumerate(r.levels) if k and (r.stroke_gone is None or k < r.stroke_gone)]
        i = min(measured, key=lambda i: r.locking[i]) if measured else None
        locking.append([f"{r.rb:g}", r.mode, "-" if i is None else f"{r.locking[i]:.3f}",
                        "-" if i is None else temperature(r.levels[i]), r.verdict.value])
    out += [table(["R_b", "mode", "lowest locking", "at", "synchrony lost, against the speed halving"], locking), ""]
    if study.diffusion:
        d0 = study.diffusion[0]
        out += [f"The phase difference's diffusion coefficient D (rad² per unit time; Var(phi2 - phi3) = 2 D t),"
                f" from {d0.realizations} realizations of {d0.steps} steps:", "",
                table(["R_b", "mode", "level", "D", "verdict"],
                      [[f"{d.rb:g}", d.mode, temperature(d.kT), f"{scientific(d.D)} ± {scientific(d.D_se, 1)}",
                        d.verdict.value] for d in study.diffusion]), ""]
    return out


def noise_markdown(study: NoiseStudy | None, stop_rule: tuple[list[dict], list[dict]] | None = None) -> str:
    """The noise study's tables and findings (no figures); `stop_rule`: `noise.stop_rule_tables()` for the table
    of the old contact model beside the new."""
    if study is None or not study.robustness:
        return NOT_COMPUTED.format("08") + "\n"
    rows = study.robustness
    lines = [f"Each best noise-free policy under thermal noise, {rows[0].realizations} realizations per level."
             " Overlapping beads move with the generalized Rotne–Prager–Yamakawa mobility; nothing stops.", "",
             "The levels at which each change first shows:", ""]
    lines += [table(["R_b", "mode", "fitness at 300 K", "slips begin", "synchrony lost", "speed halves",
                     "stroke gone", "deepest overlap (R_f) at 300 K / at the top"],
                    [[f"{r.rb:g}", r.mode, pm(r.fitness[r.at(ROOM_KT)], r.fitness_se[r.at(ROOM_KT)], ".3f")
                      if r.at(ROOM_KT) is not None else "-",
                      *map(level, (r.slips_begin, r.sync_lost, r.speed_halved, r.stroke_gone)),
                      (f"{r.deepest_overlap[r.at(ROOM_KT)]:.2f}" if r.at(ROOM_KT) is not None else "-")
                      + f" / {r.deepest_overlap[-1]:.2f}"] for r in rows]), ""]
    lines += _phase_lines(study)
    if stop_rule is not None:
        lines += _contact_model(rows, *stop_rule, study.training)
    if study.time_steps:
        lines += ["The time step: the mean fitness with dt, dt/2 and dt/4 over the same window (independent"
                  " realizations):", "",
                  table(["R_b", "mode", "level",
                         *(f"dt/{n}" if n > 1 else "dt" for n in study.time_steps[0].refinements), "verdict"],
                        [[f"{t.rb:g}", t.mode, temperature(t.kT), *map(pm, t.fitness, t.fitness_se), t.verdict.value]
                         for t in study.time_steps]), ""]
    lines += ["Trained under noise:", "", training_markdown(study.training)]
    return "\n".join(lines)


def _contact_model(rows: Sequence[Robustness], old_robust: list[dict], old_trained: list[dict],
                   now: Sequence[NoiseTraining] = ()) -> list[str]:
    """The stop rule (biflag 0.5: a swimmer stopped where its beads touched) beside the generalized mobility:
    robustness per (R_b, mode), and training under noise at each (R_b, mode, kT) the stop rule trained at, with the
    `now` row of the same (R_b, mode, kT) beside it (kT to the 3 digits of the levels: `_level_key`)."""
    out = []
    for r in rows:
        old = sorted((o for o in old_robust if (float(o["rb"]), o["mode"]) == (r.rb, r.mode)),
                     key=lambda o: float(o["kT"]))
        if not old:
            continue
        touch = next((float(o["kT"]) for o in old if int(o["collisions"])), None)
        stop = next((float(o["kT"]) for o in old if int(o["collisions"]) == int(o["realizations"])), None)
        i = r.at(stop) if stop is not None else None
        out.append([f"{r.rb:g}", r.mode, level(touch), level(stop), f"{r.fitness[i]:.2f}" if i is not None else "-",
                    level(r.stroke_gone)])
    trained_now = {(t.rb, t.mode, _level_key(t.kT)): t for t in now}
    gains = []
    for o in old_trained:
        rb, kT, best, twin = (float(o[k]) for k in ("rb", "kT", "trained", "quiet"))
        t = trained_now.get((rb, o["mode"], _level_key(kT)))
        gains.append([f"{rb:g}", o["mode"], temperature(kT), ratio(best / twin if twin > 0 else math.nan),
                      gain_verdict(float(o["seeds_gain"]), float(o["seeds_gain_se"])).value,
                      *(("not trained", "not trained") if t is None else (ratio(t.ratio), t.verdict.value))])
    return ["What the contact model changes. Under the stop rule (biflag 0.5) a swimmer stopped where two beads"
            " touched; now they overlap and are pushed apart:", "",
            table(["R_b", "mode", "stop rule: beads first touch", "stop rule: every realization stops",
                   "now: fitness / noise-free there", "now: stroke gone"], out), "",
            "Training under noise at each level the stop rule trained at, then and now: the best noise-trained run"
            " over the best twin, and the typical run's verdict (`noise.verdict` of its seed-paired gain):", "",
            table(["R_b", "mode", "level", "stop rule: best / twin", "stop rule: typical", "now: best / twin",
                   "now: typical"], gains), ""]


def _level_key(kT: float) -> str:
    """A noise level to the 3 significant digits the levels are given in (`noise.KT_LEVELS`, the Makefile's)."""
    return f"{kT:.3g}"


def training_markdown(rows: Sequence[NoiseTraining]) -> str:
    """The noise-training comparison: one row per (R_b, mode, kT) with its verdicts, and the fitted policies."""
    if not rows:
        return NOT_TRAINED + "\n"
    lines = ["Each noise-trained best against the best of its noise-free twins (the paper's runs of the same"
             " seeds), both picked alike in held-out realizations, then compared in the same realizations"
             " (paired).", "",
             "- *runs*: seeds trained; *ended early*: runs that neat-python stopped before their last generation"
             " ([Decisions](docs/model.md#decisions)), with the best of the generations they ran.",
             "- *its gain*: the best's paired gain; *typical gain*: the mean over seeds of noise-trained less twin.",
             "- *seeds faster / slower*: seeds whose noise-trained run beats (or trails) its twin by > 2 s.e.",
             "- *verdict*: the typical gain against 2 s.e.", ""]
    lines += [table(["R_b", "mode", "level", "runs", "best trained (seed)", "best twin (seed)", "best / twin",
                     "its gain", "typical gain", "seeds faster / slower", "beads overlapped", "verdict"],
                    [[f"{r.rb:g}", r.mode, temperature(r.kT),
                      f"{r.runs} ({r.ended_early} ended early)" if r.ended_early else str(r.runs),
                      f"{pm(r.trained, r.trained_se)} ({r.seed})", f"{pm(r.quiet, r.quiet_se)} ({r.quiet_seed})",
                      ratio(r.ratio), pm(r.gain, r.gain_se, "+.5f"),
                      "-" if math.isnan(r.seeds_gain_se) else pm(r.seeds_gain, r.seeds_gain_se, "+.5f"),
                      f"{r.seeds_faster} / {r.seeds_slower}",
                      f"{r.trained_overlapped} / {r.quiet_overlapped} of {r.realizations}", r.verdict.value]
                     for r in rows]), ""]
    lines += ["The paper's analytic policy fitted to each best along its noise-free stroke, the twin's in brackets."
              " l23 at l12 = l_b: where the stroke meets the f12 boundary (l_a, its intercept at l12 = 0, trades"
              " off against c_a). Agreement: the fraction of the stroke on which the fit has the network's sign.", ""]
    lines += [table(["R_b", "mode", "level", "l_a", "l_b", "c_a", "l23 at l12 = l_b", "agreement f12 / f13 / f23"],
                    [[f"{r.rb:g}", r.mode, temperature(r.kT),
                      *(f"{r.fit[i]:+.2f} ({r.quiet_fit[i]:+.2f})" for i in range(4)),
                      " / ".join(f"{r.fit[i]:.2f} ({r.quiet_fit[i]:.2f})" for i in range(4, 7))] for r in rows])]
    return "\n".join(lines)


def rewards_markdown(study: RewardsStudy | None) -> str:
    """The rewards study's tables (no figures)."""
    if study is None:
        return NOT_COMPUTED.format("09") + "\n"
    lines = []
    if study.efficiency_windows:
        lines += ["What the first efficiency runs' fitness measured (`efficiency`: plain means of speed and power over"
                  " the training window), mean over each body size's runs:", "",
                  table(["R_b", "runs", "window", "tapered window", "strokes'", "verdict"],
                        [[f"{w.rb:g}", str(w.runs), *map(percent, (w.window, w.tapered, w.strokes)), w.verdict.value]
                         for w in study.efficiency_windows]), ""]
    if study.efficiency:
        lines += ["Best network trained for the strokes' efficiency (`stroke-efficiency`) against the paper's"
                  " speed-trained one, stroke metrics after the transient. Beside them the analytic policy optimised"
                  f" for the same reward. The paper: {report.CLAIMS['efficiency'].paper}; Tam & Hosoi: up to"
                  f" {report.TAM_HOSOI_EFFICIENCY:g} %.", "",
                  table(["R_b", "mode", "runs", "efficiency", "speed-trained efficiency", "analytic optimum",
                         "speed / speed-trained", "frequency / speed-trained", "P/P0", "p_bar", "verdict"],
                        [[f"{r.rb:g}", r.mode, str(r.runs), *map(percent, (
                            r.efficiency, r.speed_trained_efficiency, r.analytic_efficiency)),
                          f"{r.speed / r.speed_trained_speed:.2f}", f"{r.frequency / r.speed_trained_frequency:.2f}",
                          f"{r.power_ratio:.3f}", f"{r.dipole_mean:+.2f}", r.verdict.value] for r in study.efficiency]),
                  "", "*verdict*: the network's efficiency against the analytic optimum's.", ""]
    if study.dipole_windows:
        lines += ["What a bound X on the window's plain mean dipole constrained in the first runs (`speed-dipole`),"
                  " mean over each bound's runs:", "",
                  table(["R_b", "X", "runs", "window mean", "tapered window mean", "strokes' p_bar",
                         "strokes above X", "verdict"],
                        [[f"{w.rb:g}", f"{w.dipole_max:g}", str(w.runs), f"{w.window:+.2f}", f"{w.tapered:+.2f}",
                          signed(w.strokes, "+.2f"), f"{w.above} of {w.with_stroke}", w.verdict.value]
                         for w in study.dipole_windows]), ""]
    if study.bounds:
        lines += ["Strokes trained for speed under a bound X on the strokes' mean force dipole"
                  " (`speed-stroke-dipole`, best run per bound), and the analytic family's optimum under the same"
                  " bound:", "",
                  table(["R_b", "X", "p_bar", "speed", "analytic p_bar", "analytic speed", "verdict"],
                        [[f"{b.rb:g}", f"{b.dipole_max:g}", signed(b.dipole_mean, "+.2f"), signed(b.speed, ".5f"),
                          signed(b.analytic_dipole_mean, "+.2f"), signed(b.analytic_speed, ".5f"), b.verdict.value]
                         for b in study.bounds]), ""]
        lines += ["Against the speed-trained pusher:", "",
                  table(["R_b", "pusher p_bar", "pusher speed", "fastest puller: X", "p_bar", "speed / pusher's",
                         "tightest X", "its p_bar", "its speed / pusher's", "verdict"],
                        [[f"{p.rb:g}", f"{p.pusher_dipole_mean:+.2f}", f"{p.pusher_speed:.5f}",
                          "-" if p.fastest_bound is None else f"{p.fastest_bound:g}",
                          signed(p.fastest_dipole_mean, "+.2f"),
                          "-" if p.fastest_speed is None else f"{p.fastest_speed / p.pusher_speed:.2f}",
                          f"{p.tightest_bound:g}", signed(p.tightest_dipole_mean, "+.2f"),
                          "-" if not (p.tightest_speed or 0) > 0 else f"{p.tightest_speed / p.pusher_speed:.2f}",
                          p.verdict.value] for p in study.pullers]), ""]
    return "\n".join(lines) if lines else "No runs trained for other rewards are shipped yet (`make sweep-rewards`).\n"
