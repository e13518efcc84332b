"""Benchmarks: `make bench` (`biflag bench`, under a minute) and `make bench-training` (whole training runs).

`run_bench`, the kernel: the population call on one thread, ns per swimmer-step, without
and with thermal noise (at room temperature; its cost does not depend on kT) and their
ratio (issue 23's goal: at most THERMAL_RATIO_GOAL); the same networks given the `direction`
sensor (each output also linked to its two inputs), each swimmer in its own light, and the
ratio to the unsensed step (issue 36's goal: at most SENSED_RATIO_GOAL); neat-python's
FeedForwardNetwork.activate driving the numpy Euler loop (`reference.reference_simulate`)
on the same genomes and initial shape; one generation's evaluation (population 100, 10^4
steps) on all cores; a 200 x 200 policy map (what the policy explorer redraws on every
slider move).

`training_costs`, whole training runs on one thread (R_b = 5, S): the fast path, neat-python's
own speciation and phenotypes (`train(fast=False)`, whose files must be the same), and the
fast path under thermal noise; each split per generation into the evaluation and everything
else (neat-python's reproduction, speciation, compiling). The evaluation is the time spent in
`model.population_integrals`, read from a profiled run (cProfile: nothing in training is
replaced); the whole run's time from an unprofiled one, since the profiler slows the pure
Python of neat-python several-fold.

The headline networks are the trained ones shipped in data/ with up to 4 hidden
nodes (at R_b = 5 where available). Beside them, "randomly evolved" networks:
neat-python evolves the shipped N config for a few dozen generations under random
fitness, which grows hidden nodes and disables and dangles connections; random
fitness keeps weights unsaturated, the harder case (saturated tanh is skipped).

`python -m biflag.bench [--training [--generations N]] [--json]` prints either.
"""

from __future__ import annotations

import argparse
import copy
import cProfile
import json
import pstats
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import neat
import numba
import numpy as np

from biflag._jit import set_threads
from biflag.model import sensors
from biflag.model.kernel import population_integrals
from biflag.model.params import ROOM_KT, TRAINING_STEPS, Params, thermal_kicks
from biflag.model.policies import N_INPUTS, Policy, compile_genome, load_config, sign_policy
from biflag.model.reference import evolved_genomes, network_forces, reference_simulate
from biflag.training.runfiles import RunSpec

#: Issue 23's goal for the cost of thermal noise: the noisy step at most this many times the noise-free one.
THERMAL_RATIO_GOAL = 2.5

#: Issue 36's goal for the cost of sensing: the sensed step at most this many times the unsensed one.
SENSED_RATIO_GOAL = 1.3

#: The sensor the bench times.
SENSOR = "direction"


def _best_of(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _ns_per_step(
    policies: list, params: Params, pos0: np.ndarray, steps: int, repeats: int, sensor: str | None = None
) -> float:
    """Single-thread population-call time per swimmer-step (with params.kT > 0: one shared thermal realization;
    with a sensor, the swimmers' lights evenly spaced over the circle)."""
    kicks = thermal_kicks([0], steps) if params.kT else None
    angles = 2 * np.pi * np.arange(len(policies)) / len(policies)
    light = np.column_stack([np.cos(angles), np.sin(angles)]) if sensor else None

    def call(n: int, steps: int) -> None:
        population_integrals(policies[:n], params, pos0, steps, threads=1, kicks=kicks, sensor=sensor,
                             light=None if light is None else light[:n])

    call(2, 10)  # compile outside the timing
    seconds = _best_of(lambda: call(len(policies), steps), repeats)
    return seconds / (len(policies) * steps) * 1e9


def sensed_policy(genome: neat.DefaultGenome, mode: str, weight: float = 0.5) -> Policy:
    """The genome's network given the bench's sensor: a copy with each output also linked to the sensor's inputs."""
    config = load_config(mode, inputs=sensors.inputs(SENSOR))
    gc = config.genome_config
    sensed = copy.deepcopy(genome)
    for key in gc.input_keys[N_INPUTS:]:
        for out in gc.output_keys:
            sensed.add_connection(gc, key, out, weight, True, innovation=0)  # an innovation no run reads
    return compile_genome(sensed, config, mode)


def trained_genomes(max_hidden: int = 4) -> list[tuple[neat.DefaultGenome, neat.Config, str, float]]:
    """The shipped best genomes of data/ with at most max_hidden hidden nodes: (genome, config, mode, R_b)."""
    from biflag.data import results
    from biflag.storage import genome_from_dict

    out = []
    for rb, mode in results.available():
        for run in results.runs(rb, mode):
            genome = genome_from_dict(run.best_record)
            if len(genome.nodes) - (2 if mode == "S" else 3) <= max_hidden:
                out.append((genome, load_config(mode), mode, rb))
    return out


def run_bench(kernel_steps: int = 5000, reference_steps: int = 100, repeats: int = 3) -> dict[str, Any]:
    """Measure and return the kernel's figures (seconds and ns per swimmer-step).

    The headline kernel figure is on the trained networks shipped in data/ (the
    typical evolved network: those of R_b = 5, simulated at R_b = 5); the randomly
    evolved ones are reported beside it.
    """
    params = Params(R_b=5.0)
    pos0 = params.initial_positions()
    genomes, config = evolved_genomes("N")
    genomes = [g for g in genomes if len(g.nodes) - 3 <= 4][:100]
    policies = [compile_genome(g, config, "N") for g in genomes]
    n = len(policies)
    random_ns = _ns_per_step(policies, params, pos0, kernel_steps, repeats)
    sign_ns = _ns_per_step([sign_policy(-5.0, 8.0, 1.5)] * n, params, pos0, kernel_steps, repeats)

    trained = trained_genomes()
    if trained:
        sample = [(g, c, m) for g, c, m, rb in trained if rb == 5.0] or [(g, c, m) for g, c, m, _ in trained]
        headline = [compile_genome(g, c, m) for g, c, m in sample] * 4
        sensed = [sensed_policy(g, m) for g, _, m in sample] * 4
        ref = sample[:5]
    else:
        headline = policies
        sensed = [sensed_policy(g, "N") for g in genomes]
        ref = [(g, config, "N") for g in genomes[:5]]
    kernel_ns = _ns_per_step(headline, params, pos0, kernel_steps, repeats)
    thermal_ns = _ns_per_step(headline, replace(params, kT=ROOM_KT), pos0, kernel_steps, repeats)
    sensed_ns = _ns_per_step(sensed, params, pos0, kernel_steps, repeats, sensor=SENSOR)
    nets = [(neat.nn.FeedForwardNetwork.create(g, c), m) for g, c, m in ref]
    reference = _best_of(
        lambda: [reference_simulate(network_forces(net, m, params.f_max), params, pos0, reference_steps)
                 for net, m in nets],
        1,
    )
    reference_ns = reference / (len(nets) * reference_steps) * 1e9

    from biflag.analysis.policy_maps import policy_map

    largest = max(policies, key=lambda p: p.n_nodes)
    policy_map(largest, params, n=10)  # compile outside the timing
    map_seconds = _best_of(lambda: policy_map(largest, params, n=200), repeats)

    threads = numba.config.NUMBA_NUM_THREADS
    set_threads(threads)
    # a generation of the randomly evolved (unsaturated) networks: the pessimistic case
    generation = _best_of(
        lambda: population_integrals(policies, params, pos0, TRAINING_STEPS, threads=threads), repeats)
    return {
        "kernel_ns_per_step": kernel_ns,
        "kernel_networks": "trained (data/)" if trained else "randomly evolved",
        "thermal_ns_per_step": thermal_ns,
        "thermal_ratio": thermal_ns / kernel_ns,
        "thermal_ratio_goal": THERMAL_RATIO_GOAL,
        "sensed_ns_per_step": sensed_ns,
        "sensed_ratio": sensed_ns / kernel_ns,
        "sensed_ratio_goal": SENSED_RATIO_GOAL,
        "random_network_ns_per_step": random_ns,
        "sign_policy_ns_per_step": sign_ns,
        "reference_ns_per_step": reference_ns,
        "ratio": reference_ns / kernel_ns,
        "generation_seconds": generation,
        "generation_threads": threads,
        "mean_hidden_nodes_random": float(np.mean([len(g.nodes) - 3 for g in genomes])),
        "policy_map_seconds": map_seconds,
    }


def _evaluation_seconds(profile: cProfile.Profile) -> float:
    """The time a profiled call spent inside `population_integrals` (the compiled kernel and its set-up)."""
    code = population_integrals.__code__
    key = (code.co_filename, code.co_firstlineno, code.co_name)
    stats = pstats.Stats(profile).stats  # {(file, line, name): (calls, primitive calls, own, cumulative, callers)}
    if key not in stats:
        raise LookupError("the profiled call never called model.population_integrals, so its evaluation is not timed")
    return stats[key][3]


def training_costs(generations: int = RunSpec.generations, seed: int = 11, kT: float = 0.01) -> dict[str, Any]:
    """One training run (R_b = 5, S, population 100, one thread) trained as "fast" (the default), "stock"
    (neat-python's own speciation and phenotypes, `train(fast=False)`, the code before biflag 0.5) and
    "thermal" (fast, under thermal noise kT). For each: the whole run's seconds, and per generation the
    evaluation (ms, and ns per swimmer-step) and everything else (ms); also whether the fast and stock
    runs' files are the same (they must be).

    The evaluation is timed in a profiled second run of fast and of thermal, right after the first; stock
    evaluates the very same populations through the same calls (its files are fast's), so it is given
    fast's evaluation. On a machine whose load changes between the two runs, the split is off by that much.
    """
    from biflag.training import trainer

    spec = RunSpec(rb=5.0, mode="S", seed=seed, generations=generations)
    thermal = replace(spec, kT=kT)
    runs = {"fast": (spec, True), "stock": (spec, False), "thermal": (thermal, True)}
    swimmer_steps = generations * spec.population * spec.steps
    out = Path(tempfile.mkdtemp(prefix="biflag-bench-"))
    figures: dict[str, Any] = {"training_generations": generations, "thermal_kT": kT}
    try:
        for n, run in enumerate((spec, thermal)):  # compile (without and with noise) outside the timings
            trainer.train(replace(run, generations=2), out / f"warm-up-{n}", threads=1, progress=False)
        for name, (run, fast) in runs.items():
            t0 = time.perf_counter()
            trainer.train(run, out / name, threads=1, progress=False, fast=fast)
            figures[f"{name}_run_seconds"] = time.perf_counter() - t0
            if fast:  # profiled right after, so that both runs see the same load on the machine
                profile = cProfile.Profile()
                profile.runcall(trainer.train, run, out / f"{name}-profiled", threads=1, progress=False)
                figures[f"{name}_evaluation_seconds"] = _evaluation_seconds(profile)
        figures["stock_evaluation_seconds"] = figures["fast_evaluation_seconds"]
        for name in runs:
            evaluation = figures.pop(f"{name}_evaluation_seconds")
            figures |= {
                f"{name}_evaluation_ms": evaluation / generations * 1e3,
                f"{name}_evaluation_ns_per_step": evaluation / swimmer_steps * 1e9,
                f"{name}_outside_ms": (figures[f"{name}_run_seconds"] - evaluation) / generations * 1e3,
            }
        same = [(out / n / spec.name / f).read_bytes() for n in ("fast", "stock")
                for f in ("history.csv", "best_genome.json")]
        figures["fast_equals_stock"] = same[:2] == same[2:]
    finally:
        shutil.rmtree(out)
    return figures


def format_report(r: dict[str, Any]) -> str:
    """`run_bench`'s figures, one per line."""
    met = "met" if r["thermal_ratio"] <= r["thermal_ratio_goal"] else "NOT met"
    sensed_met = "met" if r["sensed_ratio"] <= r["sensed_ratio_goal"] else "NOT met"
    return "\n".join(
        [
            f"compiled kernel, 1 thread : {r['kernel_ns_per_step']:8.1f} ns per swimmer-step "
            f"({r['kernel_networks']} networks)",
            f"  with thermal noise      : {r['thermal_ns_per_step']:8.1f} ns per swimmer-step "
            f"(same networks, kT = room temperature)",
            f"  noisy / noise-free      : {r['thermal_ratio']:8.2f} (goal: at most {r['thermal_ratio_goal']:g}, {met})",
            f"  sensing the light       : {r['sensed_ns_per_step']:8.1f} ns per swimmer-step "
            f"(same networks, each output also reading the {SENSOR} sensor's two inputs)",
            f"  sensed / unsensed       : {r['sensed_ratio']:8.2f} (goal: at most {r['sensed_ratio_goal']:g}, "
            f"{sensed_met})",
            f"  randomly evolved nets   : {r['random_network_ns_per_step']:8.1f} ns per swimmer-step "
            f"(mean {r['mean_hidden_nodes_random']:.2f} hidden nodes, unsaturated)",
            f"  analytic sign policy    : {r['sign_policy_ns_per_step']:8.1f} ns per swimmer-step",
            f"reference (neat + numpy)  : {r['reference_ns_per_step']:8.0f} ns per swimmer-step",
            f"ratio reference / kernel  : {r['ratio']:8.0f}",
            f"one generation's evaluation (100 x 10^4 steps, {r['generation_threads']} threads): "
            f"{r['generation_seconds'] * 1e3:.1f} ms",
            f"a 200 x 200 policy map (the explorer's redraw), largest network: {r['policy_map_seconds'] * 1e3:.1f} ms",
        ]
    )


def format_training(r: dict[str, Any]) -> str:
    """`training_costs`' figures, one per line."""
    return "\n".join(
        [
            f"a training run (R_b = 5, S, {r['training_generations']} generations, 1 thread): "
            f"{r['fast_run_seconds']:.1f} s (neat-python's own speciation and phenotypes: "
            f"{r['stock_run_seconds']:.1f} s, {r['stock_run_seconds'] / r['fast_run_seconds']:.2f} x; "
            f"same run: {r['fast_equals_stock']})",
            f"  per generation: evaluation {r['fast_evaluation_ms']:.1f} ms "
            f"({r['fast_evaluation_ns_per_step']:.1f} ns per swimmer-step), everything else "
            f"{r['fast_outside_ms']:.1f} ms (neat-python's own: {r['stock_outside_ms']:.1f} ms)",
            f"  the same run under thermal noise (kT = {r['thermal_kT']:g}): {r['thermal_run_seconds']:.1f} s, "
            f"evaluation {r['thermal_evaluation_ns_per_step']:.1f} ns per swimmer-step, everything else "
            f"{r['thermal_outside_ms']:.1f} ms per generation",
        ]
    )


def main(argv: list[str] | None = None) -> int:
    """`python -m biflag.bench`: the kernel's figures, or with --training the training runs'."""
    parser = argparse.ArgumentParser(prog="python -m biflag.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--training", action="store_true", help="time whole training runs instead (minutes)")
    parser.add_argument("--generations", type=int,
                        help=f"generations per training run (with --training; default {RunSpec.generations})")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.generations is not None and not args.training:
        parser.error("--generations needs --training")
    generations = RunSpec.generations if args.generations is None else args.generations
    if generations < 2:
        parser.error("--generations must be at least 2")
    report = training_costs(generations) if args.training else run_bench()
    print(json.dumps(report) if args.json else (format_training if args.training else format_report)(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
