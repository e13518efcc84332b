"""The lane state: every number the time loop touches, one column (lane) per swimmer.

The kernel advances up to 16 swimmers side by side, swimmer l in column l of one 2D
array, and every loop runs over lanes innermost so that LLVM vectorizes it. This
module alone knows which row holds what. The rows are laid out in the order of
`BLOCKS`, each block as many rows as it declares:

    X1, Y1, X2, Y2, X3, Y3         bead positions (bead 1 is the body, as in the paper)
    FAILED                         step at which the lane stopped (velocities or thermal displacements not finite); -1
    L12, L13, L23                  arm lengths: the policy's inputs 0..2
    SENSED + 0..1                  a sensor's inputs (`biflag.model.sensors`): the policy's inputs 3..4
    LIGHT_X, LIGHT_Y               the task's environment: the unit vector d toward the light (what a sensor reads)
    F12, F13, F23                  active arm forces: the policy's outputs
    ACC                            scratch row of the network's weighted sums
    POWER, DIPOLE                  running sums over the steps of sum_i F_i . v_i and of the force dipole p
    TAPERED_POWER, TAPERED_DIPOLE  running sums of the power and of p weighted by the window's taper
    TAPERED_SHIFT                  running sum of the body's x displacement per step, weighted likewise
    X1_BEFORE                      x1 at the start of the step (for TAPERED_SHIFT)
    OVERLAP_STEPS                  under thermal noise: steps that began with two beads overlapping
    DEEPEST_OVERLAP                under thermal noise: the largest R_i + R_j - r_ij met at a step's start (0: none)
    NODES, NODES + 1, ...          the network's nodes, as many rows as the group's largest network

Everything is one array: with several, LLVM would need more run-time aliasing checks
than it allows and would not vectorize the loop. For the same reason a lane loop writes few
rows (about ten at most): what a step computes and needs no more, the mobility and its Cholesky
factor under noise among it, stays in registers.
"""

from __future__ import annotations

import numpy as np

from biflag._jit import jit_inline

#: (first row's name, rows) of each block, in the state's order; NODES is last and as long as the networks need.
BLOCKS = (
    ("X1", 6), ("FAILED", 1), ("L12", 3), ("SENSED", 2), ("LIGHT_X", 2), ("F12", 3), ("ACC", 1), ("POWER", 1), ("DIPOLE", 1),
    ("TAPERED_POWER", 1), ("TAPERED_DIPOLE", 1), ("TAPERED_SHIFT", 1), ("X1_BEFORE", 1),
    ("OVERLAP_STEPS", 1), ("DEEPEST_OVERLAP", 1), ("NODES", 0),
)

#: The first row of each block.
FIRST_ROW = {name: int(row) for (name, _), row in zip(BLOCKS, np.cumsum([0] + [size for _, size in BLOCKS]))}

X1 = FIRST_ROW["X1"]
Y1, X2, Y2, X3, Y3 = range(X1 + 1, X1 + 6)
FAILED = FIRST_ROW["FAILED"]
L12 = FIRST_ROW["L12"]
L13, L23 = L12 + 1, L12 + 2
SENSED = FIRST_ROW["SENSED"]
LIGHT_X = FIRST_ROW["LIGHT_X"]
LIGHT_Y = LIGHT_X + 1
F12 = FIRST_ROW["F12"]
F13, F23 = F12 + 1, F12 + 2
ACC = FIRST_ROW["ACC"]
POWER, DIPOLE = FIRST_ROW["POWER"], FIRST_ROW["DIPOLE"]
TAPERED_POWER, TAPERED_DIPOLE = FIRST_ROW["TAPERED_POWER"], FIRST_ROW["TAPERED_DIPOLE"]
TAPERED_SHIFT, X1_BEFORE = FIRST_ROW["TAPERED_SHIFT"], FIRST_ROW["X1_BEFORE"]
OVERLAP_STEPS, DEEPEST_OVERLAP = FIRST_ROW["OVERLAP_STEPS"], FIRST_ROW["DEEPEST_OVERLAP"]
NODES = FIRST_ROW["NODES"]

#: A lane's network slots 0..INPUT_SLOTS - 1 are the inputs, the rows L12.. (the sensed rows follow the arm
#: lengths'), slot INPUT_SLOTS + i is node i.
INPUT_SLOTS = dict(BLOCKS)["L12"] + dict(BLOCKS)["SENSED"]


@jit_inline
def slot_row(slot: int) -> int:
    """Row of a lane's network slot: the inputs are the arm-length and sensed rows, node i is row NODES + i."""
    return L12 + slot if slot < INPUT_SLOTS else NODES + slot - INPUT_SLOTS


@jit_inline
def new_state(pos: np.ndarray, light: np.ndarray, members: np.ndarray, n_nodes: int) -> np.ndarray:
    """Lane state of the swimmers pos[members[l]] (pos: (swimmers, 3, 2)) in the light light[members[l]]
    (light: (swimmers, 2)), alive, sums at zero."""
    S = np.zeros((NODES + n_nodes, members.shape[0]))
    for l in range(members.shape[0]):
        S[LIGHT_X, l] = light[members[l], 0]
        S[LIGHT_Y, l] = light[members[l], 1]
        for b in range(3):
            S[X1 + 2 * b, l] = pos[members[l], b, 0]
            S[Y1 + 2 * b, l] = pos[members[l], b, 1]
        S[X1_BEFORE, l] = S[X1, l]
        S[FAILED, l] = -1.0
    return S


@jit_inline
def store_positions(S: np.ndarray, l: int, pos: np.ndarray, p: int) -> None:
    """Copy lane l's bead positions into pos[p] (3, 2)."""
    for b in range(3):
        pos[p, b, 0] = S[X1 + 2 * b, l]
        pos[p, b, 1] = S[Y1 + 2 * b, l]
