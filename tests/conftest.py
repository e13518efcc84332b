"""Shared fixtures: Agg backend, strict floating point, a seeded rng, evolved genomes."""

from __future__ import annotations

import matplotlib
import neat
import numpy as np
import pytest

from biflag.reference import evolved_genomes

matplotlib.use("Agg")


@pytest.fixture(autouse=True)
def _strict_floats():
    old = np.seterr(all="raise", under="ignore")
    yield
    np.seterr(**old)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


@pytest.fixture(scope="session")
def evolved() -> dict[str, tuple[list[neat.DefaultGenome], neat.Config]]:
    """Per mode, 100 randomly evolved genomes and their config."""
    return {mode: evolved_genomes(mode, 40, seed=7) for mode in ("S", "N")}
