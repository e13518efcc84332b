"""Policies: maps from arm lengths (l12, l13, l23) to active arm forces (f12, f13, f23).

A policy is flattened into one integer and one float array so that the jitted time
loop, and the population call over many swimmers each with its own network, can
evaluate it without Python objects. Two kinds exist:

* NETWORK: a neat-python feed-forward network, compiled from the `node_evals` that
  neat-python's own `FeedForwardNetwork.create` builds (so node order and the pruning
  of dangling nodes are neat-python's); `active_forces` matches
  `FeedForwardNetwork.activate` to rounding (tested to 1e-12).
* SIGN: the paper's approximate analytic policy (Sec. 4.4) in our sign convention
  (positive = extension): f12 = f13 = -f_max sign(l23 - c_a l12 - l_a),
  f23 = +f_max sign(l12 - l_b).

Network outputs are multiplied by f_max. Mode S has two outputs (f_bf = f12 = f13,
f23), mode N three (f12, f13, f23).

Layout of a NETWORK with n evaluated nodes. Scratch buffer: slots 0..2 hold the inputs
(l12, l13, l23), slot 3 + i node i in evaluation order, slot 3 + n a constant 0.
ints = [n, slot of f12, slot of f13, slot of f23]; floats = [bias(n), response(n),
then row i of a dense lower-triangular weight matrix: 3 + i weights, one per slot
before node i]. Dense rows cost a few multiply-adds of zeros but give every node a
fixed-length loop, with no indirection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import neat
import numpy as np
from neat.activations import tanh_activation
from neat.aggregations import sum_aggregation

from biflag._jit import jit_inline

NETWORK = 0
SIGN = 1
N_INPUTS = 3
OUTPUTS = {"S": 2, "N": 3}


@dataclass(frozen=True, eq=False)
class Policy:
    """A policy flattened to arrays (see the module docstring for the layout)."""

    kind: int
    ints: np.ndarray
    floats: np.ndarray

    @property
    def buffer_size(self) -> int:
        """Scratch slots the evaluation needs: inputs, network nodes and the zero slot."""
        return N_INPUTS + (int(self.ints[0]) if self.kind == NETWORK else 0) + 1


def check_mode(mode: str) -> str:
    if mode not in OUTPUTS:
        raise ValueError(f"unknown mode {mode!r}: use 'S' (symmetric) or 'N' (non-symmetric)")
    return mode


def sign_policy(l_a: float, l_b: float, c_a: float) -> Policy:
    """The paper's analytic policy with thresholds l_a, l_b and slope c_a."""
    values = np.array([l_a, l_b, c_a], dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"sign policy parameters must be finite, got l_a={l_a}, l_b={l_b}, c_a={c_a}")
    return Policy(SIGN, np.zeros(0, dtype=np.int64), values)


def compile_network(net: neat.nn.FeedForwardNetwork, mode: str) -> Policy:
    """Flatten a neat-python FeedForwardNetwork with 3 inputs and the outputs of `mode`."""
    check_mode(mode)
    if len(net.input_nodes) != N_INPUTS or len(net.output_nodes) != OUTPUTS[mode]:
        raise ValueError(
            f"mode {mode} needs {N_INPUTS} inputs and {OUTPUTS[mode]} outputs, "
            f"the network has {len(net.input_nodes)} and {len(net.output_nodes)}"
        )
    slot = {key: i for i, key in enumerate(net.input_nodes)}
    for i, (node, *_rest) in enumerate(net.node_evals):
        slot[node] = N_INPUTS + i
    # An output that no evaluated node computes keeps neat-python's initial value 0.0;
    # a constant-zero slot is then needed: give it the node count (past all nodes) and
    # have the evaluator zero it.
    zero_slot = N_INPUTS + len(net.node_evals)
    outs = [slot.get(key, zero_slot) for key in net.output_nodes]
    arms = outs if mode == "N" else [outs[0], outs[0], outs[1]]

    n = len(net.node_evals)
    bias, response, rows = [], [], []
    for i, (node, act, agg, b, r, links) in enumerate(net.node_evals):
        if act is not tanh_activation or agg is not sum_aggregation:
            raise ValueError(f"node {node}: only tanh activation with sum aggregation is compiled")
        row = np.zeros(N_INPUTS + i)  # node i reads the inputs and the nodes before it
        for key, w in links:
            row[slot[key]] += w
        rows.append(row)
        bias.append(b)
        response.append(r)
    ints = np.array([n, *arms], dtype=np.int64)
    floats = np.concatenate([bias, response, *rows]) if n else np.zeros(0)
    return Policy(NETWORK, ints, floats.astype(float))


def compile_genome(genome: neat.DefaultGenome, config: neat.Config, mode: str) -> Policy:
    """Compile a genome through neat-python's own phenotype construction."""
    return compile_network(neat.nn.FeedForwardNetwork.create(genome, config), mode)


#: Beyond |x| = 20, tanh(x) is exactly +-1.0 in double precision (1 - tanh x ~ 2 e^{-2x}
#: < 2^-54 from x ~ 19.06 on), so returning it directly changes no bit.
_TANH_SATURATED = 20.0


@jit_inline
def _neat_tanh(z: float) -> float:
    """neat-python's tanh activation, tanh(2.5 z) with 2.5 z clamped to [-60, 60].

    Computed as (1 - e)/(1 + e) with e = exp(-2|x|): within 2e-16 of libm's tanh
    and about a third cheaper, in the loop that dominates training.
    """
    x = 2.5 * z
    if x > _TANH_SATURATED:
        return 1.0
    if x < -_TANH_SATURATED:
        return -1.0
    e = math.exp(-2.0 * abs(x))
    t = (1.0 - e) / (1.0 + e)
    return t if x >= 0.0 else -t


@jit_inline
def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@jit_inline
def active_forces(
    kind: int, ints: np.ndarray, i0: int, floats: np.ndarray, f0: int, f_max: float,
    l12: float, l13: float, l23: float, buf: np.ndarray, fa: np.ndarray,
) -> None:
    """Write the active forces (f12, f13, f23) at these arm lengths into fa[0:3].

    The policy's arrays start at ints[i0] and floats[f0] (offsets, not slices, so that
    the population kernel takes no views in its time loop); buf is scratch of at least
    the policy's buffer_size.
    """
    if kind == SIGN:
        f_bf = -f_max * _sign(l23 - floats[f0 + 2] * l12 - floats[f0])
        fa[0] = f_bf
        fa[1] = f_bf
        fa[2] = f_max * _sign(l12 - floats[f0 + 1])
        return
    n = ints[i0]
    buf[0] = l12
    buf[1] = l13
    buf[2] = l23
    buf[N_INPUTS + n] = 0.0
    w = f0 + 2 * n
    for i in range(n):
        s = 0.0
        for j in range(N_INPUTS + i):
            s += buf[j] * floats[w + j]
        w += N_INPUTS + i
        buf[N_INPUTS + i] = _neat_tanh(floats[f0 + i] + floats[f0 + n + i] * s)
    fa[0] = f_max * buf[ints[i0 + 1]]
    fa[1] = f_max * buf[ints[i0 + 2]]
    fa[2] = f_max * buf[ints[i0 + 3]]


@dataclass(frozen=True, eq=False)
class PackedPolicies:
    """Many policies concatenated for the population kernel (policy p owns slices p of each)."""

    kinds: np.ndarray
    ints: np.ndarray
    int_offsets: np.ndarray
    floats: np.ndarray
    float_offsets: np.ndarray
    buffer_size: int


def pack(policies: list[Policy]) -> PackedPolicies:
    """Concatenate policies for one population call."""
    if not policies:
        raise ValueError("no policies to evaluate")
    int_offsets = np.cumsum([0] + [len(p.ints) for p in policies]).astype(np.int64)
    float_offsets = np.cumsum([0] + [len(p.floats) for p in policies]).astype(np.int64)
    return PackedPolicies(
        kinds=np.array([p.kind for p in policies], dtype=np.int64),
        ints=np.concatenate([p.ints for p in policies]).astype(np.int64),
        int_offsets=int_offsets,
        floats=np.concatenate([p.floats for p in policies]).astype(float),
        float_offsets=float_offsets,
        buffer_size=max(p.buffer_size for p in policies),
    )
