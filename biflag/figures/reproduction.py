"""`python -m biflag.figures.reproduction`: write REPRODUCTION.md from data/ (never typed by hand).

It opens with the answers (`analysis.answers`, one screen). Then, for every (R_b, scheme) in data/, the best
run's stroke in simulation and physical units, the analytic policy fitted to it and the analytic policy
optimised directly, the equivalent circular stroke; the paper's claims side by side with ours, the
convergence of S against N, what the sweep cost on this machine, and the studies beyond the paper, from
the answers that notebooks 08 and 09 cache in figures/.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from biflag.analysis import answers, cache, noise, report, strokes
from biflag.analysis.convergence import per_pair
from biflag.analysis.text import table, temperature
from biflag.data import results
from biflag.model.params import ROOM_KT, Params, Units
from biflag.storage import read_json, write_atomic
from biflag.training.runfiles import RunSpec

TARGET = results.DATA.parent / "REPRODUCTION.md"
#: Where `make paper`'s notebooks write the figures (ignored), and where their PNGs are published (committed).
FIGURES = results.DATA.parent / "figures"
PUBLISHED = results.DATA.parent / "docs" / "figures"
#: Where `strokes.best_strokes` keeps its CMA-ES optima between calls (`strokes.speed_optimum`), in `make paper`'s
#: output folder.
CACHE = FIGURES / "cache"

#: The paper's figures in its order: our file name, the paper's label, its caption (abridged), and the
#: words of the claims (`report.paper_comparison`) that the figure shows.
CAPTIONS = [
    ("fig1_model", "Fig. 1", "Sketch of the 3-bead biflagellate microswimmer model. The cell body is a large bead of"
     " radius R_b, the two flagella two smaller beads of radius R_f. They are moved by pairwise arm forces f_ij"
     " between arms of length l_ij, which ensure force- and torque-free conditions.", []),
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
     " noise-free values (mean and standard error over the realizations): the training fitness, the"
     " stroke-averaged speed and the stroke frequency. Below: the fraction of steps that began with two beads"
     " overlapping (open markers: overlapping in every realization)."),
    ("fig_noise_synchrony", "Thermal noise: synchrony", "Phase locking |<exp(i dphi)>| of the two flagella and"
     " their phase slips per stroke against kT, and the distribution of the"
     " phase difference."),
    ("fig_noise_selection", "Thermal noise: how much of a selection is luck", "At every kT runs were trained at:"
     " one policy's spread of the training fitness over held-out realizations (solid) and the spread of the runs'"
     " best policies in one realization (dotted); their ratio squared, the realizations per generation whose mean"
     " would have the policies' spread as its noise, beside the 8 the averaging protocol uses."),
    ("fig_noise_training", "Thermal noise: trained under noise", "Against the kT of training and evaluation, in"
     " the same realizations: the fitness under noise of the best run trained at that kT and of the best of its"
     " noise-free twins. Error bars: standard errors over realizations, unpaired (the paired gains are free of the"
     " realizations' common scatter). Then the gain of the one best over the other, and the typical, seed-paired"
     " gain. Last, the paper's analytic policy fitted to each best: its thresholds where the stroke meets them"
     " (l_b, and the f12 boundary's l23 at l12 = l_b) and its slope c_a."),
    ("fig_rewards_windows", "Other rewards: what the first runs' window measured", "(a) The speed-dipole run whose"
     " strokes exceed its bound the most: the running means of its force dipole over the training window. Plain"
     " (ending at what it bounded) and tapered, beside the strokes' p_bar after the transient."
     " (b) Every speed-dipole run: the plain window mean and the strokes' p_bar against the bound. (c) Every"
     " efficiency run: the plain (its fitness) and the tapered window efficiency against the strokes'."),
    ("fig_rewards_efficiency", "Other rewards: efficiency", "Efficiency, speed, P/P0 and frequency of the best"
     " network trained for the strokes' efficiency (S; N as points) and the paper's speed-trained one. Beside them"
     " the analytic policy optimised for the same reward (CMA-ES). The paper's ~0.3 % and Tam & Hosoi's 0.8 %"
     " marked."),
    ("fig_rewards_orbits", "Other rewards: orbits", "Arm and force orbits of the efficiency-trained and the"
     " speed-trained stroke."),
    ("fig_rewards_dipole_front", "Other rewards: pusher or puller", "Speed against the strokes' mean force dipole"
     " for the networks trained under a bound X on it, the analytic family's optimum under the same bound, and the"
     " speed-trained pusher."),
    ("fig_rewards_puller_flow", "Other rewards: the puller's flow", "Stroke-averaged flow of the fastest puller"
     " next to the speed-trained pusher's."),
]


def convergence_table(data: Path) -> list[list[str]]:
    """`analysis.convergence.per_pair` of the shipped index, as table rows."""
    return [[f"{c['rb']:g}", c["mode"], str(c["runs"]), f"{c['best_final']:.5f}", f"{c['median_final']:.5f}",
             f"{c['within_5pc']} / {c['runs']}"] for c in per_pair(results.index(data))]


#: The paper's point values (Sec. 4.1), for the relative deviations below.
def deviations(rows: list[dict], claims: list[dict]) -> str:
    """How far our numbers are from the paper's point values, and our reading of why."""
    r5 = [r for r in rows if r["rb"] == 5.0]
    lines = []
    for r in r5:
        f = r["frequency_hz"] / report.CLAIMS["frequency"].value - 1
        v = r["speed_um_s"] / report.CLAIMS["speed"].value - 1
        lines.append(f"- R_b = 5, {r['mode']}: frequency {100 * f:+.0f} %, speed {100 * v:+.0f} % against the paper's"
                     f" {report.CLAIMS['frequency'].paper} and {report.CLAIMS['speed'].paper}.")
    if not rows:
        return "no data\n"
    e = 100 * max(r["efficiency"] for r in rows) / report.CLAIMS["efficiency"].value - 1
    slower = [100 * (1 - r["speed"] / r["fitness"]) for r in rows]
    lines.append(f"- largest efficiency {100 * e:+.0f} % against the paper's '{report.CLAIMS['efficiency'].paper}'.")
    differ = report.tally(claims).differ
    lines += [
        "",
        "Our reading:",
        "",
        "- The paper gives these as rough values ('~', 'up to approximately') read off its fig. 2.",
        "- It leaves the NEAT hyper-parameters and the size of the initial jitter unstated; ours are in"
        " `biflag/configs/neat_S.ini` and `params.DEFAULT_JITTER`.",
        f"- The training fitness also rewards the initial transient: our strokes swim {min(slower):.0f} to"
        f" {max(slower):.0f} % slower after it than their training fitness.",
        "- So two trainings can settle on slightly different strokes of nearly equal fitness.",
        "",
        "Claims our data does not support: " + ("; ".join(differ) if differ else "none (table above)."),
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
    `same` of whose runs reproduce the shipped ones, as bullets."""
    wall: dict[str, list[float]] = {}
    for r in index:
        wall.setdefault(r["biflag"], []).append(float(r["wall_time_s"]))  # runfiles.run_summary fills it
    lines = [
        f"- {len(index)} runs of 2000 generations (population 100, 10^4 steps) took"
        f" {sum(map(sum, wall.values())) / 3600:.1f} core-hours of training on this 2-core machine.",
        "- That is the wall time per run, summed; the sweep ran two runs at a time, one thread each.",
        *(f"- {len(w)} runs with biflag {v}: median {np.median(w):.0f} s per run (fastest {min(w):.0f} s)."
          for v, w in sorted(wall.items(), key=lambda item: tuple(map(int, item[0].split("."))))),
        "- Runs without a recorded version were trained, at least in part, with 0.1's scalar time loop.",
        "- From 0.3 on, a run's wall time includes its checkpoints.",
        "- The paper needed the Vienna Scientific Cluster and does not state its cost.",
    ]
    if timing is None:
        return "\n".join([*lines, "- No timed sweep is in data/ (`make sweep-timing` makes one)."]) + "\n"
    runs, spec = timing["runs"], timing["spec"]
    cells = {(float(r["rb"]), r["mode"]) for r in runs}
    seeds = sorted({int(r["seed"]) for r in runs})
    lines += [
        "",
        f"A timed sweep with biflag {timing['biflag']} (`make sweep-timing`):",
        "",
        f"- seeds {', '.join(map(str, seeds))} of {len(cells)} (R_b, scheme) pairs, {len(runs)} runs of"
        f" {spec['generations']} generations, population {spec['population']}, {spec['steps']} steps;",
        f"- on {timing['workers']} workers with {timing['threads']} threads in all;",
        f"- {timing['elapsed_s'] / 60:.1f} min from start to end, the cluster's start and every run's start-up and"
        " checkpoints included;",
        f"- median {np.median([r['wall_time_s'] for r in runs]):.0f} s per run;",
        f"- {same} of its {len(runs)} runs end with exactly the best fitness, and the last generation's best, of"
        " the shipped run with the same seed.",
    ]
    paper = {(float(rb), m) for rb in range(3, 9) for m in "SN"}
    stratified = len(runs) == len(cells) * len(seeds)  # the same seeds everywhere
    if cells == paper and stratified and spec == {"generations": 2000, "population": 100, "steps": 10_000}:
        scale = 240 / len(runs)
        lines += ["", f"The paper's sweep is {scale:g} times as many runs of the same mix: at this pace"
                  f" {timing['elapsed_s'] * scale / 3600:.2f} h on this machine."]
    return "\n".join(lines) + "\n"


def publish(source: Path = FIGURES, target: Path = PUBLISHED) -> list[str]:
    """Copy each figure's PNG that the report shows (`shown_figures`) from `make paper`'s output into the committed
    folder; the names copied. A leftover in `source` that the report does not show (drawn from runs no longer
    shipped) is not copied. Nothing is removed: without `make paper`, `source` is empty."""
    copied = []
    for name in shown_figures(source):
        if (source / f"{name}.png").exists():
            write_atomic(target / f"{name}.png", (source / f"{name}.png").read_bytes())
            copied.append(name)
    return copied


def figures(rows: list[dict], claims: list[dict], drawn: Path = FIGURES) -> str:
    """Every figure of the paper as ours (the PNG published from `drawn`), under the paper's caption, with its
    numbers."""
    lines = []
    for name, label, caption, words in CAPTIONS:
        lines += [f"### {label}", "", f"*The paper:* {caption}", "", _picture(name, f"{label}, ours", drawn), ""]
        about = [c for c in claims if any(word in c["claim"] for word in words)]
        if about:
            lines += [report.markdown(about)]
        if name == "fig_policy" and rows:
            ratio = [r["fitted_speed"] / r["network_speed"] for r in rows]
            lines += [f"The analytic policy fitted to each best network swims at {min(ratio):.2f} to"
                      f" {max(ratio):.2f} times the network's speed (table above: *v fitted*).", ""]
    return "\n".join(lines)


def _picture(name: str, label: str, drawn: Path, shown: Path = PUBLISHED) -> str:
    """The link to a figure's PNG in `shown`, if it is there or `publish` copies it there from `drawn` (so a figure
    drawn for the first time is linked on the first run); else a line saying it is missing."""
    picture = shown / f"{name}.png"
    return (f"![{label}]({picture.relative_to(TARGET.parent).as_posix()})"
            if picture.exists() or (drawn / picture.name).exists()
            else f"(`{name}.png` is not drawn yet: run `make paper`)")


def _study(tables: Path, study: str) -> tuple[cache.Study | None, str]:
    """A study's cached answers (`cache.read`) and "", or None and why it cannot be read."""
    try:
        return cache.read(tables, study), ""
    except cache.StaleAnswers as exc:
        return None, f"({exc})\n"


def _study_figures(prefix: str, drawn: Path, shown: Sequence[str] = ()) -> list[str]:
    """The study figures whose names start with `prefix` (only those in `shown`, if given), captioned; a figure
    not yet drawn says so under its heading, so that links to the heading resolve."""
    lines = []
    for name, label, caption in STUDY_FIGURES:
        if name.startswith(prefix) and (not shown or name in shown):
            lines += [f"### {label}", "", caption, "", _picture(name, label, drawn), ""]
    return lines


def _noise_figures(study: noise.NoiseStudy | None) -> list[str]:
    """The noise study's figures the report shows: the noise-training ones only once noise-trained runs are in it."""
    return [name for name, *_ in STUDY_FIGURES if name.startswith("fig_noise")
            and (name not in ("fig_noise_training", "fig_noise_selection") or (study is not None
                                                                               and bool(study.training)))]


def shown_figures(tables: Path = FIGURES) -> list[str]:
    """Every figure the report shows: the paper's, and each study's but those of a study whose cached answers are
    stale (its section names the staleness instead)."""
    noise_answers, noise_stale = _study(tables, "noise")
    _, rewards_stale = _study(tables, "rewards")
    return ([name for name, *_ in CAPTIONS] + ([] if noise_stale else _noise_figures(noise_answers))
            + ([] if rewards_stale else [name for name, *_ in STUDY_FIGURES if name.startswith("fig_rewards")]))


def noise_study(tables: Path = FIGURES) -> str:
    """The section on thermal noise, from the answers notebook 08 caches in `tables` (`make paper`)."""
    study, stale = _study(tables, "noise")
    if stale:
        return stale
    text = answers.noise_markdown(study, noise.stop_rule_tables() if study else None)
    return "\n".join([text, *_study_figures("fig_noise", tables, _noise_figures(study))])


def rewards_study(tables: Path = FIGURES) -> str:
    """The section on other rewards, from the answers notebook 09 caches in `tables` (`make paper`)."""
    study, stale = _study(tables, "rewards")
    if stale:
        return stale
    return "\n".join([answers.rewards_markdown(study), *_study_figures("fig_rewards", tables)])


def render(data: Path = results.DATA, tables: Path = FIGURES, cache: Path | None = CACHE) -> str:
    """REPRODUCTION.md's text from data/, the answers the studies cached in `tables`, and the strokes' `cache`."""
    rows = strokes.best_strokes(data, cache=cache)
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
                                     per_pair(index))
    noise_answers, _ = _study(tables, "noise")
    rewards_answers, _ = _study(tables, "rewards")
    return "\n".join([
        "# Reproduction report",
        "",
        "Generated by `python -m biflag.figures.reproduction` (part of `make paper`) from the runs in `data/`;"
        " do not edit by hand.",
        "",
        "## Answers",
        "",
        answers.answers_markdown(report.tally(claims), noise_answers, rewards_answers),
        "## The best run of each body size and scheme",
        "",
        "Simulation units unless stated. Physical units use the paper's mapping: R_f = 1 um, f_max = 10 pN,"
        f" eta = 1e-3 Pa s, so tau = {u.seconds(Params().tau) * 1e3:.2f} ms. Noise levels: kT in units of"
        f" f_max R_f, {temperature(ROOM_KT)} at room temperature.",
        "",
        "Stroke of the best run's best genome from the initial conditions of its training generation, after a"
        " 3000-step transient. Columns:",
        "",
        "- *v fitted*: the paper's analytic policy fitted to the network along its stroke;",
        "- *v optimised*: the analytic policy optimised directly for speed (CMA-ES);",
        "- *v circular*: the circular stroke of equal area, mean l23, minimum l12 and frequency;",
        "- *asym*: the largest symmetry deviation (0 = mirror-symmetric beating).",
        "",
        table(["R_b", "mode", "seed", "frequency", "speed v", "P/P0", "efficiency", "p_bar", "d_power", "d_recov",
               "v fitted", "v optimised", "v circular", "asym"], per_run),
        "## The paper's figures, ours",
        "",
        "Drawn by the notebooks (`make paper`) and copied to `docs/figures/` (PNG). The same data give the same"
        " bytes, so a change in a figure shows in `git diff`.",
        "",
        figures(rows, claims, tables),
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
        table(["R_b", "mode", "runs", "best final", "median final", "within 5 % of best S"], convergence_table(data)),
        "## Cost",
        "",
        cost(index, timing, reproduced(timing["runs"], data) if timing else 0),
        "## Beyond the paper: thermal noise",
        "",
        noise_study(tables),
        "",
        "## Beyond the paper: other rewards",
        "",
        rewards_study(tables),
        "",
    ])


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m biflag.figures.reproduction", allow_abbrev=False,
        description="Write REPRODUCTION.md from the shipped runs in DATA and the answers the notebooks cached in"
                    " --figures (`make paper`), and copy the notebooks' PNGs from there into docs/figures/ beside"
                    " TARGET.")
    parser.add_argument("target", nargs="?", type=Path, default=TARGET, metavar="TARGET",
                        help=f"the report to write (default: {TARGET})")
    parser.add_argument("data", nargs="?", type=Path, default=results.DATA, metavar="DATA",
                        help=f"the shipped data folder (default: {results.DATA})")
    parser.add_argument("--figures", type=Path, default=FIGURES, metavar="DIR",
                        help=f"the notebooks' output folder (default: {FIGURES})")
    parser.add_argument("--cache", type=Path, metavar="DIR",
                        help="where the CMA-ES optima are kept between runs (default: the folder cache in --figures)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Write the report: exit status 0, or 1 with one line on stderr and nothing written."""
    args = _parser().parse_args(argv)
    if not args.data.is_dir():
        print(f"biflag.figures.reproduction: error: {args.data}: no such folder (DATA: the shipped runs)",
              file=sys.stderr)
        return 1
    try:
        text = render(args.data, args.figures, args.cache or args.figures / "cache")
    except (results.TamperedData, results.MissingResult) as exc:
        print(f"biflag.figures.reproduction: error: {' '.join(str(exc).splitlines())}", file=sys.stderr)
        return 1
    publish(args.figures, args.target.parent / PUBLISHED.relative_to(TARGET.parent))  # beside the report it links
    write_atomic(args.target, text)
    print(f"wrote {args.target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
