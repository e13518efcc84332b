import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from importlib.resources import files

import numpy as np
import pytest

from biflag import metrics, results
from biflag.model import population_integrals
from biflag.policies import compile_genome
from biflag.runfiles import RunSpec, generation_kicks, generation_start, load_config
from biflag.storage import load_genome, read_csv
from biflag.training import RunError, train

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
    spec = RunSpec(mode="S", seed=2, kT=0.01, **SMALL)
    folder = train(spec, tmp_path, progress=False)
    run = results.Run(folder)
    gen = run.best_record["generation"]
    integrals = population_integrals([run.policy()], spec.params, generation_start(spec, gen), spec.steps,
                                     kicks=generation_kicks(spec, gen))
    assert integrals.speed[0] == run.best_record["fitness"]
    assert metrics.fitness(run.trajectory(spec.steps), spec.steps) == run.best_record["fitness"]
    quiet = population_integrals([run.policy()], replace(spec, kT=0.0).params, generation_start(spec, gen), spec.steps)
    assert quiet.speed[0] != run.best_record["fitness"]


_TRAIN = (
    "import sys; from pathlib import Path; from biflag.runfiles import RunSpec; from biflag.training import train; "
    "train(RunSpec(rb=5.0, mode='N', seed=3, generations=60, population=30, steps=4000), "
    "Path(sys.argv[1]), resume=True, progress=False, checkpoint_every=3)"
)


def test_resume_after_kill_9_ends_like_an_uninterrupted_run(tmp_path):
    spec = RunSpec(rb=5.0, mode="N", seed=3, generations=60, population=30, steps=4000)
    reference = train(spec, tmp_path / "ref", progress=False, checkpoint_every=3)
    out = tmp_path / "killed"
    checkpoint = out / spec.name / "checkpoint.pkl"
    rng = np.random.default_rng(0)
    for _ in range(2):
        before = checkpoint.stat().st_mtime_ns if checkpoint.exists() else 0
        proc = subprocess.Popen([sys.executable, "-c", _TRAIN, str(out)])
        deadline = time.time() + 60
        while (not checkpoint.exists() or checkpoint.stat().st_mtime_ns == before) and time.time() < deadline:
            time.sleep(0.02)  # wait until this process itself is mid-run and checkpointing
        time.sleep(rng.uniform(0.0, 0.3))
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait() == -signal.SIGKILL  # killed mid-run, not after finishing
    subprocess.run([sys.executable, "-c", _TRAIN, str(out)], check=True)
    assert _files(out / spec.name) == _files(reference)
    meta = json.loads((out / spec.name / "metadata.json").read_text())
    assert meta["finished"] and meta["generations_done"] == 60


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
