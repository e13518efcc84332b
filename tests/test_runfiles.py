"""The run spec: validation, names, old spec files; the run summary's reward column."""

import json
import math

import pytest

from biflag.model.params import MAX_JITTER
from biflag.training.runfiles import RunSpec, run_summary
from biflag.training.trainer import train


@pytest.mark.parametrize(
    "kwargs, message",
    [({"mode": "X"}, "unknown mode"), ({"population": 0}, "population"), ({"generations": -1}, "generations"),
     ({"rb": 0.5}, "must exceed"), ({"jitter": float("nan")}, "jitter"), ({"reward": "fastest"}, "unknown reward"),
     ({"reward_args": {"dipole_max": 1.0}}, "takes no parameters"),
     ({"jitter": math.nextafter(MAX_JITTER, 1.0)}, "overlapping beads"), ({"jitter": -0.0 - 1e-300}, "jitter")],
)
def test_bad_specs(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RunSpec(**{**dict(rb=5.0, mode="S", seed=0), **kwargs})


def test_the_largest_jitter_is_accepted():
    assert RunSpec(rb=5.0, mode="S", seed=0, jitter=MAX_JITTER).jitter == MAX_JITTER


def test_name_shows_the_reward_only_when_it_is_not_the_papers():
    assert RunSpec(rb=5.0, mode="S", seed=3).name == "rb5_S_seed3"  # shipped names stay as they are
    assert RunSpec(rb=5.0, mode="S", seed=3, reward="efficiency").name == "rb5_S_efficiency_seed3"
    two = {RunSpec(rb=8.0, mode="S", seed=0, reward="speed-dipole", reward_args={"dipole_max": x}).name
           for x in (-2, 1)}
    assert two == {"rb8_S_speed-dipole_dipole_max-2_seed0", "rb8_S_speed-dipole_dipole_max1_seed0"}


def test_reward_arguments_are_completed_with_their_defaults():
    spec = RunSpec(rb=5.0, mode="S", seed=0, reward="speed-dipole", reward_args={"dipole_max": 1})
    assert spec.reward_args == {"dipole_max": 1.0, "penalty": 0.01}
    assert spec.name == "rb5_S_speed-dipole_dipole_max1_seed0"  # defaults stay out of the name
    assert RunSpec.from_dict({**spec.to_dict(), "reward_args": {"dipole_max": 1}}) == spec
    other = RunSpec(rb=5.0, mode="S", seed=0, reward="efficiency", reward_args={"min_speed": 0.005})
    assert other.name == "rb5_S_efficiency_min_speed0.005_seed0"


def test_old_spec_files_read_with_their_old_names_and_new_defaults():
    old = {"rb": 5.0, "mode": "N", "seed": 2, "generations": 2000, "population": 100, "steps": 10000, "noise": 0.1,
           "snapshot_every": 100}
    spec = RunSpec.from_dict(old)
    assert spec.jitter == 0.1 and spec.reward == "speed" and spec.reward_args == {}
    assert RunSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    with pytest.raises(ValueError, match="unknown fields"):
        RunSpec.from_dict({**old, "viscosity": 2.0})
    with pytest.raises(ValueError, match="not a run spec"):
        RunSpec.from_dict([1, 2])


def test_summary_records_the_reward(tmp_path):
    spec = RunSpec(rb=5.0, mode="S", seed=0, generations=2, population=20, steps=300, reward="efficiency")
    row = run_summary(train(spec, tmp_path, progress=False))
    assert row["reward"] == "efficiency" and json.loads((tmp_path / spec.name / "spec.json").read_text())[
        "reward"] == "efficiency"
    assert row["reward_args"] == "min_speed=0.003 penalty=100"  # the defaults, as --reward-arg would take them


def test_k_realizations_need_noise_are_bounded_and_name_the_folder():
    assert RunSpec(rb=5.0, mode="S", seed=1, kT=0.01, realizations=8).name == "rb5_S_kT0.01_K8_seed1"
    assert RunSpec(rb=5.0, mode="S", seed=1, kT=0.01).name == "rb5_S_kT0.01_seed1"
    for bad in (0, 9, 2.0, True):
        with pytest.raises(ValueError, match="realizations"):
            RunSpec(rb=5.0, mode="S", seed=1, kT=0.01, realizations=bad)
    with pytest.raises(ValueError, match="kT > 0"):
        RunSpec(rb=5.0, mode="S", seed=1, realizations=2)
