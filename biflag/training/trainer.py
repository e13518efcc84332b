"""One NEAT training run: neat-python's algorithm, our compiled evaluation, resumable files.

neat-python does the evolution (Population, reproduction, speciation, stagnation);
this module only evaluates a generation through the compiled population call and
keeps the run's files (their schema: `biflag.training.runfiles`). Protocol (paper Sec. 3):
each generation draws fresh initial conditions (Gaussian jitter on the paper's
initial shape, one draw shared by the whole population so that genomes compete on
equal terms) from numpy's generator seeded with (seed, generation); the fitness is
the spec's reward (`biflag.model.rewards`; the paper's: (x1(T_T) - x1(0))/T_T) over
`steps` Euler steps. Python's `random` (which neat-python uses) is seeded with `seed`.
checkpoint.pkl is private, never shared (the pickled neat-python state), and removed
when the run finishes.
"""

from __future__ import annotations

import contextlib
import fcntl
import importlib.metadata
import itertools
import os
import pickle
import platform
import random
import shutil
import signal
import socket
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import neat
import numba
import numpy as np
from numba.core.compiler_lock import global_compiler_lock
from tqdm.auto import tqdm

import biflag
from biflag.model.policies import GenomeCompiler, compile_genome
from biflag.storage import (
    config_text,
    genome_to_dict,
    read_csv,
    read_json,
    temp_files,
    write_atomic,
    write_csv,
    write_json,
)
from biflag.training.protocol import generation_fitness
from biflag.training.runfiles import HISTORY_COLUMNS, LAST_BESTS, RunSpec, is_finished
from biflag.training.speciation import use_fast_speciation


class RunError(Exception):
    """A run cannot start or continue (bad spec, foreign folder, corrupt checkpoint)."""


def evaluate(
    genomes: list[neat.DefaultGenome], config: neat.Config, spec: RunSpec, generation: int, threads: int | None = None,
    compiler: GenomeCompiler | None = None,
) -> np.ndarray:
    """Fitness of each genome in this generation's conditions (`protocol.generation_fitness`).

    compiler: the run's (which reuses what it compiled in earlier generations); None compiles every genome afresh.
    """
    policies = compiler(genomes) if compiler else [compile_genome(g, config, spec.mode) for g in genomes]
    return generation_fitness(policies, spec, generation, threads)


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
    spec: dict[str, Any] | None = None  # the run's spec, so that no other run resumes from it (None: older checkpoints)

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


def _load_checkpoint(path: Path, spec: RunSpec) -> _State:
    """The state in the checkpoint at path, which must be this run's (RunError otherwise, the file left in place)."""
    try:
        state, counters, rnd = pickle.loads(path.read_bytes())
        _thaw_counters(state.population, counters)
    except Exception as exc:  # any unpickling failure means the file cannot be trusted
        raise RunError(f"checkpoint {path} is corrupt ({type(exc).__name__}); it was left in place") from exc
    if not _belongs(state, spec, path.parent):
        raise RunError(f"checkpoint {path} is another run's, not {spec.name}'s; it was left in place "
                       "(delete it to restart this run from generation 0)")
    random.setstate(rnd)
    return state


def _belongs(state: _State, spec: RunSpec, folder: Path) -> bool:
    """Whether a checkpoint's state is this run's: by its spec, or (a checkpoint from before they carried one)
    by its history, which the folder's history.csv, written after each checkpoint, must begin."""
    if state.spec is not None:
        return RunSpec.from_dict(state.spec) == spec
    on_disk = read_csv(folder / "history.csv") if (folder / "history.csv").exists() else []
    ours = [{k: str(v) for k, v in row.items()} for row in state.history[:len(on_disk)]]
    return bool(on_disk) and on_disk == ours


# -- Ctrl-C ----------------------------------------------------------------------

@contextlib.contextmanager
def interrupts_between_compiles() -> Iterator[None]:
    """Within: a Ctrl-C that comes while numba compiles is raised once the compile is done (polled every 0.1 s).

    numba's compiler calls Python back from C (llvmlite's object cache), and a KeyboardInterrupt
    raised there is lost ("Exception ignored on calling ctypes callback function"): the run would
    go on. Only where Ctrl-C raises KeyboardInterrupt (the main thread, SIGINT not ignored).
    """
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        if global_compiler_lock.is_locked():
            signal.setitimer(signal.ITIMER_REAL, 0.1)  # SIGALRM: this handler again
            return
        raise KeyboardInterrupt

    alarm = signal.signal(signal.SIGALRM, interrupt)
    signal.signal(signal.SIGINT, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, alarm)


# -- the run -------------------------------------------------------------------

def _metadata(spec: RunSpec, state: _State, finished: bool, ended_early: str | None) -> dict[str, Any]:
    """The run's metadata.json; `ended_early` (neat-python's reason) only in a run that stopped before its last
    generation, whose `generations_done` counts the generations evaluated, the last one without offspring."""
    versions = {pkg: importlib.metadata.version(pkg) for pkg in ("numpy", "numba", "neat-python")}
    return {
        "spec": spec.to_dict(),
        "seeds": {"python_random": spec.seed, "numpy_initial_conditions": f"default_rng([{spec.seed}, generation])"},
        "params": asdict(spec.params),
        "dt": spec.params.dt,
        "generations_done": len(state.history),
        "finished": finished,
        **({"ended_early": ended_early} if ended_early else {}),
        "wall_time_s": state.wall_time,
        "versions": {"python": platform.python_version(), "biflag": biflag.__version__, **versions},
        "machine": platform.machine(),
    }


def _write_outputs(folder: Path, spec: RunSpec, state: _State, finished: bool, ended_early: str | None = None) -> None:
    write_csv(folder / "history.csv", state.history, HISTORY_COLUMNS)
    for gen, record in state.snapshots.items():  # a snapshot never changes: write it once
        path = folder / "genomes" / f"gen_{gen:05d}.json"
        if not path.exists():
            write_json(path, record)
    if state.best is not None:
        write_json(folder / "best_genome.json", state.best)
    write_json(folder / "metadata.json", _metadata(spec, state, finished, ended_early))


def _check_folder(folder: Path, spec: RunSpec, resume: bool) -> bool:
    """Check the run folder against the spec; return whether it holds this run already.

    A folder that holds nothing but temporary files of a killed first write is a fresh start.
    """
    spec_file = folder / "spec.json"
    if not spec_file.exists():
        if folder.is_dir() and set(folder.iterdir()) - set(temp_files(folder)):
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


def check_resumable(spec: RunSpec, out: Path) -> None:
    """RunError saying why unless out holds a folder of spec's run to resume (its spec is checked by `train`).

    Without one, it names a run of the same R_b, mode and seed with other parameters, and what differs.
    """
    if (Path(out) / spec.name).is_dir():
        return
    asked, similar = spec.to_dict(), []
    for path in sorted(Path(out).glob("*/spec.json")):
        try:
            on_disk = RunSpec.from_dict(read_json(path)).to_dict()
        except (ValueError, OSError):
            continue  # not a run folder this check can read: train refuses it if asked to write there
        if all(on_disk[k] == asked[k] for k in ("rb", "mode", "seed")):
            diff = ", ".join(f"{k} {on_disk.get(k)!r} (asked {v!r})" for k, v in asked.items() if on_disk.get(k) != v)
            similar.append(f"{path.parent.name} has {diff}")
    why = f"; of the same R_b, mode and seed, {'; '.join(similar)}: give its options to resume it" if similar else ""
    raise RunError(f"nothing to resume: {out} holds no run {spec.name}{why}; leave out --resume to start {spec.name}")


def train(
    spec: RunSpec,
    out: Path,
    resume: bool = False,
    threads: int | None = None,
    progress: bool | None = None,
    checkpoint_every: int = 50,
    fast: bool = True,
) -> Path:
    """Train one run into out/<spec.name>/ and return that folder.

    A new run that fails (RunError naming the generation, an OSError) before its first
    checkpoint removes its folder and the folders it made for out, so that the same command
    starts it afresh; after one, its files stay to be resumed. A run that neat-python cannot
    carry on (it finds no way to share the next generation out among the species) ends there,
    finished, with the generations it evaluated: its metadata says so (`ended_early`).

    Args:
        spec: the run.
        out: parent folder of run folders.
        resume: continue from the folder's checkpoint (or start it if there is none).
        threads: numba threads for the evaluation, 1 to numba's NUMBA_NUM_THREADS (None: leave as is).
        progress: tqdm bar; None shows it only on a terminal.
        checkpoint_every: generations between checkpoints (a kill loses at most these).
        fast: speciate through `biflag.training.speciation` and compile through a `GenomeCompiler`;
            False runs neat-python's own speciation and phenotype construction for every
            genome every generation: the same run, byte for byte (the tests and `make bench`
            compare the two).
    """
    most = numba.config.NUMBA_NUM_THREADS
    if threads is not None and not 1 <= threads <= most:
        raise RunError(f"threads must be from 1 to {most} (the cores numba sees), got {threads}")
    folder = Path(out) / spec.name
    made = [p for p in (folder.parent, *folder.parent.parents) if not p.exists()]  # deepest first
    try:
        with _run_lock(folder):
            for tmp in temp_files(folder) + temp_files(folder / "genomes"):  # left by a kill mid-write
                tmp.unlink()
            return _train_locked(spec, folder, resume, threads, progress, checkpoint_every, fast)
    finally:
        if not folder.exists():  # a start that failed leaves none of the folders it made either
            for parent in made:
                with contextlib.suppress(OSError):  # one that another run writes into now stays
                    parent.rmdir()


@contextlib.contextmanager
def _run_lock(folder: Path) -> Iterator[None]:
    """Hold an exclusive lock on the run (waiting, and saying for whom, while another process trains it).

    The lock file sits beside the run folder and names its holder (pid and host); the OS
    drops the lock when its holder dies, even by kill -9. A holder that leaves no run folder
    (a refused or failed start) removes the lock file too; a waiter that then wakes on the
    removed file takes the lock afresh, so two processes never hold the run at once.
    """
    path = folder.parent / f".{folder.name}.lock"
    while True:
        folder.parent.mkdir(parents=True, exist_ok=True)
        try:
            f = open(path, "a+")
        except FileNotFoundError:  # the failed start of another run removed the parent it had made: make it again
            continue
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "another process"
            print(f"biflag: {folder} is being trained by process {holder}; waiting for it to finish",
                  file=sys.stderr, flush=True)
            fcntl.flock(f, fcntl.LOCK_EX)
        with contextlib.suppress(FileNotFoundError):
            if os.path.samestat(os.fstat(f.fileno()), path.stat()):
                break
        f.close()  # the holder we waited for removed this file: lock the one now at the path
    with f:
        f.truncate(0)
        f.write(f"{os.getpid()} on {socket.gethostname()}\n")
        f.flush()
        try:
            yield
        finally:
            if not folder.exists():
                path.unlink(missing_ok=True)
            fcntl.flock(f, fcntl.LOCK_UN)


def _cannot_share_out(exc: RuntimeError) -> bool:
    """Whether neat-python's spawn adjustment raised exc: it found no way to share the next generation out among
    the species, at least min_species_size each (docs/model.md, Decisions)."""
    return traceback.extract_tb(exc.__traceback__)[-1].name == "_adjust_spawn_exact"


def _check_config(path: Path, config: neat.Config) -> None:
    """RunError unless path holds the NEAT config the run trains with (as written at its start)."""
    if not path.is_file() or path.read_bytes() != config_text(config).encode():
        raise RunError(f"{path} is not the NEAT config this run trains with (missing, damaged, or written by "
                       "another biflag version); restore it, or move the run folder away to start afresh")


def _train_locked(
    spec: RunSpec, folder: Path, resume: bool, threads: int | None, progress: bool | None, checkpoint_every: int,
    fast: bool,
) -> Path:
    started = _check_folder(folder, spec, resume)
    config = spec.config()
    checkpoint = folder / "checkpoint.pkl"
    finished = started and is_finished(folder)
    if finished or (started and checkpoint.exists()):
        _check_config(folder / "config.ini", config)
    if finished:
        return folder  # nothing to do, and nothing on disk is touched
    state = _load_checkpoint(checkpoint, spec) if started and checkpoint.exists() else None
    try:
        return _run(spec, folder, state, config, threads, progress, checkpoint_every, fast)
    except Exception:
        if not started and not checkpoint.exists():  # a run that failed before anything could resume it leaves nothing
            shutil.rmtree(folder, ignore_errors=True)
        raise


def _run(
    spec: RunSpec, folder: Path, state: _State | None, config: neat.Config, threads: int | None,
    progress: bool | None, checkpoint_every: int, fast: bool,
) -> Path:
    """Train from the checkpoint's state (None: from generation 0) to the last generation."""
    checkpoint = folder / "checkpoint.pkl"
    if state is None:
        state = _State(neat.Population(config, seed=spec.seed), spec=spec.to_dict())
        write_json(folder / "spec.json", spec.to_dict())
        write_atomic(folder / "config.ini", config_text(config))
        shutil.rmtree(folder / "genomes", ignore_errors=True)  # snapshots of an earlier start (checkpoint lost)
    pop = state.population
    use_fast_speciation(pop, fast)
    compiler = GenomeCompiler(config, spec.mode) if fast else None

    last_record: dict[str, Any] | None = None  # the best genome of the generation evaluated last

    def fitness_function(genomes: list[tuple[int, neat.DefaultGenome]], cfg: neat.Config) -> None:
        nonlocal last_record
        gen = pop.generation
        try:
            fit = evaluate([g for _, g in genomes], cfg, spec, gen, threads, compiler)
        except (FloatingPointError, ValueError) as exc:  # a non-finite step, an overlapping start: name the generation
            raise RunError(f"{spec.name}, generation {gen}: {exc}") from exc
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
        record = last_record = {**genome_to_dict(best), "generation": gen, "mode": spec.mode, "rb": spec.rb,
                                **({"sense": spec.sense} if spec.sense else {})}  # what the genome reads
        if gen % spec.snapshot_every == 0 or gen >= spec.generations - LAST_BESTS:  # the last ones: each kept
            state.snapshots[gen] = record
        if state.best is None or best.fitness > state.best["fitness"]:
            state.best = record

    ended_early = None
    bar = tqdm(total=spec.generations, initial=state.generation, desc=spec.name, unit="gen",
               disable=(not sys.stderr.isatty()) if progress is None else not progress)
    try:
        while state.generation < spec.generations:
            t0 = time.perf_counter()
            try:
                pop.run(fitness_function, 1)
            except RuntimeError as exc:
                if not _cannot_share_out(exc):
                    raise RunError(f"{spec.name}, generation {state.generation}: {exc}") from exc
                state.snapshots[state.generation] = last_record  # evaluated, but nothing can be bred from it
                state.wall_time += time.perf_counter() - t0
                ended_early = f"neat-python could not breed from generation {state.generation}: {exc}"
                print(f"biflag: {spec.name} ended early: {ended_early}. Its results are those of the "
                      f"{len(state.history)} generations evaluated (a larger --population leaves room for more "
                      "species).", file=sys.stderr, flush=True)
                break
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
    _write_outputs(folder, spec, state, finished=True, ended_early=ended_early)
    checkpoint.unlink(missing_ok=True)  # a finished run is never resumed
    return folder
