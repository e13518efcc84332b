"""One NEAT training run: neat-python's algorithm, our compiled evaluation, resumable files.

neat-python does the evolution (Population, reproduction, speciation, stagnation);
this module only evaluates a generation through the compiled population call and
keeps the run's files (their schema: `biflag.runfiles`). Protocol (paper Sec. 3):
each generation draws fresh initial conditions (Gaussian jitter on the paper's
initial shape, one draw shared by the whole population so that genomes compete on
equal terms) from numpy's generator seeded with (seed, generation); the fitness is
the spec's reward (`biflag.rewards`; the paper's: (x1(T_T) - x1(0))/T_T) over
`steps` Euler steps. Python's `random` (which neat-python uses) is seeded with `seed`.
checkpoint.pkl is private, never shared (the pickled neat-python state), and removed
when the run finishes.
"""

from __future__ import annotations

import contextlib
import fcntl
import importlib.metadata
import itertools
import pickle
import platform
import random
import shutil
import sys
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import neat
import numpy as np
from tqdm.auto import tqdm

import biflag
from biflag import rewards
from biflag.model import population_integrals
from biflag.policies import compile_genome
from biflag.runfiles import HISTORY_COLUMNS, RunSpec, generation_kicks, generation_start, is_finished, load_config
from biflag.storage import genome_to_dict, read_json, write_atomic, write_csv, write_json


class RunError(Exception):
    """A run cannot start or continue (bad spec, foreign folder, corrupt checkpoint)."""


def evaluate(
    genomes: list[neat.DefaultGenome], config: neat.Config, spec: RunSpec, generation: int, threads: int | None = None
) -> np.ndarray:
    """Fitness (the spec's reward) of each genome in this generation's conditions, in one population call.

    The conditions: the start positions and, with kT > 0, one thermal realization, both
    drawn from (seed, generation) and shared by the whole population.
    """
    policies = [compile_genome(g, config, spec.mode) for g in genomes]
    integrals = population_integrals(policies, spec.params, generation_start(spec, generation), spec.steps, threads,
                                     kicks=generation_kicks(spec, generation))
    return rewards.fitness(spec.reward, integrals, spec.reward_args)


# -- checkpoints ---------------------------------------------------------------
# neat-python keeps three itertools.count objects, two of whose __getstate__ advance the
# live counter while pickling. We swap every counter for its next value before
# pickling and put a fresh counter back, so checkpointing changes nothing in the run.

def _counters(pop: neat.Population) -> list[tuple[Any, str]]:
    return [(pop.config.genome_config, "node_indexer"), (pop.species, "indexer"), (pop.reproduction, "genome_indexer")]


def _freeze_counters(pop: neat.Population) -> list[int | None]:
    values = []
    for obj, attr in _counters(pop):
        counter = getattr(obj, attr)
        values.append(None if counter is None else next(counter))
        setattr(obj, attr, None)
    return values


def _thaw_counters(pop: neat.Population, values: list[int | None]) -> None:
    for (obj, attr), v in zip(_counters(pop), values):
        setattr(obj, attr, None if v is None else itertools.count(v))


@dataclass
class _State:
    """What a checkpoint holds: the NEAT population and everything recorded so far."""

    population: neat.Population
    history: list[dict[str, Any]] = field(default_factory=list)
    snapshots: dict[int, dict[str, Any]] = field(default_factory=dict)
    best: dict[str, Any] | None = None  # genome record with the highest fitness so far
    wall_time: float = 0.0

    @property
    def generation(self) -> int:
        return self.population.generation


def _save_checkpoint(path: Path, state: _State) -> None:
    pop = state.population
    reporters, pop.reporters.reporters = pop.reporters.reporters, []
    counters = _freeze_counters(pop)
    try:
        blob = pickle.dumps((state, counters, random.getstate()), protocol=pickle.HIGHEST_PROTOCOL)
    finally:
        _thaw_counters(pop, counters)
        pop.reporters.reporters = reporters
    write_atomic(path, blob)


def _load_checkpoint(path: Path) -> _State:
    try:
        state, counters, rnd = pickle.loads(path.read_bytes())
        _thaw_counters(state.population, counters)
    except Exception as exc:  # any unpickling failure means the file cannot be trusted
        raise RunError(f"checkpoint {path} is corrupt ({type(exc).__name__}); it was left in place") from exc
    random.setstate(rnd)
    return state


# -- the run -------------------------------------------------------------------

def _metadata(spec: RunSpec, state: _State, finished: bool) -> dict[str, Any]:
    versions = {pkg: importlib.metadata.version(pkg) for pkg in ("numpy", "numba", "neat-python")}
    return {
        "spec": spec.to_dict(),
        "seeds": {"python_random": spec.seed, "numpy_initial_conditions": f"default_rng([{spec.seed}, generation])"},
        "params": asdict(spec.params),
        "dt": spec.params.dt,
        "generations_done": state.generation,
        "finished": finished,
        "wall_time_s": state.wall_time,
        "versions": {"python": platform.python_version(), "biflag": biflag.__version__, **versions},
        "machine": platform.machine(),
    }


def _write_outputs(folder: Path, spec: RunSpec, state: _State, finished: bool) -> None:
    write_csv(folder / "history.csv", state.history, HISTORY_COLUMNS)
    for gen, record in state.snapshots.items():  # a snapshot never changes: write it once
        path = folder / "genomes" / f"gen_{gen:05d}.json"
        if not path.exists():
            write_json(path, record)
    if state.best is not None:
        write_json(folder / "best_genome.json", state.best)
    write_json(folder / "metadata.json", _metadata(spec, state, finished))


def _check_folder(folder: Path, spec: RunSpec, resume: bool) -> bool:
    """Check the run folder against the spec; return whether it holds this run already."""
    spec_file = folder / "spec.json"
    if not spec_file.exists():
        if folder.exists() and any(folder.iterdir()):
            raise RunError(f"{folder} is not empty and holds no run spec; refusing to write into it")
        return False
    try:
        on_disk = RunSpec.from_dict(read_json(spec_file)).to_dict()
    except ValueError as exc:
        raise RunError(f"{spec_file}: {exc}") from exc
    if on_disk != spec.to_dict():
        diff = {k: (on_disk.get(k), v) for k, v in spec.to_dict().items() if on_disk.get(k) != v}
        raise RunError(f"{folder} holds a run with different parameters {diff} (on disk, asked); refusing to overwrite")
    if not resume:
        raise RunError(f"{folder} already holds this run; pass --resume to continue or finish it")
    return True


def train(
    spec: RunSpec,
    out: Path,
    resume: bool = False,
    threads: int | None = None,
    progress: bool | None = None,
    checkpoint_every: int = 50,
) -> Path:
    """Train one run into out/<spec.name>/ and return that folder.

    Args:
        spec: the run.
        out: parent folder of run folders.
        resume: continue from the folder's checkpoint (or start it if there is none).
        threads: numba threads for the evaluation (None: leave as is).
        progress: tqdm bar; None shows it only on a terminal.
        checkpoint_every: generations between checkpoints (a kill loses at most these).
    """
    folder = Path(out) / spec.name
    folder.parent.mkdir(parents=True, exist_ok=True)
    with _run_lock(folder):
        return _train_locked(spec, folder, resume, threads, progress, checkpoint_every)


@contextlib.contextmanager
def _run_lock(folder: Path) -> Iterator[None]:
    """Hold an exclusive lock on the run (waiting for any other process training it).

    The lock file sits beside the run folder; the OS drops the lock when its holder
    dies, even by kill -9.
    """
    with open(folder.parent / f".{folder.name}.lock", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _train_locked(
    spec: RunSpec, folder: Path, resume: bool, threads: int | None, progress: bool | None, checkpoint_every: int
) -> Path:
    started = _check_folder(folder, spec, resume)
    if started and is_finished(folder):
        return folder  # nothing to do, and nothing on disk is touched
    checkpoint = folder / "checkpoint.pkl"
    state = _load_checkpoint(checkpoint) if started and checkpoint.exists() else None
    config = load_config(spec.mode, spec.population)
    if state is None:
        state = _State(neat.Population(config, seed=spec.seed))
        write_json(folder / "spec.json", spec.to_dict())
        config.save(str(folder / "config.ini"))
        shutil.rmtree(folder / "genomes", ignore_errors=True)  # snapshots of an earlier start (checkpoint lost)
    pop = state.population

    def fitness_function(genomes: list[tuple[int, neat.DefaultGenome]], cfg: neat.Config) -> None:
        gen = pop.generation
        fit = evaluate([g for _, g in genomes], cfg, spec, gen, threads)
        for (_, g), f in zip(genomes, fit):
            g.fitness = float(f)
        best = max((g for _, g in genomes), key=lambda g: g.fitness)
        state.history.append(
            {
                "generation": gen, "best": best.fitness, "mean": float(fit.mean()), "std": float(fit.std()),
                "species": len(pop.species.species), "best_nodes": len(best.nodes),
                "best_connections": sum(c.enabled for c in best.connections.values()),
            }
        )
        record = {**genome_to_dict(best), "generation": gen, "mode": spec.mode, "rb": spec.rb}
        if gen % spec.snapshot_every == 0 or gen == spec.generations - 1:
            state.snapshots[gen] = record
        if state.best is None or best.fitness > state.best["fitness"]:
            state.best = record

    bar = tqdm(total=spec.generations, initial=state.generation, desc=spec.name, unit="gen",
               disable=(not sys.stderr.isatty()) if progress is None else not progress)
    try:
        while state.generation < spec.generations:
            t0 = time.perf_counter()
            pop.run(fitness_function, 1)
            if state.generation % checkpoint_every == 0 and state.generation < spec.generations:
                state.wall_time += time.perf_counter() - t0  # a checkpoint's writes count too (from the next on)
                t0 = time.perf_counter()
                _save_checkpoint(checkpoint, state)
                _write_outputs(folder, spec, state, finished=False)
            state.wall_time += time.perf_counter() - t0
            bar.update(1)
            bar.set_postfix(best=f"{state.history[-1]['best']:.5f}")
    finally:
        bar.close()
    _write_outputs(folder, spec, state, finished=True)
    checkpoint.unlink(missing_ok=True)  # a finished run is never resumed
    return folder
