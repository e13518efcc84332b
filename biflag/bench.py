"""`biflag bench`: the compiled kernel against the plain reference, timed in one run.

(a) kernel: the population call on one thread, ns per swimmer-step; (b) reference:
neat-python's FeedForwardNetwork.activate driving the numpy Euler loop
(`reference.reference_simulate`), on the same genomes and initial shape. Also the time
of one generation's evaluation (population 100, 10^4 steps) on all cores, and of one
whole training generation (evaluation plus neat-python's reproduction).

The genomes are "typically evolved": neat-python evolves the shipped N config for a
few dozen generations under random fitness, which grows hidden nodes, disables and
dangles connections; networks with up to 4 hidden nodes are kept. Random fitness
keeps weights unsaturated, the harder case for the kernel (saturated tanh is skipped).
"""

from __future__ import annotations

import random
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import neat
import numba
import numpy as np

from biflag._jit import set_threads
from biflag.model import population_displacements
from biflag.params import Params
from biflag.policies import compile_genome, sign_policy
from biflag.reference import network_forces, reference_simulate


def evolved_genomes(mode: str, generations: int = 40, seed: int = 7) -> tuple[list[neat.DefaultGenome], neat.Config]:
    """Genomes after NEAT generations under random fitness: hidden nodes, disabled and dangling links."""
    from biflag.training import load_config

    config = load_config(mode)
    pop = neat.Population(config, seed=seed)
    fit = random.Random(seed)

    def assign(genomes, _config):
        for _, g in genomes:
            g.fitness = fit.random()

    for _ in range(generations):
        pop.run(assign, 1)
    return list(pop.population.values()), config


def _best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def run_bench(kernel_steps: int = 5000, reference_steps: int = 100, repeats: int = 3) -> dict[str, Any]:
    """Measure and return the figures (seconds and ns per swimmer-step)."""
    params = Params(R_b=5.0)
    pos0 = params.initial_positions()
    genomes, config = evolved_genomes("N")
    genomes = [g for g in genomes if len(g.nodes) - 3 <= 4][:100]
    policies = [compile_genome(g, config, "N") for g in genomes]
    n = len(policies)

    population_displacements(policies[:2], params, pos0, 10, threads=1)  # compile outside the timing
    kernel = _best_of(lambda: population_displacements(policies, params, pos0, kernel_steps, threads=1), repeats)
    sign = [sign_policy(-5.0, 8.0, 1.5)] * n
    sign_time = _best_of(lambda: population_displacements(sign, params, pos0, kernel_steps, threads=1), repeats)
    ref_genomes = genomes[:5]
    nets = [neat.nn.FeedForwardNetwork.create(g, config) for g in ref_genomes]
    reference = _best_of(
        lambda: [reference_simulate(network_forces(net, "N", params.f_max), params, pos0, reference_steps) for net in nets],
        1,
    )

    threads = numba.config.NUMBA_NUM_THREADS
    set_threads(threads)
    generation = _best_of(lambda: population_displacements(policies, params, pos0, 10_000, threads=threads), repeats)
    kernel_ns = kernel / (n * kernel_steps) * 1e9
    reference_ns = reference / (len(nets) * reference_steps) * 1e9
    return {
        "kernel_ns_per_step": kernel_ns,
        "sign_policy_ns_per_step": sign_time / (n * kernel_steps) * 1e9,
        "reference_ns_per_step": reference_ns,
        "ratio": reference_ns / kernel_ns,
        "generation_seconds": generation,
        "generation_threads": threads,
        "training_generation_seconds": _training_generation_seconds(),
        "networks": n,
        "mean_hidden_nodes": float(np.mean([len(g.nodes) - 3 for g in genomes])),
    }


def _training_generation_seconds(generations: int = 20) -> float:
    """Mean wall time of a training generation (evaluation + reproduction), R_b = 5, mode N."""
    from biflag.training import RunSpec, train

    out = Path(tempfile.mkdtemp(prefix="biflag-bench-"))
    try:
        train(RunSpec(rb=5.0, mode="N", seed=0, generations=2), out, progress=False)  # warm up
        t0 = time.perf_counter()
        train(RunSpec(rb=5.0, mode="N", seed=1, generations=generations), out, progress=False,
              checkpoint_every=generations)
        return (time.perf_counter() - t0) / generations
    finally:
        shutil.rmtree(out)


def format_report(r: dict[str, Any]) -> str:
    return "\n".join(
        [
            f"compiled kernel, 1 thread : {r['kernel_ns_per_step']:8.1f} ns per swimmer-step "
            f"({r['networks']} evolved N networks, mean {r['mean_hidden_nodes']:.2f} hidden nodes)",
            f"  analytic sign policy    : {r['sign_policy_ns_per_step']:8.1f} ns per swimmer-step",
            f"reference (neat + numpy)  : {r['reference_ns_per_step']:8.0f} ns per swimmer-step",
            f"ratio reference / kernel  : {r['ratio']:8.0f}",
            f"one generation's evaluation (100 x 10^4 steps, {r['generation_threads']} threads): "
            f"{r['generation_seconds'] * 1e3:.1f} ms",
            f"one training generation (evaluation + reproduction): {r['training_generation_seconds'] * 1e3:.1f} ms",
        ]
    )
