"""`python -m biflag.reproduction`: write REPRODUCTION.md from data/ (never typed by hand).

For every (R_b, scheme) in data/ the best run's stroke in simulation and physical
units, the analytic policy fitted to it and the analytic policy optimised directly,
the equivalent circular stroke; then the paper's claims side by side with ours, the
convergence of S against N, and what the sweep cost on this machine.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from biflag import results, runfiles
from biflag.analysis import circular, gaits, policy_maps, report
from biflag.metrics import stroke_metrics
from biflag.params import Params, Units
from biflag.runfiles import RunSpec
from biflag.storage import read_json, write_atomic

TARGET = results.DATA.parent / "REPRODUCTION.md"


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"


def strokes(data: Path) -> list[dict]:
    """One row per (R_b, mode) in data/: the best run's stroke and its analytic and circular counterparts."""
    rows, optimised = [], {}
    # S before N: the analytic optimum of each R_b starts from the fit to the S network
    for rb, mode in sorted(results.available(data), key=lambda key: (key[0], key[1] != "S")):
        run = results.best_run(rb, mode, data)
        traj = run.trajectory()
        params = Params(R_b=rb)
        fit = policy_maps.fit_analytic(run.policy(), params, pos0=run.initial_positions())
        if rb not in optimised:
            optimised[rb] = policy_maps.optimise_analytic(params, start=(fit.l_a, fit.l_b, fit.c_a)).speed
        g = gaits.Gait.from_trajectory(traj)
        rows.append({
            "rb": rb, "mode": mode, "seed": run.spec.seed, **stroke_metrics(traj), **gaits.physical(g.metrics),
            "fitted_speed": fit.fitted_speed, "optimised_speed": optimised[rb],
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
    ])


def main(target: Path = TARGET, data: Path = results.DATA) -> int:
    write_atomic(target, render(data))
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main(*map(Path, sys.argv[1:])))
