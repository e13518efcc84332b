"""Sensors: what a policy senses beside its own arm lengths (docs/steering.md).

A sensor is one function of the bead positions and the task's environment (today: the
unit vector d toward the light, rows LIGHT_X, LIGHT_Y of the lane state), registered by
name. Its inputs fill the network's slots 3, 4, ... (rows SENSED + 0, 1, ... of
`biflag.model.lanes`), after l12, l13, l23, at every step before the network is evaluated.
A sensor is written as a loop over lanes, like every step of the kernel, so that it
vectorizes. To add one:

    @jit_inline
    def _my_sensor(S: np.ndarray) -> None:
        \"\"\"What it senses, and why.\"\"\"
        for l in range(S.shape[1]):
            S[lanes.SENSED, l] = ...  # from rows X1..Y3, LIGHT_X, LIGHT_Y of lane l

    MY_SENSOR = register("my-sensor", inputs=1, code=2)

and add its branch to `lane_sense` (numba calls no function from a table without
recompiling in every process). More inputs than lanes.INPUT_SLOTS - 3 need a longer
SENSED block.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from biflag._jit import jit, jit_inline
from biflag.model import lanes
from biflag.model.policies import N_INPUTS, check_mode


@dataclass(frozen=True)
class Sensor:
    """A registered sensor: its name, its branch in `lane_sense` and how many network inputs it adds."""

    name: str
    code: int
    inputs: int


#: Every sensor by name; `register` adds to it.
SENSORS: dict[str, Sensor] = {}

#: `lane_sense`'s code for no sensor.
NO_SENSOR = 0


def register(name: str, inputs: int, code: int) -> int:
    """Register the sensor `name` adding `inputs` network inputs, evaluated by `lane_sense`'s branch `code`."""
    if not 0 < inputs <= lanes.INPUT_SLOTS - N_INPUTS or code in {NO_SENSOR, *(s.code for s in SENSORS.values())}:
        raise ValueError(f"sensor {name!r}: {inputs} inputs (at most {lanes.INPUT_SLOTS - N_INPUTS}), code {code}")
    SENSORS[name] = Sensor(name, code, inputs)
    return code


@jit_inline
def _direction(S: np.ndarray) -> None:
    """(cos psi, sin psi), psi the signed angle, counterclockwise positive, from the axis a = (r2 + r3)/2 - r1 to d.

    cos psi = a . d / |a|, sin psi = (a x d) / |a| for a unit d: instantaneous, as an eyespot is. A swimmer with
    no axis, a = 0 (its flagella spread in one line through the body: reached without noise), senses no
    direction: (0, 0).
    """
    for l in range(S.shape[1]):
        ax = (S[lanes.X2, l] + S[lanes.X3, l]) / 2 - S[lanes.X1, l]
        ay = (S[lanes.Y2, l] + S[lanes.Y3, l]) / 2 - S[lanes.Y1, l]
        dx, dy = S[lanes.LIGHT_X, l], S[lanes.LIGHT_Y, l]
        norm2 = ax * ax + ay * ay
        inverse = 1.0 / math.sqrt(norm2) if norm2 > 0.0 else 0.0
        S[lanes.SENSED, l] = (ax * dx + ay * dy) * inverse
        S[lanes.SENSED + 1, l] = (ax * dy - ay * dx) * inverse


DIRECTION = register("direction", inputs=2, code=1)


@jit_inline
def lane_sense(S: np.ndarray, code: int) -> None:
    """The inputs of sensor `code` (NO_SENSOR: none) of every lane of S, into rows SENSED.."""
    if code == DIRECTION:
        _direction(S)


def sensor(name: str | None) -> Sensor | None:
    """The sensor `name` (None: no sensor); ValueError naming the sensors otherwise."""
    if name is not None and name not in SENSORS:
        raise ValueError(f"unknown sensor {name!r}: choose from {', '.join(sorted(SENSORS))}")
    return None if name is None else SENSORS[name]


def inputs(name: str | None) -> int:
    """A network's inputs with sensor `name` (None: none): the three arm lengths and the sensor's."""
    s = sensor(name)
    return N_INPUTS + (s.inputs if s else 0)


def check(name: str | None, mode: str) -> Sensor | None:
    """The sensor `name` for a swimmer of `mode`; ValueError, in one line, for mode S, which cannot steer."""
    s = sensor(name)
    if s is not None and check_mode(mode) == "S":
        raise ValueError(f"sensor {name!r} needs mode N: mode S cannot turn, its f12 = f13 and its mirror symmetry "
                         "forbid any net rotation")
    return s


def unit_light(light: np.ndarray, swimmers: int) -> np.ndarray:
    """The light directions d (swimmers, 2), from one (2,) for all or one per swimmer; ValueError unless unit."""
    light = np.asarray(light, dtype=float)
    if light.shape not in {(2,), (swimmers, 2)}:
        raise ValueError(f"light must be one unit vector (2,) or one per swimmer ({swimmers}, 2), got {light.shape}")
    d = np.array(np.broadcast_to(light, (swimmers, 2)))
    if not np.all(np.abs(np.hypot(d[:, 0], d[:, 1]) - 1.0) <= 1e-12):
        raise ValueError("the light directions d must be unit vectors")
    return d


@jit
def _sensed(code: int, pos: np.ndarray, light: np.ndarray, out: np.ndarray) -> None:
    S = lanes.new_state(pos, light, np.arange(pos.shape[0]), 0)
    lane_sense(S, code)
    out[:] = S[lanes.SENSED : lanes.SENSED + out.shape[0]]


def sensed(name: str, pos: np.ndarray, light: np.ndarray) -> np.ndarray:
    """The inputs (n, sensor's inputs) sensor `name` gives swimmers pos (n, 3, 2) in the light (2,) or (n, 2):
    exactly what the time loop feeds the network."""
    s = sensor(name)
    pos = np.ascontiguousarray(pos, dtype=float)
    out = np.empty((s.inputs, len(pos)))
    _sensed(s.code, pos, unit_light(light, len(pos)), out)
    return out.T
