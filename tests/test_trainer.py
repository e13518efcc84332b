"""A sensed run (the steering task, docs/steering.md) trains as every run does: same seed, same bits; kill -9 and
resume byte-identical; its shipped best re-simulates to its recorded fitness."""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from test_training import _TRAIN, _files

from biflag.data import results
from biflag.model import rewards
from biflag.storage import read_csv
from biflag.training.runfiles import RunSpec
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

