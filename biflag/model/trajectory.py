"""A recorded stroke: what the time loop hands to metrics, analysis and plotting (plain numpy)."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from biflag.model.params import Params

#: Bead pairs of the arms 12, 13, 23 (0-based bead indices: 0 is the body, bead 1 of the paper).
ARMS = np.array([[0, 1], [0, 2], [1, 2]], dtype=np.int64)


@dataclass(frozen=True)
class Trajectory:
    """A simulated stroke: state at every step n = 0..steps (positions) or n = 0..steps-1 (the rest)."""

    params: Params
    positions: np.ndarray  # (steps + 1, 3, 2)
    velocities: np.ndarray  # (steps, 3, 2) deterministic velocities M F, from positions[n]
    forces: np.ndarray  # (steps, 3, 2) total bead forces F_i
    active: np.ndarray  # (steps, 3) active arm forces f12, f13, f23

    @property
    def steps(self) -> int:
        return len(self.velocities)

    @property
    def time(self) -> np.ndarray:
        """Times of positions[n]."""
        return np.arange(self.steps + 1) * self.params.dt

    @functools.cached_property
    def arm_lengths(self) -> np.ndarray:
        """l12, l13, l23 at every recorded position, shape (steps + 1, 3) (computed once: metrics read it often)."""
        d = self.positions[:, ARMS[:, 0]] - self.positions[:, ARMS[:, 1]]
        return np.linalg.norm(d, axis=-1)
