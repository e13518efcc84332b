"""The training protocol's draws: what each generation's swimmers start from, a pure function of (seed, generation).

Each generation draws fresh initial conditions, shared by its whole population so that
genomes compete on equal terms (paper Sec. 3): the start positions (the paper's shape with
Gaussian jitter) and, with kT > 0, one thermal realization. Training evaluates a generation
in them, and `results` recreates them to re-simulate a shipped genome's recorded fitness.
The protocol's numbers (steps, transient, jitter) are `params`' protocol block.
"""

from __future__ import annotations

import numpy as np

from biflag.params import thermal_kicks
from biflag.runfiles import RunSpec


def generation_start(spec: RunSpec, generation: int) -> np.ndarray:
    """Initial bead positions of a generation: a pure function of (seed, generation)."""
    rng = np.random.default_rng([spec.seed, generation])
    return spec.params.initial_positions(spec.jitter, rng)


def generation_kicks(spec: RunSpec, generation: int, steps: int | None = None) -> np.ndarray | None:
    """The thermal realization a generation shares: (steps, 6) standard normals from (seed, generation).

    None at kT = 0. `steps` defaults to the training window; Philox is counter-based,
    so a longer draw begins with the training one.
    """
    return thermal_kicks([spec.seed, generation], steps or spec.steps) if spec.kT else None
