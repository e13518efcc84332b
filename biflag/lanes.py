"""The lane state: every number the time loop touches, one column (lane) per swimmer.

The kernel advances up to 16 swimmers side by side, swimmer l in column l of one 2D
array, and every loop runs over lanes innermost so that LLVM vectorizes it. This
module alone knows which row holds what:

    X1, Y1, X2, Y2, X3, Y3   bead positions (bead 1 is the body, as in the paper)
    FAILED                   step at which the lane stopped (velocities not finite, or beads collided); -1 while alive
    COLLIDED                 step at which two beads touched under thermal noise; -1 if never
    L12, L13, L23            arm lengths: the policy's inputs
    F12, F13, F23            active arm forces: the policy's outputs
    ACC                      scratch row of the network's weighted sums
    POWER, DIPOLE            running sums over the steps of sum_i F_i . v_i and of the force dipole p
    TAPERED_POWER, _DIPOLE   running sums of the power and of p weighted by the window's taper
    TAPERED_SHIFT            running sum of the body's x displacement per step, weighted likewise
    X1_BEFORE                x1 at the start of the step (for TAPERED_SHIFT)
    KICK + 0..5              thermal displacement of this step (x1, y1, x2, y2, x3, y3), when kT > 0
    MOBILITY + 0..20         the in-plane 6 x 6 mobility's lower triangle (`tri`), then its Cholesky factor
    NODES, NODES + 1, ...    the network's nodes, as many rows as the group's largest network

Everything is one array: with several, LLVM would need more run-time aliasing checks
than it allows and would not vectorize the loop.
"""

from __future__ import annotations

import numpy as np

from biflag._jit import jit_inline

X1, Y1, X2, Y2, X3, Y3 = range(6)
FAILED = 6
L12, L13, L23 = 7, 8, 9
F12, F13, F23 = 10, 11, 12
ACC = 13
POWER, DIPOLE = 14, 15
KICK = 16
MOBILITY = 22
COLLIDED = 43
TAPERED_POWER, TAPERED_DIPOLE, TAPERED_SHIFT = 44, 45, 46
X1_BEFORE = 47
NODES = 48

#: Network slots 0..2 are the inputs (l12, l13, l23), slot 3 + i is node i.
_INPUT_SLOTS = 3


@jit_inline
def slot_row(slot: int) -> int:
    """Row of a network slot: the inputs are the arm-length rows, node i is row NODES + i."""
    return L12 + slot if slot < _INPUT_SLOTS else NODES + slot - _INPUT_SLOTS


@jit_inline
def tri(i: int, j: int) -> int:
    """Row of entry (i, j), j <= i, of the lower triangle of a 6 x 6 matrix stored from row MOBILITY."""
    return MOBILITY + i * (i + 1) // 2 + j


@jit_inline
def new_state(pos: np.ndarray, members: np.ndarray, n_nodes: int) -> np.ndarray:
    """Lane state of the swimmers pos[members[l]] (pos: (swimmers, 3, 2)), alive, sums at zero."""
    S = np.zeros((NODES + n_nodes, members.shape[0]))
    for l in range(members.shape[0]):
        for b in range(3):
            S[X1 + 2 * b, l] = pos[members[l], b, 0]
            S[Y1 + 2 * b, l] = pos[members[l], b, 1]
        S[X1_BEFORE, l] = S[X1, l]
        S[FAILED, l] = -1.0
        S[COLLIDED, l] = -1.0
    return S


@jit_inline
def store_positions(S: np.ndarray, l: int, pos: np.ndarray, p: int) -> None:
    """Copy lane l's bead positions into pos[p] (3, 2)."""
    for b in range(3):
        pos[p, b, 0] = S[X1 + 2 * b, l]
        pos[p, b, 1] = S[Y1 + 2 * b, l]
