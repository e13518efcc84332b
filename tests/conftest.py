"""Shared fixtures: Agg backend, strict floating point, a seeded rng, evolved genomes, shipped runs."""

from __future__ import annotations

from pathlib import Path

import matplotlib
import neat
import numpy as np
import pytest

from biflag import results
from biflag.reference import evolved_genomes
from biflag.runfiles import RunSpec
from biflag.training import train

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


@pytest.fixture(scope="session")
def shipped(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A data folder with two trained R_b = 5 S runs shipped (and an unfinished N run left out)."""
    runs, data = tmp_path_factory.mktemp("runs"), tmp_path_factory.mktemp("data")
    for seed in (0, 1):
        train(RunSpec(rb=5.0, mode="S", seed=seed, generations=40, population=60, steps=3000), runs, progress=False)
    train(RunSpec(rb=5.0, mode="N", seed=0, generations=2, population=20, steps=300), runs, progress=False,
          checkpoint_every=1)
    (runs / "rb5_N_seed0" / "metadata.json").unlink()  # an unfinished run is not shipped
    results.ship(runs, data)
    return data
