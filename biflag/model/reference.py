"""Slow, obvious reference implementations the compiled kernels are checked against.

`reference_simulate` is the time loop written the plain way: neat-python's own
`FeedForwardNetwork.activate` (or the analytic sign policy) for the active forces,
the full 3D numpy mobility matrix, an Euler step, and a sensor's inputs from angles
(`REFERENCE_SENSORS`). The tests compare the jitted
kernel with it, and `biflag bench` times both, on `evolved_genomes`: networks with
hidden nodes and disabled and dangling links, the structure a compiler can get wrong.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable

import neat
import numpy as np

from biflag.model.hydro import mobility_matrix
from biflag.model.params import Params
from biflag.model.policies import load_config
from biflag.model.trajectory import ARMS


def direction_inputs(pos: np.ndarray, light: np.ndarray) -> list[float]:
    """(cos psi, sin psi) of the sensor `direction`, psi = (d's polar angle) - (the axis (r2 + r3)/2 - r1's);
    (0, 0) for a swimmer without an axis, a = 0, which senses no direction."""
    axis = (pos[1] + pos[2]) / 2 - pos[0]
    if not axis.any():
        return [0.0, 0.0]
    psi = math.atan2(light[1], light[0]) - math.atan2(axis[1], axis[0])
    return [math.cos(psi), math.sin(psi)]


#: Each sensor's inputs from the bead positions (3, 2) and the light direction d (2,), written from its definition.
REFERENCE_SENSORS: dict[str, Callable[[np.ndarray, np.ndarray], list[float]]] = {"direction": direction_inputs}


def sign_forces(l_a: float, l_b: float, c_a: float, f_max: float) -> Callable[[np.ndarray], np.ndarray]:
    """The analytic policy as a function of (l12, l13, l23) (and whatever is sensed after them, which it ignores)."""

    def forces(l: np.ndarray) -> np.ndarray:
        f_bf = -f_max * np.sign(l[2] - c_a * l[0] - l_a)
        return np.array([f_bf, f_bf, f_max * np.sign(l[0] - l_b)])

    return forces


def network_forces(net, mode: str, f_max: float) -> Callable[[np.ndarray], np.ndarray]:
    """Active forces from a neat-python FeedForwardNetwork of its inputs (mode S: outputs f_bf, f23)."""

    def forces(l: np.ndarray) -> np.ndarray:
        out = net.activate(list(l))
        return f_max * np.array(out if mode == "N" else [out[0], out[0], out[1]])

    return forces


def reference_forces(pos: np.ndarray, fa: np.ndarray, params: Params) -> np.ndarray:
    """Bead forces (3, 2): clipped active plus restoring arm forces along the arms."""
    F = np.zeros((3, 2))
    for a, (i, j) in enumerate(ARMS):
        r = pos[i] - pos[j]
        l = np.linalg.norm(r)
        l_min, l_max = params.arm_limits[a]
        f = np.clip(fa[a], -params.f_max, params.f_max)
        if l < l_min:
            f += -params.k * (l - l_min)
        elif l > l_max:
            f += -params.k * (l - l_max)
        F[i] += f * r / l
        F[j] -= f * r / l
    return F


def reference_simulate(
    forces: Callable[[np.ndarray], np.ndarray], params: Params, pos0: np.ndarray, steps: int,
    sensor: str | None = None, light: np.ndarray | None = None,
) -> np.ndarray:
    """Positions (steps + 1, 3, 2) of the Euler loop under the active-force function of the arm lengths, then the
    inputs of `sensor` in the light direction `light` (2,)."""
    pos = np.array(pos0, dtype=float)
    out = [pos.copy()]
    for _ in range(steps):
        l = np.linalg.norm(pos[ARMS[:, 0]] - pos[ARMS[:, 1]], axis=1)
        if sensor is not None:
            l = np.concatenate([l, REFERENCE_SENSORS[sensor](pos, light)])
        F = reference_forces(pos, forces(l), params)
        v = mobility_matrix(pos, params.radii, params.eta) @ np.column_stack([F, np.zeros(3)]).ravel()
        pos = pos + params.dt * v.reshape(3, 3)[:, :2]
        out.append(pos.copy())
    return np.array(out)


def evolved_genomes(
    mode: str, generations: int = 40, seed: int = 7, inputs: int | None = None
) -> tuple[list[neat.DefaultGenome], neat.Config]:
    """Genomes after NEAT generations under random fitness: hidden nodes, disabled and dangling links (inputs: the
    networks', if not the packaged config's 3)."""
    config = load_config(mode, inputs=inputs)
    pop = neat.Population(config, seed=seed)
    fit = random.Random(seed)

    def assign(genomes, _config):
        for _, g in genomes:
            g.fitness = fit.random()

    for _ in range(generations):
        pop.run(assign, 1)
    return list(pop.population.values()), config
