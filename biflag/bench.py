"""`biflag bench`: the compiled kernel against the plain reference, timed in one run.

(a) kernel: the population call on one thread, ns per swimmer-step, without and with
thermal noise (at room temperature; its cost does not depend on kT); (b) reference:
neat-python's FeedForwardNetwork.activate driving the numpy Euler loop
(`reference.reference_simulate`), on the same genomes and initial shape. Also the time
of one generation's evaluation (population 100, 10^4 steps) on all cores, of a
200 x 200 policy map (what the policy explorer redraws on every slider move), and of
a whole training run on one thread, trained twice in the same process: the fast path
and neat-python's own speciation and phenotypes (`training_costs`), split into the
evaluation and everything else (neat-python's reproduction, speciation, compiling).

The headline networks are the trained ones shipped in data/ with up to 4 hidden
nodes (at R_b = 5 where available). Beside them, "randomly evolved" networks:
neat-python evolves the shipped N config for a few dozen generations under random
fitness, which grows hidden nodes and disables and dangles connections; random
fitness keeps weights unsaturated, the harder case (saturated tanh is skipped).
"""

from __future__ import annotations

import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import neat
import numba
import numpy as np

from biflag._jit import set_threads
from biflag.model import population_integrals
from biflag.params import ROOM_KT, TRAINING_STEPS, Params, thermal_kicks
from biflag.policies import compile_genome, sign_policy
from biflag.reference import evolved_genomes, network_forces, reference_simulate
from biflag.runfiles import RunSpec, load_config


def _best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _ns_per_step(policies: list, params: Params, pos0: np.ndarray, steps: int, repeats: int) -> float:
    """Single-thread population-call time per swimmer-step (with params.kT > 0: one shared thermal realization)."""
    kicks = thermal_kicks([0], steps) if params.kT else None
    population_integrals(policies[:2], params, pos0, 10, threads=1, kicks=kicks)  # compile outside the timing
    seconds = _best_of(lambda: population_integrals(policies, params, pos0, steps, threads=1, kicks=kicks), repeats)
    return seconds / (len(policies) * steps) * 1e9


def trained_genomes(max_hidden: int = 4) -> list[tuple[neat.DefaultGenome, neat.Config, str, float]]:
    """The shipped best genomes of data/ with at most max_hidden hidden nodes: (genome, config, mode, R_b)."""
    from biflag import results
    from biflag.storage import genome_from_dict

    out = []
    for rb, mode in results.available():
        for run in results.runs(rb, mode):
            genome = genome_from_dict(run.best_record)
            if len(genome.nodes) - (2 if mode == "S" else 3) <= max_hidden:
                out.append((genome, load_config(mode), mode, rb))
    return out


def run_bench(kernel_steps: int = 5000, reference_steps: int = 100, repeats: int = 3,
              training_generations: int = 2000) -> dict[str, Any]:
    """Measure and return the figures (seconds and ns per swimmer-step).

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
        ref = sample[:5]
    else:
        headline = policies
        ref = [(g, config, "N") for g in genomes[:5]]
    kernel_ns = _ns_per_step(headline, params, pos0, kernel_steps, repeats)
    thermal_ns = _ns_per_step(headline, replace(params, kT=ROOM_KT), pos0, kernel_steps, repeats)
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
        "random_network_ns_per_step": random_ns,
        "sign_policy_ns_per_step": sign_ns,
        "reference_ns_per_step": reference_ns,
        "ratio": reference_ns / kernel_ns,
        "generation_seconds": generation,
        "generation_threads": threads,
        **training_costs(training_generations),
        "mean_hidden_nodes_random": float(np.mean([len(g.nodes) - 3 for g in genomes])),
        "policy_map_seconds": map_seconds,
    }


def training_costs(generations: int = 2000, seed: int = 11, kT: float = 0.01) -> dict[str, Any]:
    """One training run (R_b = 5, S, population 100, one thread) trained twice: fast (the default)
    and through neat-python's own speciation and phenotypes (`train(fast=False)`, the code
    before biflag 0.5); then, fast, the same run under thermal noise kT ("thermal"). For each:
    the whole run's seconds, and per generation the compiled evaluation (ms, and ns per
    swimmer-step) and everything else (ms). Also whether the first two runs' files are the
    same (they must be)."""
    from biflag import training

    spec = RunSpec(rb=5.0, mode="S", seed=seed, generations=generations)
    out = Path(tempfile.mkdtemp(prefix="biflag-bench-"))
    evaluation = [0.0]

    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return population_integrals(*args, **kwargs)
        finally:
            evaluation[0] += time.perf_counter() - t0

    figures: dict[str, Any] = {"training_generations": generations, "thermal_kT": kT}
    try:
        training.train(replace(spec, generations=2), out / "warm-up", threads=1, progress=False)
        training.population_integrals = timed
        for name, run, fast in (("fast", spec, True), ("stock", spec, False), ("thermal", replace(spec, kT=kT), True)):
            evaluation[0] = 0.0
            t0 = time.perf_counter()
            training.train(run, out / name, threads=1, progress=False, fast=fast)
            total = time.perf_counter() - t0
            figures |= {
                f"{name}_run_seconds": total,
                f"{name}_evaluation_ms": evaluation[0] / generations * 1e3,
                f"{name}_evaluation_ns_per_step": evaluation[0] / (generations * spec.population * spec.steps) * 1e9,
                f"{name}_outside_ms": (total - evaluation[0]) / generations * 1e3,
            }
        same = [(out / n / spec.name / f).read_bytes() for n in ("fast", "stock") for f in ("history.csv",
                                                                                         "best_genome.json")]
        figures["fast_equals_stock"] = same[:2] == same[2:]
    finally:
        training.population_integrals = population_integrals
        shutil.rmtree(out)
    return figures


def format_report(r: dict[str, Any]) -> str:
    return "\n".join(
        [
            f"compiled kernel, 1 thread : {r['kernel_ns_per_step']:8.1f} ns per swimmer-step "
            f"({r['kernel_networks']} networks)",
            f"  with thermal noise      : {r['thermal_ns_per_step']:8.1f} ns per swimmer-step "
            f"({r['thermal_ratio']:.2f} x the noise-free step, same networks, kT = room temperature)",
            f"  randomly evolved nets   : {r['random_network_ns_per_step']:8.1f} ns per swimmer-step "
            f"(mean {r['mean_hidden_nodes_random']:.2f} hidden nodes, unsaturated)",
            f"  analytic sign policy    : {r['sign_policy_ns_per_step']:8.1f} ns per swimmer-step",
            f"reference (neat + numpy)  : {r['reference_ns_per_step']:8.0f} ns per swimmer-step",
            f"ratio reference / kernel  : {r['ratio']:8.0f}",
            f"one generation's evaluation (100 x 10^4 steps, {r['generation_threads']} threads): "
            f"{r['generation_seconds'] * 1e3:.1f} ms",
            f"a training run (R_b = 5, S, {r['training_generations']} generations, 1 thread): "
            f"{r['fast_run_seconds']:.1f} s (neat-python's own speciation and phenotypes: "
            f"{r['stock_run_seconds']:.1f} s, "
            f"{r['stock_run_seconds'] / r['fast_run_seconds']:.2f} x; same run: {r['fast_equals_stock']})",
            f"  per generation: evaluation {r['fast_evaluation_ms']:.1f} ms "
            f"({r['fast_evaluation_ns_per_step']:.1f} ns per swimmer-step), everything else "
            f"{r['fast_outside_ms']:.1f} ms (neat-python's own: {r['stock_outside_ms']:.1f} ms)",
            f"  the same run under thermal noise (kT = {r['thermal_kT']:g}): {r['thermal_run_seconds']:.1f} s, "
            f"evaluation "
            f"{r['thermal_evaluation_ns_per_step']:.1f} ns per swimmer-step",
            f"a 200 x 200 policy map (the explorer's redraw), largest network: {r['policy_map_seconds'] * 1e3:.1f} ms",
        ]
    )
