"""Policies: maps from arm lengths (l12, l13, l23), and a sensor's inputs, to active arm forces (f12, f13, f23).

A policy is flattened into one integer and one float array so that the jitted time
loop, and the population call over many swimmers each with its own network, can
evaluate it without Python objects. Two kinds exist:

* NETWORK: a neat-python feed-forward network, compiled from the `node_evals` that
  neat-python's own `FeedForwardNetwork.create` builds (so node order and the pruning
  of dangling nodes are neat-python's); `forces_at` matches
  `FeedForwardNetwork.activate` to rounding (tested to 1e-12).
* SIGN: the paper's approximate analytic policy (Sec. 4.4) in our sign convention
  (positive = extension): f12 = f13 = -f_max sign(l23 - c_a l12 - l_a),
  f23 = +f_max sign(l12 - l_b).

Network outputs are multiplied by f_max. Mode S has two outputs (f_bf = f12 = f13,
f23), mode N three (f12, f13, f23).

Layout of a NETWORK with k inputs and n evaluated nodes: slots 0..k-1 are the inputs
(l12, l13, l23, then a sensor's, `biflag.model.sensors`: k = 3 unsensed), slot k + i
is node i in evaluation order, slot k + n stands for an output that no node computes
(neat-python leaves it 0). ints = [n, slot of f12, slot of f13, slot of f23, k];
floats = [bias(n), response(n), then row i of a dense lower-triangular weight matrix:
k + i weights, one per slot before node i]. Dense rows give every node of every lane
the same layout, whatever its links. In the lanes every network has
`lanes.INPUT_SLOTS` input slots (`lane_policies` moves its nodes' slots up): an
unsensed network's weights on the sensed slots are zero, and are skipped.

Evaluation is by *lanes* (`biflag.model.lanes`): w independent evaluations side by side,
lane l in column l of the lane state, each lane with its own policy (the swimmers of
a population) or all with the same one (the points of a policy map). Every loop runs
over lanes innermost, so LLVM vectorizes it (SIMD across swimmers); `lane_policies`
spreads the packed policies over lanes, `lane_forces` evaluates them. An output slot is read
through one-hot selects rather than a per-lane gather, which would defeat the
vectorizer. Lane arithmetic is the scalar arithmetic, operation for operation:
results do not depend on how swimmers are grouped into lanes.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import NamedTuple

import neat
import numpy as np
from neat.activations import tanh_activation
from neat.aggregations import sum_aggregation
from neat.graphs import feed_forward_layers
from neat.nn import FeedForwardNetwork

from biflag._jit import jit, jit_inline
from biflag.model import lanes
from biflag.model._exp import exp_nonpositive

NETWORK = 0
SIGN = 1
#: The inputs of an unsensed network: l12, l13, l23.
N_INPUTS = 3
OUTPUTS = {"S": 2, "N": 3}


@dataclass(frozen=True, eq=False)
class Policy:
    """A policy flattened to arrays (see the module docstring for the layout)."""

    kind: int
    ints: np.ndarray
    floats: np.ndarray

    @property
    def n_nodes(self) -> int:
        """Evaluated network nodes (0 for the sign policy)."""
        return int(self.ints[0]) if self.kind == NETWORK else 0

    @property
    def inputs(self) -> int:
        """The network's inputs: the arm lengths and a sensor's (the sign policy reads only the arm lengths)."""
        return int(self.ints[4]) if self.kind == NETWORK else N_INPUTS


def check_mode(mode: str) -> str:
    """mode itself if it is one of OUTPUTS' (S or N); ValueError naming it otherwise (a list, say)."""
    if not isinstance(mode, str) or mode not in OUTPUTS:
        raise ValueError(f"unknown mode {mode!r}: use 'S' (symmetric) or 'N' (non-symmetric)")
    return mode


def load_config(mode: str, population: int = 100, path: Path | None = None, inputs: int | None = None) -> neat.Config:
    """The NEAT config of mode S or N (the packaged one, or a run's own `path`), with the population size set.

    inputs: the networks' inputs, if not the file's (3 + a sensor's; the saved config then says num_inputs).
    """
    path = path or files("biflag") / "configs" / f"neat_{check_mode(mode)}.ini"
    config = neat.Config(
        neat.DefaultGenome, neat.DefaultReproduction, neat.DefaultSpeciesSet, neat.DefaultStagnation, str(path)
    )
    config.pop_size = population
    if inputs is not None:
        _check_inputs(inputs)
        gc = config.genome_config
        gc.num_inputs, gc.input_keys = inputs, [-i - 1 for i in range(inputs)]  # as neat-python derives them
    return config


def _check_inputs(inputs: int) -> None:
    if not N_INPUTS <= inputs <= lanes.INPUT_SLOTS:
        raise ValueError(f"a network has {N_INPUTS} to {lanes.INPUT_SLOTS} inputs (the arm lengths and a sensor's), "
                         f"not {inputs}")


def sign_policy(l_a: float, l_b: float, c_a: float) -> Policy:
    """The paper's analytic policy with thresholds l_a, l_b and slope c_a."""
    values = np.array([l_a, l_b, c_a], dtype=float)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"sign policy parameters must be finite, got l_a={l_a}, l_b={l_b}, c_a={c_a}")
    return Policy(SIGN, np.zeros(0, dtype=np.int64), values)


def compile_network(net: neat.nn.FeedForwardNetwork, mode: str, inputs: int = N_INPUTS) -> Policy:
    """Flatten a neat-python FeedForwardNetwork with `inputs` inputs and the outputs of `mode`."""
    check_mode(mode)
    _check_inputs(inputs)
    if len(net.input_nodes) != inputs or len(net.output_nodes) != OUTPUTS[mode]:
        raise ValueError(
            f"mode {mode} needs {inputs} inputs and {OUTPUTS[mode]} outputs, "
            f"the network has {len(net.input_nodes)} and {len(net.output_nodes)}"
        )
    slot = {key: i for i, key in enumerate(net.input_nodes)}
    for i, (node, *_rest) in enumerate(net.node_evals):
        slot[node] = inputs + i
    # An output that no evaluated node computes keeps neat-python's initial value 0.0:
    # it gets the slot past all nodes, which the evaluator reads as zero.
    zero_slot = inputs + len(net.node_evals)
    outs = [slot.get(key, zero_slot) for key in net.output_nodes]
    arms = outs if mode == "N" else [outs[0], outs[0], outs[1]]

    n = len(net.node_evals)
    bias, response, rows = [], [], []
    for i, (node, act, agg, b, r, links) in enumerate(net.node_evals):
        if act is not tanh_activation or agg is not sum_aggregation:
            raise ValueError(f"node {node}: only tanh activation with sum aggregation is compiled")
        row = [0.0] * (inputs + i)  # node i reads the inputs and the nodes before it
        for key, w in links:
            row[slot[key]] += w
        rows.extend(row)
        bias.append(b)
        response.append(r)
    ints = np.array([n, *arms, inputs], dtype=np.int64)
    return Policy(NETWORK, ints, np.array(bias + response + rows, dtype=float))


def compile_genome(genome: neat.DefaultGenome, config: neat.Config, mode: str) -> Policy:
    """Compile a genome through neat-python's own phenotype construction."""
    return compile_network(neat.nn.FeedForwardNetwork.create(genome, config), mode, config.genome_config.num_inputs)


Layers = tuple[list[set[int]], set[int]]  # what neat-python's feed_forward_layers returns


def phenotype(genome: neat.DefaultGenome, config: neat.Config, layers: dict[tuple, Layers]) -> FeedForwardNetwork:
    """neat-python's `FeedForwardNetwork.create(genome, config)`: the same network, built faster.

    The same steps, with neat-python's own `feed_forward_layers` (whose sets fix the node
    order), except that its result is looked up in `layers` first, by the expressed
    connections in order (a child mostly keeps its parent's topology), and is added there;
    and each node's inputs are gathered in one pass over the connections, not one per node.
    """
    gc = config.genome_config
    connections = [cg.key for cg in genome.connections.values() if cg.enabled]
    topology = tuple(connections)
    if topology not in layers:
        layers[topology] = feed_forward_layers(gc.input_keys, gc.output_keys, connections)
    node_layers, required = layers[topology]
    usable = required.union(gc.input_keys)
    inputs: dict[int, list[tuple[int, float]]] = {}
    for inode, onode in connections:
        if inode in usable:
            inputs.setdefault(onode, []).append((inode, genome.connections[inode, onode].weight))
    node_evals = []
    for layer in node_layers:
        for node in layer:
            ng = genome.nodes[node]
            node_evals.append((node, gc.activation_defs.get(ng.activation),
                               gc.aggregation_function_defs.get(ng.aggregation), ng.bias, ng.response,
                               inputs.get(node, [])))
    return FeedForwardNetwork(gc.input_keys, gc.output_keys, node_evals)


class GenomeCompiler:
    """Compiles a NEAT run's genomes, generation after generation, into exactly `compile_genome`'s policies.

    It reuses the policy of a genome that lives on from the generation before (elites; a
    genome never changes once made) and the layers of every topology seen (`phenotype`;
    forgotten every MAX_TOPOLOGIES, to bound the memory).
    """

    MAX_TOPOLOGIES = 5000

    def __init__(self, config: neat.Config, mode: str) -> None:
        self.config, self.mode = config, check_mode(mode)
        self._policies: dict[int, Policy] = {}
        self._layers: dict[tuple, Layers] = {}

    def __call__(self, genomes: list[neat.DefaultGenome]) -> list[Policy]:
        if len(self._layers) > self.MAX_TOPOLOGIES:
            self._layers.clear()
        known, self._policies = self._policies, {}
        for g in genomes:
            policy = known.get(g.key)
            self._policies[g.key] = policy or compile_network(phenotype(g, self.config, self._layers), self.mode,
                                                              self.config.genome_config.num_inputs)
        return [self._policies[g.key] for g in genomes]


def passive() -> Policy:
    """No active force at all: a network without nodes, whose outputs keep neat-python's 0.0."""
    return Policy(NETWORK, np.array([0, N_INPUTS, N_INPUTS, N_INPUTS, N_INPUTS], dtype=np.int64), np.zeros(0))



class PackedPolicies(NamedTuple):
    """Many policies concatenated for one kernel call (policy p owns slices p of ints and floats)."""

    kinds: np.ndarray
    ints: np.ndarray
    int_offsets: np.ndarray
    floats: np.ndarray
    float_offsets: np.ndarray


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
    )


class LanePolicies(NamedTuple):
    """The policies of a group of lanes, as `lane_forces` reads them (`lane_policies` builds it).

    n is the most nodes of any lane; bias and response are (n, w) and the dense weight
    rows (sum of I + i, w; I = lanes.INPUT_SLOTS, the lanes' slots), zero-padded for lanes
    with fewer nodes or inputs (a padded node computes tanh(0) and feeds nothing); outputs
    (3 (I + n), w) are the one-hot weights
    picking each force's slot. sign (4, w) holds, in rows IS_SIGN, L_A, L_B, C_A, 1 for a
    SIGN lane and its parameters (one array, not four: each array the lane loops read
    costs LLVM a run-time aliasing check). links row i < n lists (count first) the slots node i reads in
    any lane, row n + a the slots force a may come from.
    """

    n: int
    bias: np.ndarray
    response: np.ndarray
    weights: np.ndarray
    outputs: np.ndarray
    sign: np.ndarray
    links: np.ndarray


#: Rows of LanePolicies.sign.
IS_SIGN, L_A, L_B, C_A = range(4)


@jit_inline
def lane_policies(packed: PackedPolicies, members: np.ndarray) -> LanePolicies:
    """Spread packed policies over lanes: lane l evaluates policy members[l].

    A policy's slot j of its k inputs and m nodes is the lanes' slot j if j < k (an input),
    else j - k + I (a node). Only the links some lane uses are added: for finite values a weight that is zero in
    every lane adds exactly +-0 to a sum that starts at +0, changing no bit. (A NaN node
    read through a weight of exactly 0 is not propagated; a NaN bias, response or weight
    is.)
    """
    kinds, ints, int_off, floats, float_off = packed
    w = members.shape[0]
    n = 0
    for l in range(w):
        p = members[l]
        if kinds[p] == NETWORK:
            n = max(n, ints[int_off[p]])
    bias = np.zeros((max(n, 1), w))
    response = np.zeros((max(n, 1), w))
    slots = lanes.INPUT_SLOTS
    weights = np.zeros((max(n * slots + n * (n - 1) // 2, 1), w))
    outputs = np.zeros((3 * (slots + n), w))
    sign = np.zeros((4, w))
    for l in range(w):
        p = members[l]
        i0, f0 = int_off[p], float_off[p]
        if kinds[p] == SIGN:
            sign[IS_SIGN, l] = 1.0
            sign[L_A, l], sign[L_B, l], sign[C_A, l] = floats[f0], floats[f0 + 1], floats[f0 + 2]
            continue
        m, k = ints[i0], ints[i0 + 4]
        for i in range(m):
            bias[i, l] = floats[f0 + i]
            response[i, l] = floats[f0 + m + i]
        src, dst = f0 + 2 * m, 0
        for i in range(m):
            for j in range(k + i):
                weights[dst + (j if j < k else j - k + slots), l] = floats[src + j]
            src += k + i
            dst += slots + i
        for a in range(3):
            slot = ints[i0 + 1 + a]
            if slot < k + m:  # else: an output no node computes, neat-python's 0.0
                outputs[a * (slots + n) + (slot if slot < k else slot - k + slots), l] = 1.0
    links = np.zeros((n + 3, slots + n + 1), dtype=np.int64)
    r = 0
    for i in range(n + 3):
        node = i < n
        for j in range(slots + i if node else slots + n):
            used = False
            for l in range(w):
                used |= (weights[r + j, l] if node else outputs[(i - n) * (slots + n) + j, l]) != 0.0
            if used:
                links[i, 0] += 1
                links[i, links[i, 0]] = j
        if node:
            r += slots + i
    return LanePolicies(n, bias, response, weights, outputs, sign, links)


#: Beyond |x| = 20, tanh(x) is exactly +-1.0 in double precision (1 - tanh x ~ 2 e^{-2x}
#: < 2^-54 from x ~ 19.06 on), so skipping exp there changes no bit.
_TANH_SATURATED = 20.0


@jit_inline
def _neat_node_lanes(S: np.ndarray, bias: np.ndarray, response: np.ndarray, i: int) -> None:
    """Node i of every lane from its weighted sum in the scratch row: tanh_activation(bias + response sum).

    neat-python's tanh activation is tanh(2.5 z) with 2.5 z clamped to [-60, 60];
    computed as (1 - e)/(1 + e) with e = exp(-2|x|): within 2e-16 of libm's tanh and
    about a third cheaper. The exp is glibc's, written out (`biflag.model._exp`) so that
    this loop vectorizes; it is skipped (e = 0) where tanh is saturated.
    """
    w = S.shape[1]
    for l in range(w):  # comparisons written so that a NaN stays NaN
        x = 2.5 * (bias[i, l] + response[i, l] * S[lanes.ACC, l])
        ax = abs(x)
        e = 0.0 if ax >= _TANH_SATURATED else exp_nonpositive(-2.0 * ax)
        t = (1.0 - e) / (1.0 + e)
        S[lanes.NODES + i, l] = t if x >= 0.0 else -t


@jit_inline
def _sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@jit_inline
def _weighted_sum(S: np.ndarray, links: np.ndarray, row: int, weights: np.ndarray, first: int) -> None:
    """Scratch row = sum over the slots j in links[row] of (slot j) * weights[first + j], per lane."""
    w = S.shape[1]
    for l in range(w):
        S[lanes.ACC, l] = 0.0
    for k in range(links[row, 0]):
        j = links[row, 1 + k]
        src = lanes.slot_row(j)
        for l in range(w):
            S[lanes.ACC, l] += S[src, l] * weights[first + j, l]


@jit_inline
def lane_forces(S: np.ndarray, net: LanePolicies, f_max: float) -> None:
    """Active forces of every lane at the inputs in rows L12.. (arm lengths, sensed) of S, into rows F12..F23.

    net is what `lane_policies` returns; S has NODES + net.n rows or more.
    """
    n, outputs, links, sign = net.n, net.outputs, net.links, net.sign
    w = S.shape[1]
    first = 0
    for i in range(n):
        _weighted_sum(S, links, i, net.weights, first)
        _neat_node_lanes(S, net.bias, net.response, i)
        first += lanes.INPUT_SLOTS + i
    for a in range(3):  # force = f_max * (the lane's output slot), picked by selects
        for l in range(w):
            S[lanes.ACC, l] = 0.0
        for k in range(links[n + a, 0]):
            j = links[n + a, 1 + k]
            src = lanes.slot_row(j)
            for l in range(w):
                picked = outputs[a * (lanes.INPUT_SLOTS + n) + j, l] != 0.0
                S[lanes.ACC, l] = S[src, l] if picked else S[lanes.ACC, l]
        for l in range(w):
            S[lanes.F12 + a, l] = f_max * S[lanes.ACC, l]
    for l in range(w):
        is_sign = sign[IS_SIGN, l] != 0.0
        f_bf = -f_max * _sign(S[lanes.L23, l] - sign[C_A, l] * S[lanes.L12, l] - sign[L_A, l])
        f_ff = f_max * _sign(S[lanes.L12, l] - sign[L_B, l])
        S[lanes.F12, l] = f_bf if is_sign else S[lanes.F12, l]
        S[lanes.F13, l] = f_bf if is_sign else S[lanes.F13, l]
        S[lanes.F23, l] = f_ff if is_sign else S[lanes.F23, l]


@jit
def _forces_kernel(packed: PackedPolicies, f_max: float, inputs: np.ndarray, out: np.ndarray) -> None:
    w = inputs.shape[0]
    net = lane_policies(packed, np.zeros(w, dtype=np.int64))
    S = np.zeros((lanes.NODES + net.n, w))
    S[lanes.L12 : lanes.L12 + inputs.shape[1]] = inputs.T
    lane_forces(S, net, f_max)
    out[:] = S[lanes.F12 : lanes.F23 + 1].T


def forces_at(policy: Policy, f_max: float, inputs: np.ndarray) -> np.ndarray:
    """Active forces (..., 3) (f12, f13, f23) of a policy at its inputs (..., policy.inputs): the arm lengths, then
    a sensor's. Exactly what the time loop uses."""
    inputs = np.asarray(inputs, dtype=float)
    if inputs.shape[-1:] != (policy.inputs,):
        raise ValueError(f"the policy reads {policy.inputs} inputs, got an array of shape {inputs.shape}")
    flat = np.ascontiguousarray(inputs.reshape(-1, policy.inputs))
    out = np.empty((len(flat), 3))
    _forces_kernel(pack([policy]), f_max, flat, out)
    return out.reshape(inputs.shape[:-1] + (3,))
