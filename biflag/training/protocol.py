"""The training protocol's draws, a pure function of (seed, generation), and the fitness a generation measures.

Each generation draws fresh initial conditions, shared by its whole population so that
genomes compete on equal terms (paper Sec. 3): the start positions (the paper's shape with
Gaussian jitter) and, with kT > 0, thermal realizations: one (the paper's protocol
extended), or K (`RunSpec.realizations`), each with its own start and kicks, the fitness
their mean. Training evaluates a generation in them, and `results` recreates them to
re-simulate a shipped genome's recorded fitness. The protocol's numbers (steps,
transient, jitter) are `params`' protocol block.
"""

from __future__ import annotations

import numpy as np

from biflag.model import rewards
from biflag.model.kernel import population_integrals
from biflag.model.params import thermal_kicks
from biflag.model.policies import Policy
from biflag.training.runfiles import RunSpec


def _entropy(spec: RunSpec, generation: int, realization: int) -> list[int]:
    """The seeds of a generation's realization: (seed, generation) for the first, as one-draw runs always had;
    (seed, generation, k) for the k-th of K."""
    return [spec.seed, generation, *([realization] if realization else [])]


def generation_start(spec: RunSpec, generation: int, realization: int = 0) -> np.ndarray:
    """Initial bead positions of a generation's realization: a pure function of (seed, generation, realization)."""
    rng = np.random.default_rng(_entropy(spec, generation, realization))
    return spec.params.initial_positions(spec.jitter, rng)


def generation_kicks(spec: RunSpec, generation: int, steps: int | None = None,
                     realization: int = 0) -> np.ndarray | None:
    """A thermal realization of a generation: (steps, 6) standard normals from (seed, generation, realization).

    None at kT = 0. `steps` defaults to the training window; Philox is counter-based,
    so a longer draw begins with the training one.
    """
    return thermal_kicks(_entropy(spec, generation, realization), steps or spec.steps) if spec.kT else None


def generation_fitness(policies: list[Policy], spec: RunSpec, generation: int, threads: int | None = None,
                       ) -> np.ndarray:
    """Each policy's fitness (the spec's reward) in a generation's conditions: the mean over its K realizations.

    K = 1 is one population call in the generation's one draw, the arithmetic every shipped
    one-draw run was trained with. For K > 1 the k-th row is the same call in realization k,
    and the fitness is numpy's mean over the K rows.
    """
    def one(k: int) -> np.ndarray:
        integrals = population_integrals(policies, spec.params, generation_start(spec, generation, k), spec.steps,
                                         threads, kicks=generation_kicks(spec, generation, realization=k))
        return rewards.fitness(spec.reward, integrals, spec.reward_args)

    if spec.realizations == 1:
        return one(0)
    return np.mean([one(k) for k in range(spec.realizations)], axis=0)
