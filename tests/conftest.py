"""Shared fixtures: Agg backend, strict floating point, a seeded rng, evolved genomes, shipped runs."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import matplotlib
import neat
import numpy as np
import pytest

from biflag.data import results
from biflag.model.reference import evolved_genomes
from biflag.training.runfiles import RunSpec
from biflag.training.trainer import train

matplotlib.use("Agg")


def wait_until(condition: Callable[[], bool], what: str, timeout: float = 300.0) -> None:
    """Poll condition every 0.1 s; fail the test, naming what never happened, after timeout seconds (a deadline
    against a hang, not a speed bound: generous for a loaded machine)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"{what} did not happen within {timeout:g} s")
        time.sleep(0.1)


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
