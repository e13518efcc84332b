"""`python -m biflag.reproduction`: write REPRODUCTION.md from data/ (never typed by hand).

For every (R_b, scheme) in data/ the best run's stroke in simulation and physical
units, the analytic policy fitted to it and the analytic policy optimised directly,
the equivalent circular stroke; then the paper's claims side by side with ours, the
convergence of S against N, and what the sweep cost on this machine.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from biflag import results, runfiles
from biflag.analysis import circular, gaits, noise, policy_maps, report
from biflag.metrics import stroke_metrics
from biflag.params import Params, Units
from biflag.runfiles import RunSpec
from biflag.storage import read_csv, read_json, write_atomic

TARGET = results.DATA.parent / "REPRODUCTION.md"
#: Where `make paper`'s notebooks write the figures (ignored), and where their PNGs are published (committed).
FIGURES = results.DATA.parent / "figures"
PUBLISHED = results.DATA.parent / "docs" / "figures"

#: The paper's figures in its order: our file name, the paper's label, its caption (abridged), and the
#: words of the claims (`report.paper_comparison`) that the figure shows.
CAPTIONS = [
    ("fig1_model", "Fig. 1", "Sketch of the 3-bead biflagellate microswimmer model: the cell body is a large bead of"
     " radius R_b, the two flagella two smaller beads of radius R_f, moved by pairwise arm forces f_ij between arms"
     " of length l_ij, which ensure force- and torque-free conditions.", []),
    ("figB_training", "Fig. B (a-d)", "20 independent neuroevolution runs each: the best fitness of a population of"
     " 100 ANNs against the generation. Dashed: the overall best fitness of the 20 S runs after 2000 generations.",
     ["converges"]),
    ("figB_network", "Fig. B (e)", "Example of a neural network, the fittest solution for R_b = 6 R_f. Blue arrows:"
     " negative weights, green: positive; the thickness shows the absolute weight.", []),
    ("fig2_performance", "Fig. 2", "(a) Stroke frequency, (b) stroke-averaged swimming speed, (c) stroke-averaged"
     " power consumption, and (d) hydrodynamic swimming efficiency for N and S swimmers against R_b.",
     ["stroke frequency", "swimming speed", "efficiency", "peaks", "circular"]),
    ("figA_trajectories", "Fig. A", "(a) Trajectory of the body for R_b = 5 R_f for an N swimmer. (b) The"
     " corresponding trajectories of the two flagella beads.", ["quasi-symmetrically"]),
    ("fig3_arm_lengths", "Fig. 3", "Periodic arm motion of the N and S swimmers for R_b = 5 R_f: (a) l_ij(t) (N),"
     " (b, c) the arm-length phase space, with the projections to the 2D subspaces.", ["quasi-symmetrically"]),
    ("fig4_active_forces", "Fig. 4", "(a) The periodic arm forces f12(t) and f23(t) over f_max for N and S at"
     " R_b = 6 R_f. (b) Their motion in force phase space.", []),
    ("fig5_flows", "Fig. 5", "(a) Six snapshots at t_i = iT/6 of the stroke with the total bead forces and the flow's"
     " stream lines. (b) Stroke-averaged flow. (c) Force dipole over a stroke; the crosses mark the snapshots.",
     ["dipole"]),
    ("fig_policy", "Fig. policy", "Quasi-optimum policies f_ij(l_ij) from RL for N and S swimmers and two body sizes;"
     " red: extension, blue: contraction; dashed: the arm lengths' orbit in (l12, l23) (N swimmers).", []),
    ("figcmp_circular", "Fig. cmp", "(a) Flagella paths from RL (orange) against circular paths (black) with the same"
     " enclosed area, minimum body distance and mean flagellum distance, R_b = 6 R_f. (b) Forward distance in the"
     " power stroke d_power and backward distance in the recovery stroke d_recov. (c) Both against R_b.",
     ["circular"]),
]


#: The figures of the studies beyond the paper (notebooks 08, 09), published like the paper's.
STUDY_FIGURES = [
    ("fig_noise_speed", "Thermal noise: the noise-free policies under noise", "Under thermal noise, over the"
     " noise-free values, mean and standard error over the realizations: the training fitness, the stroke-averaged"
     " speed and the stroke frequency; below, the fraction of steps that began with two beads overlapping (open"
     " markers: overlapping in every realization)."),
    ("fig_noise_synchrony", "Thermal noise: synchrony", "Phase locking |<exp(i dphi)>| of the two flagella and"
     " their phase slips per stroke against kT, and the distribution of the"
     " phase difference."),
    ("fig_noise_training", "Thermal noise: trained under noise", "Against the kT of training and evaluation, in"
     " the same realizations: the fitness under noise of the best run trained at that kT and of the best of its"
     " noise-free twins (error bars: standard errors over realizations, unpaired: the paired gains below are free of"
     " the realizations' common scatter); the"
     " gain of the one best over the other and the typical, seed-paired gain; the paper's analytic policy fitted to"
     " each best: its thresholds where the stroke meets them (l_b, and the f12 boundary's l23 at l12 = l_b) and"
     " its slope c_a."),
    ("fig_rewards_windows", "Other rewards: what the first runs' window measured", "(a) The running means of the"
     " force dipole over the training window of the speed-dipole run whose strokes exceed its bound the most:"
     " plain (ending at what it bounded) and tapered, beside the strokes' p_bar after the transient."
     " (b) Every speed-dipole run: the plain window mean and the strokes' p_bar against the bound. (c) Every"
     " efficiency run: the plain (its fitness) and the tapered window efficiency against the strokes'."),
    ("fig_rewards_efficiency", "Other rewards: efficiency", "Efficiency, speed, P/P0 and frequency of the best"
     " network trained for the strokes' efficiency (S; N as points), the paper's speed-trained one and the"
     " analytic policy optimised for the same reward (CMA-ES); the paper's ~0.3 % and Tam & Hosoi's 0.8 % marked."),
    ("fig_rewards_orbits", "Other rewards: orbits", "Arm and force orbits of the efficiency-trained and the"
     " speed-trained stroke."),
    ("fig_rewards_dipole_front", "Other rewards: pusher or puller", "Speed against the strokes' mean force dipole"
     " for the networks trained under a bound X on it, the analytic family's optimum under the same bound, and the"
     " speed-trained pusher."),
    ("fig_rewards_puller_flow", "Other rewards: the puller's flow", "Stroke-averaged flow of the fastest puller"
     " next to the speed-trained pusher's."),
]


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


def strokes(data: Path, rbs: list[float] | None = None, evaluations: int = 480) -> list[dict]:
    """One row per (R_b, mode) in data/ (or of `rbs`): the best run's stroke and its analytic and circular
    counterparts: the fit (l_a, l_b, c_a, agreements) and the CMA-ES optimum (opt_l_a, ... started from the
    S fit, `evaluations` of them)."""
    rows, optimised = [], {}
    keys = [k for k in results.available(data) if rbs is None or k[0] in rbs]
    # S before N: the analytic optimum of each R_b starts from the fit to the S network
    for rb, mode in sorted(keys, key=lambda key: (key[0], key[1] != "S")):
        run = results.best_run(rb, mode, data)
        traj = run.trajectory()
        params = Params(R_b=rb)
        fit = policy_maps.fit_analytic(run.policy(), params, pos0=run.initial_positions())
        if rb not in optimised:
            optimised[rb] = policy_maps.optimise_analytic(params, start=(fit.l_a, fit.l_b, fit.c_a),
                                                          evaluations=evaluations)
        opt = optimised[rb]
        g = gaits.Gait.from_trajectory(traj)
        rows.append({
            "rb": rb, "mode": mode, "seed": run.spec.seed, **stroke_metrics(traj), **gaits.physical(g.metrics),
            "l_a": fit.l_a, "l_b": fit.l_b, "c_a": fit.c_a, "agreement_f12": fit.agreement_f12,
            "agreement_f23": fit.agreement_f23, "network_speed": fit.speed, "fitted_speed": fit.fitted_speed,
            "opt_l_a": opt.l_a, "opt_l_b": opt.l_b, "opt_c_a": opt.c_a, "optimised_speed": opt.speed,
            "circular_speed": circular.compare(traj)["circular"]["speed"], "asymmetry": max(g.symmetry.values()),
        })
    return rows


def convergence(data: Path) -> list[list[str]]:
    """`runfiles.convergence` of the shipped index, as table rows."""
    return [[f"{c['rb']:g}", c["mode"], str(c["runs"]), f"{c['best_final']:.5f}", f"{c['median_final']:.5f}",
             f"{c['within_5pc']} / {c['runs']}"] for c in runfiles.convergence(results.index(data))]


#: The paper's point values (Sec. 4.1), for the relative deviations below.
PAPER_VALUES = {"frequency_hz": 21.0, "speed_um_s": 11.0, "efficiency_max_percent": 0.3}


def deviations(rows: list[dict], claims: list[dict]) -> str:
    """How far our numbers are from the paper's point values, and our reading of why."""
    r5 = [r for r in rows if r["rb"] == 5.0]
    lines = []
    for r in r5:
        f = r["frequency_hz"] / PAPER_VALUES["frequency_hz"] - 1
        v = r["speed_um_s"] / PAPER_VALUES["speed_um_s"] - 1
        lines.append(f"- R_b = 5, {r['mode']}: frequency {100 * f:+.0f} %, speed {100 * v:+.0f} % against the paper's"
                     " ~21 1/s and ~11 um/s.")
    if not rows:
        return "no data\n"
    e = 100 * max(r["efficiency"] for r in rows) / PAPER_VALUES["efficiency_max_percent"] - 1
    slower = [100 * (1 - r["speed"] / r["fitness"]) for r in rows]
    lines.append(f"- largest efficiency {100 * e:+.0f} % against the paper's 'up to ~0.3 %'.")
    lines += [
        "",
        "Our reading: the paper gives these as rough values ('~', 'up to approximately') read off its fig. 2,"
        " and leaves the NEAT hyper-parameters and the size of the initial jitter unstated; ours are in"
        " `biflag/configs/neat_S.ini` and `params.DEFAULT_JITTER`. The training fitness also rewards the"
        f" initial transient (our strokes swim {min(slower):.0f} to {max(slower):.0f} % slower after it than"
        " their training fitness), so two trainings"
        " can settle on slightly different strokes of nearly equal fitness.",
        "",
        "Claims our data does not support: "
        + ("; ".join(c["claim"] for c in claims if not c["agrees"]) or "none (table above)."),
    ]
    return "\n".join(lines) + "\n"


def reproduced(runs: list[dict], data: Path) -> int:
    """How many retrained runs end with exactly the shipped run's best and last-generation best fitness."""
    same = 0
    for r in runs:
        shipped = results.Run(Path(data) / "runs" / RunSpec(rb=r["rb"], mode=r["mode"], seed=r["seed"]).name)
        if shipped.folder.is_dir():
            same += (shipped.best_record["fitness"] == r["best_fitness"]
                     and shipped.final_record["fitness"] == r["final_best"])
    return same


def cost(index: list[dict], timing: dict | None, same: int = 0) -> str:
    """Training time of the shipped runs per biflag version, and the timed sweep (data/sweep_timing.json),
    `same` of whose runs reproduce the shipped ones."""
    wall: dict[str, list[float]] = {}
    for r in index:
        wall.setdefault(r["biflag"], []).append(float(r["wall_time_s"]))  # runfiles.run_summary fills it
    by_version = "; ".join(
        f"{len(w)} with biflag {v}: median {np.median(w):.0f} s (fastest {min(w):.0f} s)"
        for v, w in sorted(wall.items(), key=lambda item: tuple(map(int, item[0].split("."))))
    )
    shipped = (
        f"{len(index)} runs of 2000 generations (population 100, 10^4 steps) took"
        f" {sum(map(sum, wall.values())) / 3600:.1f} core-hours of training on this 2-core machine (wall time per"
        " run summed; the sweep ran two runs at a time, one thread each). Per run: " + by_version + ". Runs"
        " without a recorded version were trained, at least in part, with 0.1's scalar time loop; from 0.3 on,"
        " a run's wall time includes its checkpoints. The paper needed the Vienna Scientific Cluster and does"
        " not state its cost."
    )
    if timing is None:
        return shipped + " No timed sweep is in data/ (`make sweep-timing` makes one)."
    runs, spec = timing["runs"], timing["spec"]
    cells = {(float(r["rb"]), r["mode"]) for r in runs}
    seeds = sorted({int(r["seed"]) for r in runs})
    text = (
        f"\n\nA timed sweep with biflag {timing['biflag']} (`make sweep-timing`: seeds"
        f" {', '.join(map(str, seeds))} of {len(cells)} (R_b, scheme) pairs, {len(runs)} runs of"
        f" {spec['generations']} generations, population {spec['population']}, {spec['steps']} steps, on"
        f" {timing['workers']} workers with {timing['threads']} threads in all) took {timing['elapsed_s'] / 60:.1f}"
        " min from start to end, the cluster's start and every run's start-up and checkpoints included;"
        f" median {np.median([r['wall_time_s'] for r in runs]):.0f} s per run. {same} of its {len(runs)} runs end"
        " with exactly the best fitness, and the last generation's best, of the shipped run with the same seed."
    )
    paper = {(float(rb), m) for rb in range(3, 9) for m in "SN"}
    stratified = len(runs) == len(cells) * len(seeds)  # the same seeds everywhere
    if cells == paper and stratified and spec == {"generations": 2000, "population": 100, "steps": 10_000}:
        scale = 240 / len(runs)
        text += (f" The paper's sweep is {scale:g} times as many runs of the same mix: at this pace"
                 f" {timing['elapsed_s'] * scale / 3600:.2f} h on this machine.")
    return shipped + text


def publish(source: Path = FIGURES, target: Path = PUBLISHED) -> list[str]:
    """Copy each figure's PNG (the paper's and the studies') from `make paper`'s output into the committed folder;
    the names copied. Nothing is removed: without `make paper`, `source` is empty."""
    copied = []
    for name, *_ in CAPTIONS + STUDY_FIGURES:
        if (source / f"{name}.png").exists():
            write_atomic(target / f"{name}.png", (source / f"{name}.png").read_bytes())
            copied.append(name)
    return copied


def figures(rows: list[dict], claims: list[dict], shown: Path = PUBLISHED) -> str:
    """Every figure of the paper as ours (the PNG in `shown`), under the paper's caption, with its numbers."""
    lines = []
    for name, label, caption, words in CAPTIONS:
        lines += [f"### {label}", "", f"*The paper:* {caption}", "", _picture(name, f"{label}, ours", shown), ""]
        about = [c for c in claims if any(word in c["claim"] for word in words)]
        if about:
            lines += [report.markdown(about)]
        if name == "fig_policy" and rows:
            ratio = [r["fitted_speed"] / r["network_speed"] for r in rows]
            lines += [f"The analytic policy fitted to each best network swims at {min(ratio):.2f} to"
                      f" {max(ratio):.2f} times the network's speed (table above: *v fitted*).", ""]
    return "\n".join(lines)


def _picture(name: str, label: str, shown: Path = PUBLISHED) -> str:
    picture = shown / f"{name}.png"
    return (f"![{label}]({picture.relative_to(TARGET.parent).as_posix()})" if picture.exists()
            else f"(`{name}.png` is not in `{shown.name}/`: run `make paper`)")


def noise_study(tables: Path = FIGURES) -> str:
    """The section on thermal noise, from the tables notebook 08 writes (`make paper`)."""
    robust_file, trained_file = tables / "noise_robustness.csv", tables / "noise_training.csv"
    if not robust_file.exists():
        return f"(`{robust_file.name}` is not in `{tables.name}/`: run `make paper`)\n"
    stale = _stale(robust_file, ("overlapping", "deepest_overlap"))
    if stale:
        return stale + "\n"
    rows = read_csv(robust_file)
    groups = _robustness_groups(rows)
    lines = ["Each best noise-free policy under thermal noise, kT in units of f_max R_f (300 K = 4.1e-4),"
             f" {rows[1]['realizations']} realizations per level. Overlapping beads move with the generalized"
             " Rotne-Prager-Yamakawa mobility; nothing stops. The levels at which each change first shows:", ""]
    lines += [_table(["R_b", "mode", "fitness at 300 K", "slips begin", "synchrony lost", "speed halves",
                      "stroke gone", "deepest overlap (R_f) at 300 K / at the top"],
                     [[f"{rb:g}", mode, f"{g[1]['fitness'] / g[0]['fitness']:.3f} +- "
                       f"{g[1]['fitness_se'] / g[0]['fitness']:.3f}",
                       *(_level(f(g)) for f in (noise.slips_begin, noise.sync_lost, noise.speed_halved,
                                                noise.stroke_gone)),
                       f"{g[1]['deepest_overlap']:.2f} / {g[-1]['deepest_overlap']:.2f}"]
                      for (rb, mode), g in groups.items()]), ""]
    lines += _contact_model_table(groups) + _time_step_lines(tables) + _diffusion_lines(tables)
    stale = _stale(trained_file, ("trained_overlapped",)) if trained_file.exists() else ""
    trained = read_csv(trained_file) if trained_file.exists() and not stale else []
    for name, label, caption in STUDY_FIGURES:
        if name.startswith("fig_noise") and (name != "fig_noise_training" or trained):
            lines += [f"### {label}", "", caption, "", _picture(name, label), ""]
    if stale:
        lines += [stale, ""]
    elif trained:
        lines += ["Trained under noise, against the noise-free twins (the paper's runs of the same seeds: same initial"
                  " population and start jitter), from the paper's start in the same realizations (paired): the"
                  " best of each side, picked alike in realizations held out from these, and the gain of the one"
                  " over the other; the typical gain (the mean over seeds of noise-trained less twin, its standard"
                  " error over seeds); in how many seeds the noise-trained run is faster or slower than its twin by"
                  " more than two standard errors; and in how many realizations the beads of each best overlapped:",
                  ""]
        lines += [_table(["R_b", "mode", "kT", "runs", "best trained under noise (seed)", "best noise-free twin (seed)",
                          "its gain", "typical gain", "seeds faster / slower", "beads overlapped"],
                         [[f"{float(r['rb']):g}", r["mode"], f"{float(r['kT']):.3g}", r["runs"],
                           f"{float(r['trained']):.5f} +- {float(r['trained_se']):.5f} ({r['seed']})",
                           f"{float(r['quiet']):.5f} +- {float(r['quiet_se']):.5f} ({r['quiet_seed']})",
                           f"{float(r['gain']):+.5f} +- {float(r['gain_se']):.5f}",
                           f"{float(r['seeds_gain']):+.5f} +- {float(r['seeds_gain_se']):.5f}"
                           if not math.isnan(float(r["seeds_gain_se"])) else "-",
                           f"{r['seeds_faster']} / {r['seeds_slower']}",
                           f"{r['trained_overlapped']} / {r['quiet_overlapped']} of {r['realizations']}"]
                          for r in trained]), ""]
        lines += noise_answers(trained) + [""]
        lines += ["The paper's analytic policy fitted to each best along its noise-free stroke, the noise-trained"
                  " one's beside (in brackets) the noise-free twin's: l_a is the f12 boundary's intercept at l12 = 0,"
                  " far outside the stroke, and trades off against its slope c_a, so the boundary's l23 where the"
                  " stroke meets it, at l12 = l_b, is given too; agreement: the fraction of the stroke on which the"
                  " fitted f12, f13 (the fit's f12: the paper's policy is symmetric) and f23 have the network's"
                  " sign.", ""]
        lines += [_table(["R_b", "mode", "kT", "l_a", "l_b", "c_a", "l23 at l12 = l_b", "agreement f12 / f13 / f23"],
                         [[f"{float(r['rb']):g}", r["mode"], f"{float(r['kT']):.3g}",
                           *(_bracketed(r, key, "+.2f") for key in ("l_a", "l_b", "c_a", "l23_at_l_b")),
                           " / ".join(_bracketed(r, f"agreement_{arm}", ".2f") for arm in ("f12", "f13", "f23"))]
                          for r in trained])]
    else:
        lines += ["The runs trained under noise are being retrained on the generalized mobility (`make sweep-noise`,"
                  " then `python -m biflag.results runs/noise data/noise`); the stop rule's answers to this question"
                  " are in the table above.", ""]
    return "\n".join(lines)


def _robustness_groups(rows: list[dict]) -> dict[tuple[float, str], list[dict]]:
    """noise_robustness.csv's rows as numbers, per (R_b, mode), by kT."""
    groups: dict[tuple[float, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((float(r["rb"]), r["mode"]), []).append(
            {k: (v if k == "mode" else _float(r, k)) for k, v in r.items()})
    return {key: sorted(g, key=lambda r: r["kT"]) for key, g in sorted(groups.items())}


def _level(kT: float | None) -> str:
    """A noise level, with its temperature; '-' for none in the range studied."""
    return "-" if kT is None else f"{kT:.3g} ({Units().kelvin(kT):.0f} K)"


def _contact_model_table(groups: dict[tuple[float, str], list[dict]]) -> list[str]:
    """The stop rule (biflag 0.5: a swimmer stopped where its beads touched) beside the generalized mobility."""
    old_robust, old_trained = noise.stop_rule_tables()
    rows = []
    for (rb, mode), g in groups.items():
        old = sorted((r for r in old_robust if (float(r["rb"]), r["mode"]) == (rb, mode)), key=lambda r: float(r["kT"]))
        if not old:
            continue
        touch = next((float(r["kT"]) for r in old if int(r["collisions"])), None)
        stop = next((float(r["kT"]) for r in old if int(r["collisions"]) == int(r["realizations"])), None)
        at_stop = next((r for r in g if stop is not None and math.isclose(r["kT"], stop)), None)
        rows.append([f"{rb:g}", mode, _level(touch), _level(stop),
                     f"{at_stop['fitness'] / g[0]['fitness']:.2f}" if at_stop else "-", _level(noise.stroke_gone(g))])
    gains = [f"{float(r['rb']):g} {r['mode']} at {float(r['kT']):.3g}: {float(r['trained']) / float(r['quiet']):.2f}"
             for r in old_trained if float(r["quiet"]) > 0 and noise.verdict(
                 float(r["seeds_gain"]), float(r["seeds_gain_se"])) == "faster"]
    return ["What the contact model changes. Under the stop rule (biflag 0.5) a swimmer stopped where two beads"
            " touched; now they overlap and are pushed apart:", "",
            _table(["R_b", "mode", "stop rule: beads first touch", "stop rule: every realization stops",
                    "now: fitness / noise-free there", "now: stroke gone"], rows), "",
            "Under the stop rule, training under noise paid (best noise-trained / best twin, where a typical run was"
            " faster): " + "; ".join(gains) + ".", ""]


def _time_step_lines(tables: Path) -> list[str]:
    """Whether the answers at the top levels depend on the time step (noise_time_step.csv of notebook 08)."""
    path = tables / "noise_time_step.csv"
    if not path.exists():
        return []
    rows = [{k: _float(r, k) if k != "mode" else v for k, v in r.items()} for r in read_csv(path)]
    out = []
    for key in sorted({(r["rb"], r["mode"], r["kT"]) for r in rows}):
        group = sorted((r for r in rows if (r["rb"], r["mode"], r["kT"]) == key), key=lambda r: r["refinement"])
        out.append([f"{key[0]:g}", key[1], f"{key[2]:.3g}",
                    *(f"{r['fitness']:.5f} +- {r['fitness_se']:.5f}" for r in group),
                    "yes" if noise.time_step_agrees(group) else "no"])
    return ["The time step: the mean fitness with dt, dt/2 and dt/4 over the same window (independent"
            " realizations):", "", _table(["R_b", "mode", "kT", "dt", "dt/2", "dt/4", "agree within 2 s.e."], out), ""]


def _diffusion_lines(tables: Path) -> list[str]:
    """The phase difference's diffusion coefficient against kT (noise_diffusion.csv of notebook 08)."""
    path = tables / "noise_diffusion.csv"
    if not path.exists():
        return []
    rows = read_csv(path)
    return ["The phase difference's diffusion coefficient D (rad^2 per unit time; Var(phi2 - phi3) = 2 D t),"
            f" from {rows[0]['realizations']} realizations of {int(float(rows[0]['steps']))} steps:", "",
            _table(["R_b", "mode", "kT", "D"], [[f"{float(r['rb']):g}", r["mode"], f"{float(r['kT']):.3g}",
                                                f"{float(r['D']):.2e} +- {float(r['D_se']):.1e}"] for r in rows]), ""]


def _bracketed(r: dict, key: str, fmt: str) -> str:
    """A fitted parameter of the noise-trained best, the noise-free twin's in brackets."""
    return f"{float(r[f'fit_{key}']):{fmt}} ({float(r[f'quiet_fit_{key}']):{fmt}})"


def _stale(table: Path, columns: Sequence[str]) -> str:
    """What to do if `table` lacks a column this report reads (an older notebook wrote it), else ""."""
    header = next(iter(read_csv(table)), {})
    missing = [c for c in columns if c not in header]
    return (f"(`{table.name}` was written by an older notebook: it has no {', '.join(missing)}; run `make paper`)"
            if missing else "")


def _verdict(r: dict, key: str) -> str:
    """`noise.verdict` of a noise-training row's paired difference `key` (gain or seeds_gain)."""
    return noise.verdict(float(r[key]), float(r[f"{key}_se"]))


#: `noise.verdict` as the comparison in a sentence.
COMPARED = {"faster": "faster than", "slower": "slower than", "same": "no different (within 2 s.e.) from"}


def _ratio(r: dict) -> str:
    """The best noise-trained fitness over the best twin's, where that is positive."""
    quiet = float(r["quiet"])
    return f", {float(r['trained']) / quiet:.2f} times its fitness" if quiet > 0 else ""


def _noise_bullet(r: dict) -> str:
    """One (R_b, mode, kT) of `noise_answers`: the bests, then (with two runs or more) the typical run."""
    best = _verdict(r, "gain")
    typical = _verdict(r, "seeds_gain")
    text = (f"- R_b = {float(r['rb']):g} {r['mode']}, kT = {float(r['kT']):.3g}: the best policy trained under noise"
            + (f" is {COMPARED[best]} the best noise-free twin ({float(r['gain']):+.5f} +- {float(r['gain_se']):.5f}"
               if best != "untested" else f" against the best noise-free twin: {float(r['gain']):+.5f} (untested")
            + f"{_ratio(r)}); their beads overlapped in {r['trained_overlapped']} and {r['quiet_overlapped']} of"
            f" {r['realizations']} realizations.")
    if typical == "untested":
        return text + f" Only {r['runs']} run: no typical gain."
    return (text + f" A typical noise-trained run is {COMPARED[typical]} its twin ({float(r['seeds_gain']):+.5f} +-"
            f" {float(r['seeds_gain_se']):.5f}): faster in {r['seeds_faster']} of its {r['runs']} seeds, slower in"
            f" {r['seeds_slower']} (by more than 2 s.e.).")


def noise_answers(trained: list[dict]) -> list[str]:
    """Issue 12's third question in words, from `noise.noise_training`'s rows (or their CSV): the answer over
    every (R_b, mode, kT) at once, then one bullet per row (nothing for no rows)."""
    return [_noise_verdict(trained), "", *map(_noise_bullet, trained)] if trained else []


def _noise_verdict(trained: list[dict]) -> str:
    """Issue 12's third question answered over every (R_b, mode, kT) at once, grouped by the typical gain (a
    noise-trained run against its twin): there, by how much the bests differ, how often their beads touched,
    and how the fitted policy moved."""
    def cases(rows: list[dict]) -> str:
        keys = sorted({(float(r["rb"]), r["mode"]) for r in rows})
        return "; ".join(f"R_b = {rb:g} {mode} at kT = " + ", ".join(
            f"{float(r['kT']):.3g}" for r in sorted(rows, key=lambda r: float(r["kT"]))
            if (float(r["rb"]), r["mode"]) == (rb, mode)) for rb, mode in keys)

    def span(values: list[float], fmt: str) -> str:
        low, high = min(values), max(values)
        return format(low, fmt) if format(low, fmt) == format(high, fmt) else f"{low:{fmt}} to {high:{fmt}}"

    def details(rows: list[dict], typical: str) -> str:
        ratios = [float(r["trained"]) / float(r["quiet"]) for r in rows if float(r["quiet"]) > 0]
        ratio = (f"the best noise-trained policy's fitness is {span(ratios, '.2f')} times the best twin's"
                 + (f" ({len(rows) - len(ratios)} with a twin of fitness <= 0 left out)" if len(ratios) < len(rows)
                    else "") + "; " if ratios else "")
        bests = {word: [r for r in rows if _verdict(r, "gain") == word]
                 for word in ("faster", "slower")}
        odd = "".join(f"the best noise-trained policy is {word} than the best twin (by more than 2 s.e.) at"
                      f" {cases(found)}; " for word, found in bests.items() if found and word != typical)
        moved = {key: span([float(r[f"fit_{key}"]) - float(r[f"quiet_fit_{key}"]) for r in rows], "+.2f")
                 for key in ("l_b", "l23_at_l_b")}
        return (f"{ratio}{odd}their beads overlapped in {span([int(r['trained_overlapped']) for r in rows], 'd')}"
                f" and {span([int(r['quiet_overlapped']) for r in rows], 'd')} of {rows[0]['realizations']}"
                " realizations;"
                f" the fitted policy's l_b moved by {moved['l_b']} R_f and its f12 boundary at l12 = l_b by"
                f" {moved['l23_at_l_b']} R_f")

    groups = {word: [r for r in trained if _verdict(r, "seeds_gain") == word]
              for word in ("faster", "same", "slower", "untested")}
    said = {"faster": "Yes at {}: a typical noise-trained run is faster than its noise-free twin; ",
            "same": "Not measurably at {}: a typical noise-trained run is no different from its twin (within 2"
                    " s.e.); ",
            "slower": "No at {}: a typical noise-trained run is slower than its twin; ",
            "untested": "Too few runs to tell at {}: "}
    answers = [said[word].format(cases(rows)) + details(rows, word) + "." for word, rows in groups.items() if rows]
    return " ".join(["**Is a policy trained under noise faster under noise than the noise-free one?**", *answers])


def rewards_study(tables: Path = FIGURES) -> str:
    """The section on other rewards, from the tables notebook 09 writes (`make paper`)."""
    efficiency, front = tables / "rewards_efficiency.csv", tables / "rewards_dipole_front.csv"
    windows, efficiency_windows = tables / "rewards_dipole_windows.csv", tables / "rewards_efficiency_windows.csv"
    if not any(path.exists() for path in (efficiency, front, windows, efficiency_windows)):
        return ("No runs trained for other rewards are shipped yet (`make sweep-rewards`, then"
                " `python -m biflag.results runs/rewards data/rewards`), or `make paper` has not run.\n")
    lines = []
    if efficiency_windows.exists():
        rows = read_csv(efficiency_windows)
        lines += [f"What the first efficiency runs ({_named(rows)}: the plain means of speed and power over the"
                  " training window) measured, mean over each body size's runs: the window's plain and tapered"
                  " efficiency, and the strokes' after the transient.", ""]
        lines += [_table(["R_b", "runs", "window", "tapered window", "strokes'"], [
            [f"{rb:g}", str(len(group)), *(_percent(_mean(group, key)) for key in (
                "window_efficiency", "tapered_efficiency", "stroke_efficiency"))]
            for rb, group in _by_rb(rows)]), ""]
    if efficiency.exists():
        rows = read_csv(efficiency)
        lines += [f"Best network trained for the strokes' efficiency ({_named(rows)}) of each body size against"
                  " the paper's speed-trained one (stroke metrics after the transient). The paper: up to ~0.3 %;"
                  " Tam & Hosoi: up to 0.8 %.", ""]
        rows = [r for r in rows if r.get("efficiency")]
        lines += [_table(["R_b", "mode", "runs", "efficiency", "speed-trained efficiency", "analytic optimum",
                          "speed", "speed-trained speed", "frequency", "speed-trained frequency", "P/P0", "p_bar"],
                         [[f"{float(r['rb']):g}", r["mode"], r["runs"], *(_percent(_float(r, key)) if r.get(key)
                                                                          else "-" for key in (
                             "efficiency", "speed_trained_efficiency", "analytic_efficiency")),
                           f"{float(r['speed']):.5f}", f"{float(r['speed_trained_speed']):.5f}",
                           f"{float(r['frequency']):.4f}", f"{float(r['speed_trained_frequency']):.4f}",
                           f"{float(r['power_ratio']):.3f}", f"{float(r['dipole_mean']):+.2f}"] for r in rows]), ""]
        lines += _efficiency_answers(rows)
    if windows.exists():
        rows = read_csv(windows)
        groups = sorted({(float(r["rb"]), float(r["dipole_max"])) for r in rows}, key=lambda g: (g[0], -g[1]))
        lines += [f"What a bound X on the dipole constrained in the first runs ({_named(rows)}: the plain mean of p"
                  " over the training window), mean over each bound's runs: the plain and the tapered window mean,"
                  " and the strokes' p_bar after the transient.", ""]
        lines += [_table(["R_b", "X", "runs", "window mean", "tapered window mean", "strokes' p_bar",
                          "strokes above X"], [_window_row(rb, x, [
                              r for r in rows if (float(r["rb"]), float(r["dipole_max"])) == (rb, x)])
                                               for rb, x in groups]), ""]
    if front.exists():
        rows = read_csv(front)
        lines += ["Strokes trained for speed under a bound X on the strokes' mean force dipole"
                  f" ({_named(rows)}, best run per bound), and the analytic family's optimum under the same bound:", ""]
        lines += [_table(["R_b", "X", "p_bar", "speed", "analytic p_bar", "analytic speed"],
                         [[f"{float(r['rb']):g}", f"{float(r['dipole_max']):g}", *(
                             f"{float(r[k]):{'+.2f' if 'dipole' in k else '.5f'}}" if r.get(k) else "no stroke"
                             for k in ("dipole_mean", "speed", "analytic_dipole_mean", "analytic_speed"))]
                          for r in rows]), ""]
        lines += _puller_answers(rows)
    for name, label, caption in STUDY_FIGURES:
        if name.startswith("fig_rewards") and (FIGURES / f"{name}.png").exists():
            lines += [f"### {label}", "", caption, "", _picture(name, label), ""]
    return "\n".join(lines)


def _float(row: dict, key: str) -> float:
    """A CSV cell as a number, NaN if empty or absent."""
    return float(row[key]) if row.get(key) else math.nan


def _efficiency_answers(rows: list[dict]) -> list[str]:
    """Issue 13's first question in words: does the network beat the analytic optimum, and the best efficiency."""
    if not rows:
        return []
    lines = []
    for r in rows:
        net, analytic = _float(r, "efficiency"), _float(r, "analytic_efficiency")
        if not math.isnan(analytic):
            lines.append(f"- R_b = {float(r['rb']):g}: the network trained for efficiency reaches"
                         f" {100 * net:.3f} %, {'above' if net > analytic else 'below'} the analytic optimum's"
                         f" {100 * analytic:.3f} % ({100 * (net / analytic - 1):+.0f} %), at"
                         f" {float(r['speed']) / float(r['speed_trained_speed']):.2f} of the speed-trained speed.")
    best = max(rows, key=lambda r: _float(r, "efficiency"))
    lines.append(f"- The most efficient stroke: {100 * float(best['efficiency']):.3f} % (R_b = {float(best['rb']):g},"
                 f" {best['mode']}), against the paper's up to ~0.3 % and Tam & Hosoi's up to 0.8 %.")
    return [*lines, ""]


def _puller_answers(rows: list[dict]) -> list[str]:
    """Issue 13's second question in words: the fastest forward puller at each R_b, at what cost in speed."""
    lines = []
    for rb, group in _by_rb(rows):
        pullers = [r for r in group if _float(r, "dipole_mean") < 0 < _float(r, "speed")]
        pusher = next((_float(r, "pusher_speed") for r in group), math.nan)
        if not pullers:
            lines.append(f"- R_b = {rb:g}: no trained stroke swims forward as a puller.")
            continue
        fastest = max(pullers, key=lambda r: float(r["speed"]))
        cost = ("" if math.isnan(pusher) else f", {float(fastest['speed']) / pusher:.2f} of the speed-trained"
                f" pusher's {pusher:.5f} (p_bar {_float(fastest, 'pusher_dipole_mean'):+.2f})")
        lines.append(f"- R_b = {rb:g}: the model swims forward as a puller; the fastest, p_bar ="
                     f" {float(fastest['dipole_mean']):+.2f} (bound X = {float(fastest['dipole_max']):g}), at"
                     f" {float(fastest['speed']):.5f}{cost}" + _tightest(group, pusher) + ".")
    return [*lines, ""]


def _tightest(group: list[dict], pusher: float) -> str:
    """The stroke under the tightest bound, if it swims forward."""
    r = min(group, key=lambda r: float(r["dipole_max"]))
    if not _float(r, "speed") > 0:
        return ""
    share = "" if math.isnan(pusher) else f" ({float(r['speed']) / pusher:.2f})"
    return (f"; under the tightest bound, X = {float(r['dipole_max']):g}: p_bar = {float(r['dipole_mean']):+.2f}"
            f" at {float(r['speed']):.5f}{share}")


def _mean(rows: list[dict], key: str) -> float:
    """Mean of a CSV column over the rows that have a value (NaN if none)."""
    values = [float(r[key]) for r in rows if r[key]]
    return sum(values) / len(values) if values else math.nan


def _named(rows: list[dict]) -> str:
    """The rewards the rows were trained for, as the table's header names them."""
    return ", ".join(f"`{name}`" for name in sorted({r["reward"] for r in rows}))


def _percent(value: float) -> str:
    return "no stroke" if math.isnan(value) else f"{100 * value:.3f} %"


def _by_rb(rows: list[dict]) -> list[tuple[float, list[dict]]]:
    return [(rb, [r for r in rows if float(r["rb"]) == rb]) for rb in sorted({float(r["rb"]) for r in rows})]


def _window_row(rb: float, dipole_max: float, runs: list[dict]) -> list[str]:
    """One row of the window-dipole table: a bound's runs, averaged."""
    strokes = [float(r["stroke_dipole"]) for r in runs if r["stroke_dipole"]]
    return [f"{rb:g}", f"{dipole_max:g}", str(len(runs)), f"{_mean(runs, 'window_dipole'):+.2f}",
            f"{_mean(runs, 'tapered_dipole'):+.2f}", f"{_mean(runs, 'stroke_dipole'):+.2f}" if strokes else "no stroke",
            f"{sum(s > dipole_max for s in strokes)} of {len(strokes)}"]


def render(data: Path = results.DATA) -> str:
    rows = strokes(data)
    u = Units()
    index = results.index(data)
    timing_file = Path(data) / "sweep_timing.json"
    timing = read_json(results.checked(timing_file, data)) if timing_file.exists() else None
    per_run = [
        [f"{r['rb']:g}", r["mode"], str(r["seed"]), f"{r['frequency']:.4f} ({r['frequency_hz']:.1f} 1/s)",
         f"{r['speed']:.5f} ({r['speed_um_s']:.1f} um/s)", f"{r['power_ratio']:.3f}", f"{100 * r['efficiency']:.3f} %",
         f"{r['dipole_mean']:+.2f}", f"{r['d_power']:.3f}", f"{r['d_recov']:.3f}", f"{r['fitted_speed']:.5f}",
         f"{r['optimised_speed']:.5f}", f"{r['circular_speed']:.5f}", f"{r['asymmetry']:.3f}"]
        for r in rows
    ]
    claims = report.paper_comparison(rows, {r["rb"]: r["circular_speed"] for r in rows if r["mode"] == "S"},
                                     runfiles.convergence(index))
    return "\n".join([
        "# Reproduction report",
        "",
        "Generated by `python -m biflag.reproduction` (part of `make paper`) from the runs in `data/`;"
        " do not edit by hand. Simulation units unless stated; physical units use the paper's mapping"
        f" (R_f = 1 um, f_max = 10 pN, eta = 1e-3 Pa s: tau = {u.seconds(Params().tau) * 1e3:.2f} ms).",
        "",
        "## The best run of each body size and scheme",
        "",
        "Stroke of the best run's best genome from the initial conditions of its training generation, after a"
        " 3000-step transient. *fitted*: the paper's analytic policy fitted to the network along its stroke;"
        " *optimised*: the analytic policy optimised directly for speed (CMA-ES); *circular*: the circular"
        " stroke of equal area, mean l23, minimum l12 and frequency; *asym*: largest symmetry deviation"
        " (0 = mirror-symmetric beating).",
        "",
        _table(["R_b", "mode", "seed", "frequency", "speed v", "P/P0", "efficiency", "p_bar", "d_power", "d_recov",
                "v fitted", "v optimised", "v circular", "asym"], per_run),
        "## The paper's figures, ours",
        "",
        "Drawn by the notebooks (`make paper`) and copied to `docs/figures/` (PNG); the same data give the same"
        " bytes, so a change in a figure shows in `git diff`.",
        "",
        figures(rows, claims),
        "## The paper's statements next to ours",
        "",
        report.markdown(claims),
        "## Where ours differs",
        "",
        deviations(rows, claims),
        "## Convergence",
        "",
        "Runs whose best fitness in the last generation is within 5 % of the best S run of that body size"
        " (the paper: S converges more reliably than N).",
        "",
        _table(["R_b", "mode", "runs", "best final", "median final", "within 5 % of best S"], convergence(data)),
        "## Cost",
        "",
        cost(index, timing, reproduced(timing["runs"], data) if timing else 0),
        "",
        "## Beyond the paper: thermal noise",
        "",
        noise_study(),
        "",
        "## Beyond the paper: other rewards",
        "",
        rewards_study(),
        "",
    ])


def main(target: Path = TARGET, data: Path = results.DATA) -> int:
    publish()
    write_atomic(target, render(data))
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*map(Path, sys.argv[1:])))
