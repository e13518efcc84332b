import fcntl
import itertools
import json
import os
import pickle
import shutil
import signal
import socket
import subprocess
import sys
import threading
from dataclasses import replace
from importlib.resources import files
from pathlib import Path

import neat
import numba
import pytest

from biflag.model import metrics
from biflag.model.kernel import population_integrals, simulate
from biflag.model.policies import compile_genome, load_config
from biflag.storage import config_text, load_genome, read_csv
from biflag.training import trainer
from biflag.training.protocol import generation_fitness, generation_kicks, generation_start
from biflag.training.runfiles import RunSpec
from biflag.training.trainer import RunError, train

SMALL = dict(rb=5.0, generations=12, population=30, steps=400)


def _files(folder):
    """The run's results (all but metadata.json, whose wall time differs)."""
    snapshots = sorted(p.relative_to(folder) for p in (folder / "genomes").glob("*.json"))
    return {str(name): (folder / name).read_text() for name in ["history.csv", "best_genome.json", *snapshots]}


def test_configs_differ_only_in_output_count():
    s = (files("biflag") / "configs" / "neat_S.ini").read_text().splitlines()
    n = (files("biflag") / "configs" / "neat_N.ini").read_text().splitlines()
    diff = [(a, b) for a, b in zip(s, n) if a != b]
    assert len(s) == len(n) and len(diff) == 2
    assert diff[1] == ("num_outputs             = 2", "num_outputs             = 3")


@pytest.mark.parametrize("mode", ["S", "N"])
def test_short_run_learns(tmp_path, mode):
    folder = train(RunSpec(rb=5.0, mode=mode, seed=0, generations=40, population=60, steps=3000), tmp_path,
                   progress=False)
    best = [float(r["best"]) for r in read_csv(folder / "history.csv")]
    assert len(best) == 40
    assert best[-1] > 1.5 * max(best[:3])


def test_same_seed_same_run_bit_for_bit(tmp_path):
    a = train(RunSpec(mode="N", seed=4, **SMALL), tmp_path / "a", progress=False)
    b = train(RunSpec(mode="N", seed=4, **SMALL), tmp_path / "b", progress=False)
    c = train(RunSpec(mode="N", seed=5, **SMALL), tmp_path / "c", progress=False)
    assert _files(a) == _files(b)
    assert _files(a) != _files(c)


def test_checkpointing_changes_nothing(tmp_path):
    spec = RunSpec(mode="S", seed=2, **SMALL)
    a = train(spec, tmp_path / "a", progress=False, checkpoint_every=1)
    b = train(spec, tmp_path / "b", progress=False, checkpoint_every=100)
    assert _files(a) == _files(b)


def test_recorded_best_fitness_is_reproduced_from_its_generation(tmp_path):
    spec = RunSpec(mode="N", seed=1, **SMALL)
    folder = train(spec, tmp_path, progress=False)
    record = json.loads((folder / "best_genome.json").read_text())
    policy = compile_genome(load_genome(folder / "best_genome.json"), load_config("N"), "N")
    integrals = population_integrals([policy], spec.params, generation_start(spec, record["generation"]), spec.steps)
    assert integrals.speed[0] == record["fitness"]
    assert record["mode"] == "N" and record["rb"] == 5.0


def test_noisy_run_shares_one_realization_per_generation_and_reproduces_its_fitness(tmp_path):
    """Under kT > 0 every genome of a generation swims in the same thermal realization, drawn from (seed, gen)."""
    spec = RunSpec(mode="S", seed=2, kT=0.003, **SMALL)
    folder = train(spec, tmp_path, progress=False)
    record = json.loads((folder / "best_genome.json").read_text())
    policy = compile_genome(load_genome(folder / "best_genome.json"), load_config("S"), "S")
    gen, start = record["generation"], generation_start(spec, record["generation"])
    integrals = population_integrals([policy], spec.params, start, spec.steps, kicks=generation_kicks(spec, gen))
    assert integrals.speed[0] == record["fitness"]
    traj = simulate(policy, spec.params, spec.steps, start, kicks=generation_kicks(spec, gen))
    assert metrics.fitness(traj, spec.steps) == record["fitness"]
    quiet = population_integrals([policy], replace(spec, kT=0.0).params, start, spec.steps)
    assert quiet.speed[0] != record["fitness"]


def test_a_k_realization_run_reproduces_its_fitness_as_the_mean_over_its_generation_s_k(tmp_path):
    spec = RunSpec(mode="N", seed=2, kT=0.01, realizations=3, **SMALL)
    folder = train(spec, tmp_path, progress=False)
    assert folder.name == "rb5_N_kT0.01_K3_seed2"
    record = json.loads((folder / "best_genome.json").read_text())
    policy = compile_genome(load_genome(folder / "best_genome.json"), load_config("N"), "N")
    assert generation_fitness([policy], spec, record["generation"])[0] == record["fitness"]
    one_draw = generation_fitness([policy], replace(spec, realizations=1), record["generation"])[0]
    assert one_draw != record["fitness"]


_TRAIN = (
    "import json, sys, time; from pathlib import Path; from biflag.training import trainer\n"
    "from biflag.training.runfiles import RunSpec\n"
    "pause, evaluate = int(sys.argv[3]), trainer.evaluate\n"
    "def paused(genomes, config, spec, generation, *args):\n"
    "    if generation == pause:\n"
    "        print('paused', flush=True)\n"
    "        time.sleep(600)\n"
    "    return evaluate(genomes, config, spec, generation, *args)\n"
    "trainer.evaluate = paused\n"
    "trainer.train(RunSpec.from_dict(json.loads(sys.argv[1])), Path(sys.argv[2]), resume=True, progress=False, "
    "checkpoint_every=3)"
)


@pytest.mark.parametrize("spec", [
    RunSpec(rb=5.0, mode="N", seed=3, generations=60, population=30, steps=4000),
    RunSpec(rb=5.0, mode="S", seed=3, generations=40, population=30, steps=2000, kT=0.003,
            reward="speed-stroke-dipole", reward_args={"dipole_max": 1.0}),
    RunSpec(rb=5.0, mode="N", seed=3, generations=40, population=30, steps=1000, kT=0.01, realizations=3),
], ids=["paper", "noise-and-reward", "k-realizations"])
def test_resume_after_kill_9_ends_like_an_uninterrupted_run(tmp_path, spec):
    """Killed twice, at points chosen without a clock, in a generation's evaluation (paused there): generation 9,
    right after a checkpoint, and generation 31, one generation past the last one (lost, and trained again)."""
    reference = train(spec, tmp_path / "ref", progress=False, checkpoint_every=3)
    out = tmp_path / "killed"
    child = [sys.executable, "-c", _TRAIN, json.dumps(spec.to_dict()), str(out)]
    for pause in (9, 31):
        proc = subprocess.Popen([*child, str(pause)], stdout=subprocess.PIPE)
        assert proc.stdout.readline() == b"paused\n"  # mid-run: the run's files are those of an earlier checkpoint
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait() == -signal.SIGKILL
        proc.stdout.close()
        history = read_csv(out / spec.name / "history.csv")
        assert int(history[-1]["generation"]) == pause - pause % 3 - 1  # the last checkpoint's generation
    subprocess.run([*child, "-1"], check=True)
    assert _files(out / spec.name) == _files(reference)
    meta = json.loads((out / spec.name / "metadata.json").read_text())
    assert meta["finished"] and meta["generations_done"] == spec.generations and "ended_early" not in meta


def test_refuses_a_folder_with_different_parameters(tmp_path):
    spec = RunSpec(mode="S", seed=0, **SMALL)
    folder = train(spec, tmp_path, progress=False)
    before = _files(folder)
    other = replace(spec, steps=500)  # same run folder name, other parameters
    with pytest.raises(RunError, match="different parameters"):
        train(other, tmp_path, resume=True, progress=False)
    with pytest.raises(RunError, match="--resume"):
        train(spec, tmp_path, progress=False)
    assert _files(folder) == before


def test_corrupt_checkpoint_is_reported_and_kept(tmp_path):
    spec = RunSpec(mode="S", seed=0, **SMALL)
    folder = train(spec, tmp_path, progress=False, checkpoint_every=5)
    (folder / "checkpoint.pkl").write_bytes(b"not a pickle")
    train(spec, tmp_path, resume=True, progress=False)  # finished: the checkpoint is not needed, nor read
    meta = json.loads((folder / "metadata.json").read_text())
    (folder / "metadata.json").write_text(json.dumps({**meta, "finished": False}))  # as if killed before the end
    with pytest.raises(RunError, match="corrupt"):
        train(spec, tmp_path, resume=True, progress=False)
    assert (folder / "checkpoint.pkl").read_bytes() == b"not a pickle"


def test_finished_run_without_checkpoint_is_not_retrained(tmp_path):
    spec = RunSpec(mode="S", seed=0, **SMALL)
    folder = train(spec, tmp_path, progress=False)
    assert not (folder / "checkpoint.pkl").exists()  # removed when the run finished, as in data/
    before = {p.name: p.stat().st_mtime_ns for p in folder.iterdir() if p.is_file()}
    train(spec, tmp_path, resume=True, progress=False)
    assert {p.name: p.stat().st_mtime_ns for p in folder.iterdir() if p.is_file()} == before


def test_negative_seed_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ValueError, match="seed"):
        RunSpec(rb=5.0, mode="S", seed=-1)


def test_a_restart_without_checkpoint_rewrites_every_snapshot(tmp_path):
    spec = RunSpec(mode="S", seed=0, **SMALL)
    reference = _files(train(spec, tmp_path / "ref", progress=False, checkpoint_every=5))
    folder = train(spec, tmp_path, progress=False, checkpoint_every=5)
    meta = json.loads((folder / "metadata.json").read_text())
    (folder / "metadata.json").write_text(json.dumps({**meta, "finished": False}))  # killed, checkpoint lost
    stale = sorted((folder / "genomes").iterdir())[0]
    stale.write_text("{}")
    train(spec, tmp_path, resume=True, progress=False, checkpoint_every=5)
    assert _files(folder) == reference


def _interrupted(spec, out, monkeypatch):
    """Train spec into out until its second checkpoint (generation 10), as if killed right after writing it."""
    real, calls = trainer._write_outputs, []

    def write(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        real(*args, **kwargs)

    monkeypatch.setattr(trainer, "_write_outputs", write)
    with pytest.raises(KeyboardInterrupt):
        train(spec, out, progress=False, checkpoint_every=5)
    monkeypatch.undo()
    return out / spec.name


def test_another_runs_checkpoint_is_refused(tmp_path, monkeypatch):
    spec, other = (RunSpec(mode="S", seed=s, **SMALL) for s in (3, 4))
    reference = _files(train(spec, tmp_path / "ref", progress=False))
    folder, elsewhere = (_interrupted(s, tmp_path, monkeypatch) for s in (spec, other))
    own, foreign = (f / "checkpoint.pkl" for f in (folder, elsewhere))
    own_bytes = own.read_bytes()
    shutil.copy(foreign, own)
    with pytest.raises(RunError, match="another run's"):
        train(spec, tmp_path, resume=True, progress=False)
    assert own.read_bytes() == foreign.read_bytes()  # left in place
    for source in (foreign.read_bytes(), own_bytes):  # written before 0.5, without a spec: judged by its history
        state, counters, rnd = pickle.loads(source)
        state.spec = None
        own.write_bytes(pickle.dumps((state, counters, rnd)))
        if source != own_bytes:
            with pytest.raises(RunError, match="another run's"):
                train(spec, tmp_path, resume=True, progress=False)
    train(spec, tmp_path, resume=True, progress=False)  # its own: resumed, and ends as if never stopped
    assert _files(folder) == reference


def test_a_kill_during_the_first_write_of_the_spec_leaves_a_fresh_start(tmp_path):
    spec = RunSpec(mode="S", seed=0, **SMALL)
    reference = _files(train(spec, tmp_path / "ref", progress=False))
    folder = tmp_path / "killed" / spec.name
    folder.mkdir(parents=True)
    (folder / ".spec.json.x1y2z3.tmp").write_text('{"rb": 5')  # what a kill -9 mid-write leaves
    for resume in (False, True):
        train(spec, tmp_path / "killed", resume=resume, progress=False)
        assert _files(folder) == reference
        assert not list(folder.glob(".*.tmp"))
        shutil.rmtree(folder / "genomes")
        for name in ("spec.json", "config.ini", "history.csv", "best_genome.json", "metadata.json"):
            (folder / name).unlink()
        (folder / ".spec.json.a.tmp").write_text("")


def test_stale_temp_files_of_a_finished_run_are_removed(tmp_path):
    spec = RunSpec(mode="S", seed=0, **SMALL)
    folder = train(spec, tmp_path, progress=False)
    stale = [folder / ".checkpoint.pkl.abc.tmp", folder / ".metadata.json.def.tmp", folder / "genomes" / ".g.tmp"]
    for path in stale:
        path.write_bytes(b"half")
    before = _files(folder)
    train(spec, tmp_path, resume=True, progress=False)
    assert not any(p.exists() for p in stale) and _files(folder) == before


def test_config_is_written_atomically_and_checked_on_resume(tmp_path, monkeypatch):
    spec = RunSpec(mode="S", seed=0, **SMALL)
    saved, save = [], neat.Config.save
    monkeypatch.setattr(neat.Config, "save", lambda self, filename: saved.append(filename) or save(self, filename))
    folder = train(spec, tmp_path, progress=False, checkpoint_every=5)
    monkeypatch.undo()
    assert saved and not any(Path(f).is_relative_to(tmp_path) for f in saved)  # never straight into the run folder
    assert (folder / "config.ini").read_text() == config_text(load_config("S", spec.population))
    (folder / "config.ini").write_text("")  # what a full disk left before
    with pytest.raises(RunError, match="config.ini is not the NEAT config"):
        train(spec, tmp_path, resume=True, progress=False)  # finished, but its record is damaged
    folder = _interrupted(spec, tmp_path / "mid", monkeypatch)
    (folder / "config.ini").write_text("[NEAT]\n")
    with pytest.raises(RunError, match="config.ini is not the NEAT config"):
        train(spec, tmp_path / "mid", resume=True, progress=False)  # mid-run, from its checkpoint


def test_a_second_trainer_says_whom_it_waits_for(tmp_path):
    """The holder keeps the lock until the waiter has said whom it waits for (no race with start-up times)."""
    lock = tmp_path / ".rb5_S_seed0.lock"
    holder = subprocess.Popen([sys.executable, "-c", "import fcntl, os, sys; f = open(sys.argv[1], 'a'); "
                               "fcntl.flock(f, fcntl.LOCK_EX); f.write(f'{os.getpid()} on here'); f.flush(); "
                               "print('locked', flush=True); sys.stdin.readline()", str(lock)],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    assert holder.stdout.readline() == b"locked\n"
    waiter = subprocess.Popen([sys.executable, "-m", "biflag.cli", "train", "--rb", "5", "--mode", "S", "--seed", "0",
                               "--generations", "2", "--population", "20", "--steps", "300", "--out", str(tmp_path)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    watchdog = threading.Timer(600, holder.kill)  # a silent waiter fails the test instead of hanging it
    watchdog.start()
    said = ""
    while "waiting" not in said and waiter.poll() is None:  # it cannot take the lock before we release it
        said += waiter.stderr.readline()
    watchdog.cancel()
    holder.communicate(b"release\n")
    out, err = waiter.communicate()
    assert waiter.returncode == 0 and holder.returncode == 0
    assert f"is being trained by process {holder.pid} on here; waiting for it to finish" in said + err
    pid, on, host = lock.read_text().split()
    assert int(pid) != holder.pid and host == socket.gethostname()  # the lock names its last holder


def test_a_waiter_woken_on_a_removed_lock_file_locks_the_one_at_the_path(tmp_path, monkeypatch):
    """A holder that leaves no run folder removes its lock file; whoever waited on it must then lock the file
    now at the path, or a third trainer could lock that one beside it."""
    lock = tmp_path / ".rb5_S_seed0.lock"
    holder = subprocess.Popen([sys.executable, "-c", "import fcntl, os, sys; f = open(sys.argv[1], 'a'); "
                               "fcntl.flock(f, fcntl.LOCK_EX); print('locked', flush=True); sys.stdin.readline(); "
                               "os.unlink(sys.argv[1])", str(lock)], stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    assert holder.stdout.readline() == b"locked\n"
    waiting, inside, leave = threading.Event(), threading.Event(), threading.Event()
    said = type("Said", (), {"write": lambda self, s: waiting.set(), "flush": lambda self: None})
    monkeypatch.setattr(sys, "stderr", said())

    def train_locked():
        with trainer._run_lock(tmp_path / "rb5_S_seed0"):
            inside.set()
            leave.wait(60)

    thread = threading.Thread(target=train_locked)
    thread.start()
    assert waiting.wait(60)
    holder.communicate(b"release\n")
    assert inside.wait(60)
    with open(lock, "a") as third, pytest.raises(BlockingIOError):
        fcntl.flock(third, fcntl.LOCK_EX | fcntl.LOCK_NB)
    leave.set()
    thread.join()
    assert not lock.exists()  # no run folder was made: nothing is left


def test_malformed_spec_or_metadata_is_a_run_error_naming_the_file(tmp_path):
    spec = RunSpec(mode="S", seed=0, **SMALL)
    folder = train(spec, tmp_path, progress=False)
    (folder / "metadata.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="metadata.json: not a run's metadata"):
        train(spec, tmp_path, resume=True, progress=False)
    (folder / "spec.json").write_text('{"rb": "five", "mode": "S", "seed": 0}')
    with pytest.raises(RunError, match="spec.json: rb must be a number"):
        train(spec, tmp_path, resume=True, progress=False)


def test_a_run_that_fails_before_its_first_checkpoint_leaves_nothing(tmp_path, monkeypatch):
    """Failed at generation 7 (a non-finite number, here planted): the error names the generation and the run
    folder is gone, so the same command starts afresh; failed after a checkpoint, the run is kept to resume."""
    spec = RunSpec(mode="S", seed=0, **SMALL)
    real = trainer.evaluate

    def failing(genomes, config, spec, generation, *args):
        if generation == 7:
            raise FloatingPointError("swimmer 3: bead velocities became NaN or infinite at step 42")
        return real(genomes, config, spec, generation, *args)

    monkeypatch.setattr(trainer, "evaluate", failing)
    with pytest.raises(RunError, match=f"{spec.name}, generation 7: swimmer 3: .* at step 42"):
        train(spec, tmp_path, progress=False)
    assert not list(tmp_path.iterdir())  # neither the run folder nor its lock file
    with pytest.raises(RunError, match="generation 7"):
        train(spec, tmp_path, progress=False, checkpoint_every=5)
    assert (tmp_path / spec.name / "checkpoint.pkl").exists()  # generation 5's: resumable once the cause is gone
    monkeypatch.undo()
    reference = _files(train(spec, tmp_path / "ref", progress=False))
    assert _files(train(spec, tmp_path, resume=True, progress=False)) == reference


def test_a_failed_start_removes_the_folders_it_made_for_out_and_no_other(tmp_path, monkeypatch):
    """--out new/deep: a start that fails leaves neither new/ nor new/deep/; a folder that was there stays."""
    spec = RunSpec(mode="S", seed=0, **SMALL)

    def failing(*args):
        raise FloatingPointError("bead positions contain NaN or infinity")

    monkeypatch.setattr(trainer, "evaluate", failing)
    for out in (tmp_path / "new" / "deep", tmp_path):
        with pytest.raises(RunError, match="generation 0: bead positions"):
            train(spec, out, progress=False)
        assert tmp_path.is_dir() and not list(tmp_path.iterdir())


def test_threads_are_refused_before_anything_is_written(tmp_path):
    spec = RunSpec(mode="S", seed=0, **SMALL)
    for threads in (0, -1, numba.config.NUMBA_NUM_THREADS + 1):
        with pytest.raises(RunError, match=f"threads must be from 1 to {numba.config.NUMBA_NUM_THREADS}"):
            train(spec, tmp_path / "new", threads=threads, progress=False)
    assert not list(tmp_path.iterdir())


def test_a_parent_removed_by_another_runs_failed_start_is_made_again(tmp_path, monkeypatch):
    """Two runs start into a new --out; the other's start fails and removes the folder just before this one
    opens its lock file there: this one makes it again and trains."""
    out, real, calls = tmp_path / "new", open, []

    def open_after_removal(path, *args, **kwargs):
        if not calls:
            calls.append(path)
            out.rmdir()  # the other run's failed start, between this one's mkdir and open
        return real(path, *args, **kwargs)

    monkeypatch.setattr(trainer, "open", open_after_removal, raising=False)
    folder = train(RunSpec(mode="S", seed=0, **SMALL), out, progress=False)
    assert calls and (folder / "metadata.json").exists()


def test_check_resumable_names_the_run_of_the_same_rb_mode_and_seed(tmp_path):
    spec = RunSpec(mode="S", seed=0, **SMALL)
    train(replace(spec, kT=0.003), tmp_path, progress=False)
    (tmp_path / "rb5_S_seed9").mkdir()
    (tmp_path / "rb5_S_seed9" / "spec.json").write_text("[not a spec]")  # unreadable: passed over
    with pytest.raises(RunError, match=r"nothing to resume: .* holds no run rb5_S_seed0; of the same R_b, mode and "
                                       r"seed, rb5_S_kT0.003_seed0 has kT 0.003 \(asked 0.0\): give its options"):
        trainer.check_resumable(spec, tmp_path)
    trainer.check_resumable(replace(spec, kT=0.003), tmp_path)  # there: train checks its spec


def _spawn_adjustment_failing_at(generation: int):
    """neat-python's spawn adjustment, raising as it did in rb5_N_kT0.01_seed1 when breeding from `generation`."""
    adjust, calls = neat.DefaultReproduction._adjust_spawn_exact, itertools.count()

    def _adjust_spawn_exact(self, spawn_amounts, pop_size, min_species_size):  # neat-python's name: it is checked
        if next(calls) == generation:
            raise RuntimeError(f"Internal error adjusting spawn counts: could not match pop_size={pop_size}")
        return adjust(self, spawn_amounts, pop_size, min_species_size)
    return _adjust_spawn_exact


def test_a_run_neat_python_cannot_carry_on_ends_early_with_what_it_trained(tmp_path, monkeypatch, capsys):
    """As rb5_N_kT0.01_seed1 of data/noise: past its checkpoint (generation 5), the run cannot breed from
    generation 7 of 12 (here forced). It ends there, finished, with its 8 generations as they were, the last
    one's best kept as a snapshot (shipped as final_genome.json); a resume leaves it alone."""
    spec = RunSpec(mode="S", seed=0, **SMALL)
    reference = read_csv(train(spec, tmp_path / "ref", progress=False) / "history.csv")
    monkeypatch.setattr(neat.DefaultReproduction, "_adjust_spawn_exact", _spawn_adjustment_failing_at(7))
    folder = train(spec, tmp_path, progress=False, checkpoint_every=5)
    assert "ended early: neat-python could not breed from generation 7" in capsys.readouterr().err
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["finished"] and meta["generations_done"] == 8
    assert meta["ended_early"].endswith("could not match pop_size=30")
    history = read_csv(folder / "history.csv")
    assert history == reference[:8]
    last = json.loads((folder / "genomes" / "gen_00007.json").read_text())
    assert last["generation"] == 7 and last["fitness"] == float(history[7]["best"])
    assert json.loads((folder / "best_genome.json").read_text())["fitness"] == max(float(r["best"]) for r in history)
    assert not (folder / "checkpoint.pkl").exists()
    before = {f: f.read_bytes() for f in folder.rglob("*") if f.is_file()}
    monkeypatch.undo()
    train(spec, tmp_path, resume=True, progress=False)
    assert {f: f.read_bytes() for f in folder.rglob("*") if f.is_file()} == before


def test_any_other_neat_python_error_fails_the_run_naming_the_generation(tmp_path, monkeypatch):
    def reproduce(*args, **kwargs):
        raise RuntimeError("Fitness not assigned to genome 12")

    monkeypatch.setattr(neat.DefaultReproduction, "reproduce", reproduce)
    with pytest.raises(RunError, match=r"rb5_S_seed0, generation 0: Fitness not assigned to genome 12$"):
        train(RunSpec(mode="S", seed=0, **SMALL), tmp_path, progress=False)
    assert not (tmp_path / "rb5_S_seed0").exists()  # failed before its first checkpoint: nothing to resume


@pytest.mark.parametrize("mode, seed", [("S", 6), ("N", 7)])
def test_fast_path_trains_the_same_run_byte_for_byte(tmp_path, mode, seed):
    """Compiled speciation and reused policies (fast, the default) against neat-python's own code."""
    spec = RunSpec(rb=5.0, mode=mode, seed=seed, generations=60, population=100, steps=300)
    fast = train(spec, tmp_path / "fast", progress=False)
    stock = train(spec, tmp_path / "stock", progress=False, fast=False)
    assert _files(fast) == _files(stock)
    assert (fast / "config.ini").read_bytes() == (stock / "config.ini").read_bytes()
    assert int(read_csv(fast / "history.csv")[-1]["species"]) >= 3
