"""Shared fixtures: Agg backend, strict floating point, a seeded rng, evolved genomes."""

from __future__ import annotations

import random

import matplotlib
import neat
import numpy as np
import pytest

matplotlib.use("Agg")


@pytest.fixture(autouse=True)
def _strict_floats():
    old = np.seterr(all="raise", under="ignore")
    yield
    np.seterr(**old)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


def _evolve_randomly(mode: str, generations: int, seed: int) -> tuple[list[neat.DefaultGenome], neat.Config]:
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


@pytest.fixture(scope="session")
def evolved() -> dict[str, tuple[list[neat.DefaultGenome], neat.Config]]:
    """Per mode, 100 randomly evolved genomes and their config."""
    return {mode: _evolve_randomly(mode, 40, seed=7) for mode in ("S", "N")}
