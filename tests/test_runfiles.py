"""The run spec: validation (the steering task's too), names, old spec files; the run summary's reward and protocol
columns; metadata.json's shape."""

import json
import math
import re
import shutil

import pytest

from biflag.cli import main
from biflag.model.params import MAX_JITTER
from biflag.training.runfiles import (
    DIRECTIONS,
    INDEX_COLUMNS,
    MAX_GENERATIONS,
    RunSpec,
    index_columns,
    is_finished,
    read_metadata,
    run_summary,
)
from biflag.training.trainer import train


@pytest.mark.parametrize(
    "kwargs, message",
    [({"mode": "X"}, "unknown mode"), ({"population": 0}, "population"), ({"generations": -1}, "generations"),
     ({"rb": 0.5}, "must exceed"), ({"jitter": float("nan")}, "jitter"), ({"reward": "fastest"}, "unknown reward"),
     ({"reward_args": {"dipole_max": 1.0}}, "takes no parameters"),
     ({"jitter": math.nextafter(MAX_JITTER, 1.0)}, "overlapping beads"), ({"jitter": -0.0 - 1e-300}, "jitter"),
     ({"generations": 10**26}, "generations must be at most"), ({"generations": MAX_GENERATIONS + 1}, "at most")],
)
def test_bad_specs(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RunSpec(**{**dict(rb=5.0, mode="S", seed=0), **kwargs})


def test_the_largest_jitter_and_generations_are_accepted():
    assert RunSpec(rb=5.0, mode="S", seed=0, jitter=MAX_JITTER).jitter == MAX_JITTER
    assert RunSpec(rb=5.0, mode="S", seed=0, generations=MAX_GENERATIONS).generations == MAX_GENERATIONS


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


SMALL = RunSpec(rb=5.0, mode="S", seed=0, generations=2, population=20, steps=300)
BARE = {"finished": True}  # the whole of a metadata.json that only claims the run finished


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished small run's folder (copied by each test that changes it)."""
    return train(SMALL, tmp_path_factory.mktemp("runs"), progress=False)


@pytest.mark.parametrize("change, problem", [
    (BARE, "no spec, generations_done, wall_time_s, versions"),
    ({"spec": {**SMALL.to_dict(), "seed": 1}}, "its spec is not the run's spec.json"),
    ({"spec": {"rb": 5.0}}, "spec: not a run spec"),
    ({"finished": "true"}, "finished must be true or false"), ({"generations_done": True}, "generations_done"),
    ({"generations_done": 3}, "from 0 to 2"), ({"generations_done": 1}, "finished after 1 of 2 generations"),
    ({"wall_time_s": "1 s"}, "wall_time_s"), ({"wall_time_s": -1.0}, "wall_time_s"),
    ({"versions": ["numpy"]}, "versions"), ({"versions": {"numpy": 2}}, "versions"),
    ({"ended_early": 3}, "ended_early"), ({"ended_early": "no offspring", "finished": False}, "ended_early"),
])
def test_a_metadata_file_of_the_wrong_shape_is_refused_in_one_line_naming_it(finished, tmp_path, change, problem):
    """`{"finished": true}` in an unfinished run was taken at its word: `--resume` exited 0 doing nothing."""
    folder = shutil.copytree(finished, tmp_path / SMALL.name)
    meta = json.loads((folder / "metadata.json").read_text())
    (folder / "metadata.json").write_text(json.dumps(change if change is BARE else {**meta, **change}))
    message = re.escape(f"{folder / 'metadata.json'}: not a run's metadata (") + f".*{problem}"
    for read in (read_metadata, is_finished, run_summary):
        with pytest.raises(ValueError, match=message):
            read(folder)
    with pytest.raises(ValueError, match=message):
        train(SMALL, tmp_path, resume=True, progress=False)


def train_command(out, generations, capsys, *more) -> tuple[int, str]:
    """`biflag train` of SMALL's R_b, mode, seed, population and steps: its exit status and stderr."""
    argv = ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--generations", str(generations), "--population",
            "20", "--steps", "300", "--out", str(out), *more]
    try:
        status = main(argv)
    except SystemExit as exc:
        status = exc.code
    return status, capsys.readouterr().err


def test_resuming_a_run_whose_metadata_only_claims_it_finished_exits_2_naming_the_file(finished, tmp_path, capsys):
    folder = shutil.copytree(finished, tmp_path / SMALL.name)
    (folder / "metadata.json").write_text(json.dumps(BARE))
    status, err = train_command(tmp_path, 2, capsys, "--resume")
    assert status == 2 and err.count("\n") == 1 and f"{folder / 'metadata.json'}: not a run's metadata" in err


def test_too_many_generations_are_refused_before_anything_is_written(tmp_path, capsys):
    status, err = train_command(tmp_path / "new" / "deep", 10**26, capsys)
    assert status == 2 and err.count("\n") == 1 and "generations must be at most" in err
    assert not (tmp_path / "new").exists()


def test_metadata_as_training_writes_it_is_read(finished, tmp_path):
    folder = shutil.copytree(finished, tmp_path / SMALL.name)
    assert is_finished(folder) and read_metadata(folder)["generations_done"] == 2
    meta = json.loads((folder / "metadata.json").read_text())
    for change in ({"finished": False, "generations_done": 1}, {"generations_done": 1, "ended_early": "no room"}):
        (folder / "metadata.json").write_text(json.dumps({**meta, **change}))
        assert is_finished(folder) == change.get("finished", True)


STEER = dict(rb=5.0, mode="N", seed=1, reward="toward", sense="direction")


@pytest.mark.parametrize("kwargs, message", [
    ({"mode": "S"}, "mode S cannot turn, its f12 = f13 and its mirror symmetry forbid any net rotation"),
    ({"sense": "smell"}, "unknown sensor 'smell': choose from direction"), ({"sense": 3}, "a sensor's name"),
    ({"reward": "speed"}, "scored by the reward toward"), ({"sense": None}, "only a swimmer with a sensor sees"),
    ({"sense": None, "reward": "speed", "directions": 2}, "light directions of a sensed run"),
    ({"directions": 0}, "directions must be between 1 and 16"), ({"directions": 2.0}, "directions must be an integer"),
])
def test_a_steering_spec_needs_mode_n_a_known_sensor_and_the_reward_toward(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        RunSpec(**{**STEER, **kwargs})


def test_a_steering_run_is_named_by_its_sensor_and_an_unsensed_spec_file_is_as_it_was():
    spec = RunSpec(**STEER)
    assert spec.name == "rb5_N_toward_sense-direction_seed1" and spec.directions == DIRECTIONS
    assert RunSpec(**STEER, directions=2, kT=0.01, realizations=3).name == \
        "rb5_N_toward_sense-direction_D2_kT0.01_K3_seed1"
    assert RunSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    assert spec.to_dict()["sense"] == "direction" and spec.to_dict()["directions"] == DIRECTIONS
    paper = RunSpec(rb=5.0, mode="N", seed=1)
    assert list(paper.to_dict()) == ["rb", "mode", "seed", "generations", "population", "steps", "jitter",
                                     "snapshot_every", "reward", "reward_args", "kT", "realizations"]
    assert spec.config().genome_config.num_inputs == 5 and paper.config().genome_config.num_inputs == 3


def test_an_index_has_the_protocol_columns_of_its_runs_only(tmp_path):
    """Every shipped index (the paper's protocol) keeps its columns; a steering run's row says its sensor and its
    directions, a K-realization run's its K."""
    steer = run_summary(train(RunSpec(**STEER, generations=2, population=20, steps=100, directions=2), tmp_path,
                              progress=False))
    paper = run_summary(train(SMALL, tmp_path, progress=False))
    assert index_columns([paper]) == INDEX_COLUMNS
    assert index_columns([paper, steer]) == [*INDEX_COLUMNS, "sense", "directions"]
    assert (steer["sense"], steer["directions"], paper["sense"], paper["directions"]) == ("direction", 2, "", "")
    assert index_columns([{**paper, "realizations": 8}]) == [*INDEX_COLUMNS, "realizations"]
