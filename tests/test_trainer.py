"""A sensed run (the steering task, docs/steering.md) trains as every run does: same seed, same bits; kill -9 and
resume byte-identical; its shipped best re-simulates to its recorded fitness. Every run keeps the bests of its last
LAST_BESTS generations, and ships them (issue 33.2), also when resumed from a checkpoint of the code before."""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from test_training import _TRAIN, _files, _interrupted

from biflag.data import results
from biflag.model import rewards
from biflag.model.policies import compile_genome, load_config
from biflag.storage import genome_from_dict, read_csv
from biflag.training import trainer
from biflag.training.protocol import generation_fitness
from biflag.training.runfiles import LAST_BESTS, RunSpec
from biflag.training.trainer import train

STEER = dict(rb=5.0, mode="N", reward="toward", sense="direction")


def test_a_sensed_run_is_the_same_bits_from_the_same_seed(tmp_path):
    spec = RunSpec(**STEER, seed=4, generations=6, population=20, steps=300, directions=3)
    a, b = (train(spec, tmp_path / side, progress=False) for side in "ab")
    c = train(RunSpec(**STEER, seed=5, generations=6, population=20, steps=300, directions=3), tmp_path / "c",
              progress=False)
    assert _files(a) == _files(b) != _files(c)


@pytest.mark.parametrize("spec", [
    RunSpec(**STEER, seed=3, generations=40, population=30, steps=600, directions=3),
    RunSpec(**STEER, seed=3, generations=40, population=30, steps=400, directions=2, kT=0.01, realizations=2),
], ids=["noise-free", "k-realizations"])
def test_a_sensed_run_resumed_after_kill_9_ends_like_an_uninterrupted_run(tmp_path, spec):
    """As tests/test_training.py's: killed in generation 9 (right after a checkpoint) and 31 (one past the last)."""
    reference = train(spec, tmp_path / "ref", progress=False, checkpoint_every=3)
    out = tmp_path / "killed"
    child = [sys.executable, "-c", _TRAIN, json.dumps(spec.to_dict()), str(out)]
    for pause in (9, 31):
        proc = subprocess.Popen([*child, str(pause)], stdout=subprocess.PIPE)
        assert proc.stdout.readline() == b"paused\n"
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait() == -signal.SIGKILL
        proc.stdout.close()
        assert int(read_csv(out / spec.name / "history.csv")[-1]["generation"]) == pause - pause % 3 - 1
    subprocess.run([*child, "-1"], check=True)
    assert _files(out / spec.name) == _files(reference)


def test_a_shipped_sensed_run_re_simulates_to_its_recorded_fitness(tmp_path):
    """Run.trajectory toward each light of the best genome's generation, the reward toward from each trajectory:
    their mean is the recorded fitness, bit for bit; runs() finds the run by the steering task."""
    spec = RunSpec(**STEER, seed=2, generations=5, population=20, steps=400, directions=3)
    train(spec, tmp_path / "runs", progress=False)
    results.ship(tmp_path / "runs", tmp_path / "data")
    [run] = results.runs(5.0, "N", tmp_path / "data", **results.STEERING_TASK)
    lights = run.lights()
    assert lights.shape == (3, 2)
    each = [rewards.fitness("toward", rewards.Integrals.of_trajectory(
        run.trajectory(spec.steps, direction=j), spec.steps, lights[j]))[0] for j in range(3)]
    assert np.mean(each) == run.best_record["fitness"]
    assert len(set(each)) == 3  # three lights, three swims


LAST = dict(rb=5.0, mode="S", seed=1, population=20, steps=200)


def _generations(folder):
    return sorted(int(p.stem[4:]) for p in (folder / "genomes").glob("gen_*.json"))


def test_a_run_keeps_the_best_of_each_of_its_last_generations_and_ships_them_in_one_file(tmp_path):
    """Each is its generation's best: it re-simulates to the history's best of that generation, bit for bit."""
    spec = RunSpec(**LAST, generations=LAST_BESTS + 5)
    folder = train(spec, tmp_path / "runs", progress=False)
    assert _generations(folder) == [0, *range(5, spec.generations)]  # snapshot_every 100, and the last 50
    results.ship(tmp_path / "runs", tmp_path / "data")
    run = results.Run(tmp_path / "data" / "runs" / spec.name)
    bests = run.last_bests()
    assert [b["generation"] for b in bests] == list(range(5, spec.generations))
    history = read_csv(folder / "history.csv")
    config = load_config("S", spec.population, run.file("config.ini"))
    for b in bests:
        policy = compile_genome(genome_from_dict(b), config, "S")
        assert generation_fitness([policy], spec, b["generation"])[0] == b["fitness"]
        assert b["fitness"] == float(history[b["generation"]]["best"])
    assert bests[-1] == run.final_record
    packed = json.loads(run.file("last_bests.json").read_text())
    distinct = {json.dumps({k: v for k, v in b.items() if k not in ("generation", "fitness")}) for b in bests}
    assert len(packed["genomes"]) == len(distinct) < len(bests)  # a genome best in several generations: once


def test_a_run_trained_before_the_last_bests_were_kept_ships_as_it_did(tmp_path):
    spec = RunSpec(**LAST, generations=LAST_BESTS + 5)
    folder = train(spec, tmp_path / "runs", progress=False)
    for gen in range(5, spec.generations - 1):  # what the code before kept: every 100th and the last
        (folder / "genomes" / f"gen_{gen:05d}.json").unlink()
    results.ship(tmp_path / "runs", tmp_path / "data")
    run = results.Run(tmp_path / "data" / "runs" / spec.name)
    assert run.last_bests() is None
    assert sorted(p.name for p in run.folder.iterdir()) == ["best_genome.json", "config.ini", "final_genome.json",
                                                            "history.csv", "metadata.json", "spec.json"]


@pytest.mark.parametrize("generations", [LAST_BESTS + 15, LAST_BESTS + 5], ids=["checkpoint-before", "within"])
def test_a_run_resumed_from_a_checkpoint_of_the_code_before_keeps_the_last_bests_from_there(tmp_path, monkeypatch,
                                                                                          generations):
    """The code before kept only the last generation's (LAST_BESTS = 1); its checkpoint at generation 10 is resumed
    by today's: the run ends as one trained by today's code, but for the bests of generations before 10."""
    spec = RunSpec(**LAST, generations=generations)
    reference = train(spec, tmp_path / "ref", progress=False)
    monkeypatch.setattr(trainer, "LAST_BESTS", 1)
    folder = _interrupted(spec, tmp_path / "resumed", monkeypatch)  # killed after its checkpoint at generation 10
    train(spec, tmp_path / "resumed", resume=True, progress=False)
    kept = [0, *range(max(10, generations - LAST_BESTS), generations)]
    assert _generations(folder) == kept
    assert {k: v for k, v in _files(folder).items() if "genomes" not in k} == \
        {k: v for k, v in _files(reference).items() if "genomes" not in k}
    assert all((folder / "genomes" / f"gen_{g:05d}.json").read_text() ==
               (reference / "genomes" / f"gen_{g:05d}.json").read_text() for g in kept)
    results.ship(tmp_path / "resumed", tmp_path / "data")
    bests = results.Run(tmp_path / "data" / "runs" / spec.name).last_bests()
    assert [b["generation"] for b in bests] == kept[1:]
