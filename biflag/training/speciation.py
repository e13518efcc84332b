"""neat-python's speciation with the genome distance compiled: the same species, bit for bit, ~20x faster.

At population 100 neat-python's `DefaultSpeciesSet.speciate` calls the pure-Python
`DefaultGenome.distance` about 1,800 times a generation: the largest cost of training
outside our evaluation. `FastSpeciesSet` runs the same algorithm in one jitted call on
the genes as arrays (each genome's converted once, when first seen):

* the same candidate orders (species in id order, genomes in key order) and the same
  first-minimum choices (`min` keeps the first of equal distances);
* the same distance cache (a pair's distance computed once, in the direction first
  asked: a genome's homologous genes are summed in its own dict order, so d(a, b) and
  d(b, a) may differ in the last bit);
* the same floating-point operations, in the same order, as `DefaultGenome.distance`,
  `DefaultNodeGene.distance` and `DefaultConnectionGene.distance`.

So every genome lands in the same species with the same representative (the tests
check it against neat-python's own on evolved populations, and whole runs byte for
byte). Only the species bookkeeping that follows is neat-python's code, copied.
"""

from __future__ import annotations

import itertools
from typing import Any

import neat
import numpy as np
from neat.math_util import mean, stdev
from neat.species import Species

from biflag._jit import jit, jit_inline


class _Genes:
    """One genome's genes as plain lists, in its dicts' order: node ids, (bias, response, time constant),
    (activation, aggregation) as ids; connection ids, weight, enabled. A gene's id is its key's
    number in `ids` (node keys and connection keys, (in, out) tuples, cannot collide)."""

    __slots__ = ("node_ids", "node_values", "node_kinds", "conn_ids", "weights", "enabled")

    def __init__(self, genome: neat.DefaultGenome, ids: dict[Any, int]) -> None:
        nodes, conns = genome.nodes.values(), genome.connections.values()
        self.node_ids = [ids.setdefault(n.key, len(ids)) for n in nodes]
        self.node_values = [(n.bias, n.response, n.time_constant) for n in nodes]
        self.node_kinds = [(ids.setdefault(("activation", n.activation), len(ids)),
                            ids.setdefault(("aggregation", n.aggregation), len(ids))) for n in nodes]
        self.conn_ids = [ids.setdefault(c.key, len(ids)) for c in conns]
        self.weights = [c.weight for c in conns]
        self.enabled = [c.enabled for c in conns]


def _pack(genes: list[_Genes]) -> tuple[np.ndarray, ...]:
    """All genomes' genes as arrays, with offsets: genome i owns rows off[i]:off[i + 1]."""
    def offsets(field: str) -> np.ndarray:
        return np.cumsum([0] + [len(getattr(g, field)) for g in genes]).astype(np.int64)

    def rows(field: str, dtype: type, width: int = 0) -> np.ndarray:
        flat = np.array(list(itertools.chain.from_iterable(getattr(g, field) for g in genes)), dtype=dtype)
        return flat.reshape(-1, width) if width else flat

    return (offsets("node_ids"), rows("node_ids", np.int64), rows("node_values", float, 3),
            rows("node_kinds", np.int64, 2), offsets("conn_ids"), rows("conn_ids", np.int64),
            rows("weights", float), rows("enabled", np.int64))


@jit_inline
def _matches(ids: np.ndarray, lo_a: int, hi_a: int, lo_b: int, hi_b: int, where: np.ndarray,
             match: np.ndarray) -> int:
    """match[i] = row of b holding the gene of a's row lo_a + i, or -1; returns the number of matches.

    where (one entry per gene id, all -1) is scratch, left as found."""
    for j in range(lo_b, hi_b):
        where[ids[j]] = j
    found = 0
    for i in range(hi_a - lo_a):
        match[i] = where[ids[lo_a + i]]
        found += match[i] >= 0
    for j in range(lo_b, hi_b):
        where[ids[j]] = -1
    return found


@jit_inline
def _distance(genes: tuple, a: int, b: int, disjoint_c: float, weight_c: float, where: np.ndarray,
              match: np.ndarray) -> float:
    """`DefaultGenome.distance(a, b)`, operation for operation."""
    n_off, n_ids, n_val, n_kind, c_off, c_ids, weights, enabled = genes
    node_distance = 0.0
    na, nb = n_off[a + 1] - n_off[a], n_off[b + 1] - n_off[b]
    if na > 0 or nb > 0:
        found = _matches(n_ids, n_off[a], n_off[a + 1], n_off[b], n_off[b + 1], where, match)
        for i in range(na):
            r, s = n_off[a] + i, match[i]
            if s >= 0:
                d = abs(n_val[r, 0] - n_val[s, 0]) + abs(n_val[r, 1] - n_val[s, 1])
                d += abs(n_val[r, 2] - n_val[s, 2])
                if n_kind[r, 0] != n_kind[s, 0]:
                    d += 1.0
                if n_kind[r, 1] != n_kind[s, 1]:
                    d += 1.0
                node_distance += d * weight_c
        node_distance = (node_distance + disjoint_c * (na + nb - 2 * found)) / max(na, nb)
    connection_distance = 0.0
    ca, cb = c_off[a + 1] - c_off[a], c_off[b + 1] - c_off[b]
    if ca > 0 or cb > 0:
        found = _matches(c_ids, c_off[a], c_off[a + 1], c_off[b], c_off[b + 1], where, match)
        for i in range(ca):
            r, s = c_off[a] + i, match[i]
            if s >= 0:
                d = abs(weights[r] - weights[s])
                if enabled[r] != enabled[s]:
                    d += 1.0
                connection_distance += d * weight_c
        connection_distance = (connection_distance + disjoint_c * (ca + cb - 2 * found)) / max(ca, cb)
    return node_distance + connection_distance


@jit_inline
def _cached_distance(genes: tuple, a: int, b: int, disjoint_c: float, weight_c: float, where: np.ndarray,
                     match: np.ndarray, cache: np.ndarray, log: np.ndarray, logged: int) -> tuple[float, int]:
    """neat-python's GenomeDistanceCache: d(a, b) computed once, kept for (a, b) and (b, a); logged if log has room."""
    if np.isnan(cache[a, b]):
        d = _distance(genes, a, b, disjoint_c, weight_c, where, match)
        cache[a, b], cache[b, a] = d, d
        if logged < log.shape[0]:
            log[logged, 0], log[logged, 1], log[logged, 2] = a, b, d
        logged += 1
    return cache[a, b], logged


@jit
def _speciate(genes: tuple, n_ids: int, old_reps: np.ndarray, population: np.ndarray, threshold: float,
              disjoint_c: float, weight_c: float, log_distances: bool) -> tuple:
    """The two loops of `DefaultSpeciesSet.speciate` on genome indices.

    old_reps: the old species' representatives, species in id order; population: the
    genomes in key order; n_ids: the number of gene ids. Returns (reps, assigned, log):
    reps[k] the representative of species k (the old species first, in id order, then
    the new ones in creation order); assigned[i] the species of population[i]; log (if
    log_distances) the distances computed, in order, as rows (a, b, d(a, b)).
    """
    n_off, c_off = genes[0], genes[4]
    g = n_off.shape[0] - 1
    longest = 1
    for i in range(g):
        longest = max(longest, n_off[i + 1] - n_off[i], c_off[i + 1] - c_off[i])
    match = np.empty(longest, dtype=np.int64)
    where = np.full(n_ids, -1, dtype=np.int64)
    cache = np.full((g, g), np.nan)
    log = np.empty(((old_reps.shape[0] + population.shape[0]) * population.shape[0] if log_distances else 0, 3))
    logged = 0

    alive = np.ones(population.shape[0], dtype=np.bool_)
    reps = np.empty(old_reps.shape[0] + population.shape[0], dtype=np.int64)
    assigned = np.full(population.shape[0], -1, dtype=np.int64)
    for s in range(old_reps.shape[0]):
        best, best_i = np.inf, -1
        for i in range(population.shape[0]):
            if alive[i]:
                d, logged = _cached_distance(genes, old_reps[s], population[i], disjoint_c, weight_c, where, match,
                                             cache, log, logged)
                if best_i < 0 or d < best:
                    best, best_i = d, i
        reps[s] = population[best_i]
        assigned[best_i] = s
        alive[best_i] = False

    n_reps = old_reps.shape[0]
    for i in range(population.shape[0]):
        if not alive[i]:
            continue
        best, best_k = np.inf, -1
        for k in range(n_reps):
            d, logged = _cached_distance(genes, reps[k], population[i], disjoint_c, weight_c, where, match, cache,
                                         log, logged)
            if d < threshold and (best_k < 0 or d < best):
                best, best_k = d, k
        if best_k < 0:
            reps[n_reps] = population[i]
            best_k = n_reps
            n_reps += 1
        assigned[i] = best_k
    return reps[:n_reps], assigned, log[:logged]


class FastSpeciesSet(neat.DefaultSpeciesSet):
    """`DefaultSpeciesSet` whose `speciate` runs compiled (see the module docstring); a drop-in replacement.

    Not named in the NEAT config (neat-python would then want a [FastSpeciesSet] section in
    config.ini): `use_fast_speciation` swaps it into a population.
    """

    _genes: dict[int, _Genes] | None = None  # converted genomes by key (not in checkpoints)
    _ids: dict[Any, int] | None = None  # gene ids (see _Genes)

    def speciate(self, config: neat.Config, population: dict[int, neat.DefaultGenome], generation: int) -> None:
        assert isinstance(population, dict)
        sids = sorted(self.species)
        if len(sids) > len(population):  # neat-python fails here (min of no candidates): let it say so
            return super().speciate(config, population, generation)
        genomes = {s.representative.key: s.representative for s in self.species.values()} | population
        known, ids = self._cache()
        self._genes = {k: known.get(k) or _Genes(g, ids) for k, g in genomes.items()}
        index = {k: i for i, k in enumerate(self._genes)}
        keys = list(self._genes)
        gc = config.genome_config
        log_distances = len(population) > 1 and bool(self.reporters.reporters)
        reps, assigned, log = _speciate(
            _pack(list(self._genes.values())), len(ids),
            np.array([index[self.species[s].representative.key] for s in sids], dtype=np.int64),
            np.array([index[k] for k in sorted(population)], dtype=np.int64),
            float(self.species_set_config.compatibility_threshold),
            float(gc.compatibility_disjoint_coefficient), float(gc.compatibility_weight_coefficient), log_distances,
        )
        sid_of = sids + [next(self.indexer) for _ in range(len(reps) - len(sids))]
        new_representatives = {sid: keys[r] for sid, r in zip(sid_of, reps)}
        new_members = {sid: [keys[r]] for sid, r in zip(sid_of, reps)}
        for gid, k in zip(sorted(population), assigned):
            if gid != new_representatives[sid_of[k]]:
                new_members[sid_of[k]].append(gid)

        # From here on neat-python's speciate, as it is.
        self.genome_to_species = {}
        for sid in sorted(new_representatives.keys()):
            rid = new_representatives[sid]
            s = self.species.get(sid)
            if s is None:
                s = Species(sid, generation)
                self.species[sid] = s
            members = new_members[sid]
            for gid in members:
                self.genome_to_species[gid] = sid
            member_dict = {gid: population[gid] for gid in members}
            s.update(population[rid], member_dict)

        if log_distances:  # neat-python's cache holds each distance as d(a, b) and d(b, a) (once if a == b)
            values = [d for a, b, d in log for _ in range(1 if a == b else 2)]
            self.reporters.info(f"Mean genetic distance {mean(values):.3f}, standard deviation {stdev(values):.3f}")

    def _cache(self) -> tuple[dict[int, _Genes], dict[Any, int]]:
        """The genes converted so far (none yet after a swap or unpickling: checkpoints do not carry them)."""
        if self._genes is None:
            self._genes, self._ids = {}, {}
        return self._genes, self._ids

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state["_genes"], state["_ids"] = None, None
        return state


def use_fast_speciation(population: neat.Population, fast: bool = True) -> None:
    """Make population speciate through `FastSpeciesSet` (or, fast False, neat-python's own) from now on.

    Either gives the same species (see the module docstring); the class is swapped on the
    population's species set, which keeps its state.
    """
    population.species.__class__ = FastSpeciesSet if fast else neat.DefaultSpeciesSet
