"""The training protocol's draws, a pure function of (seed, generation), and the fitness a generation measures.

Each generation draws fresh initial conditions, shared by its whole population so that
genomes compete on equal terms (paper Sec. 3): the start positions (the paper's shape with
Gaussian jitter) and, with kT > 0, thermal realizations: one (the paper's protocol
extended), or K (`RunSpec.realizations`), each with its own start and kicks, the fitness
their mean. A sensed run (the steering task, docs/steering.md) also draws its light
directions: `RunSpec.directions` of them, evenly spaced about the start shape's axis and
rotated by a random offset; each genome swims once toward each from the same start in the
same kicks, and its fitness in a realization is the mean over the directions. Training
evaluates a generation in them, and `results` recreates them to re-simulate a shipped
genome's recorded fitness. The protocol's numbers (steps, transient, jitter) are
`params`' protocol block.
"""

from __future__ import annotations

import math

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


#: Tag of the light directions' random stream ("light" in ASCII).
LIGHT_STREAM = 0x6C_6967_6874


def generation_lights(spec: RunSpec, generation: int, realization: int = 0) -> np.ndarray:
    """The unit vectors toward the light (spec.directions, 2) of a generation's realization, for a sensed run.

    Their angles from the axis of the realization's start shape are psi_j = (u + j) 2 pi / K, j = 0..K-1: evenly
    spaced, rotated by an offset u 2 pi / K, u uniform in [0, 1) from Philox keyed by (LIGHT_STREAM, seed,
    generation), so that the K start angles are the same in every realization and depend only on (seed,
    generation), apart from every other draw.
    """
    u = np.random.Generator(np.random.Philox(np.random.SeedSequence([LIGHT_STREAM, spec.seed, generation]))).random()
    start = generation_start(spec, generation, realization)
    axis = (start[1] + start[2]) / 2 - start[0]
    angles = math.atan2(axis[1], axis[0]) + (u + np.arange(spec.directions)) * (2 * math.pi / spec.directions)
    return np.stack([np.cos(angles), np.sin(angles)], axis=1)


def generation_fitness(policies: list[Policy], spec: RunSpec, generation: int, threads: int | None = None,
                       ) -> np.ndarray:
    """Each policy's fitness (the spec's reward) in a generation's conditions: the mean over its K realizations.

    K = 1 is one population call in the generation's one draw, the arithmetic every shipped
    one-draw run was trained with. For K > 1 the k-th row is the same call in realization k,
    and the fitness is the rows' sum, added in order, over K: the same bits for one policy as for a
    population. A sensed run's call swims the population once per light direction (direction-major),
    and its row is numpy's mean over the directions.
    """
    def one(k: int) -> np.ndarray:
        start, kicks = generation_start(spec, generation, k), generation_kicks(spec, generation, realization=k)
        if spec.sense is None:
            integrals = population_integrals(policies, spec.params, start, spec.steps, threads, kicks=kicks)
            return rewards.fitness(spec.reward, integrals, spec.reward_args)
        lights = generation_lights(spec, generation, k)
        integrals = population_integrals(policies * len(lights), spec.params, start, spec.steps, threads, kicks=kicks,
                                         sensor=spec.sense, light=np.repeat(lights, len(policies), axis=0))
        return rewards.fitness(spec.reward, integrals, spec.reward_args).reshape(len(lights), -1).mean(axis=0)

    if spec.realizations == 1:
        return one(0)
    total = one(0)
    for k in range(1, spec.realizations):  # row after row, as numpy's mean over axis 0 adds a population's rows;
        total = total + one(k)  # its mean of one policy's K values would add them pairwise (K >= 8): other bits
    return total / spec.realizations
