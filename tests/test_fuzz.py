"""Hostile input, generated: JSON run files and genomes of any shape, and numbers of any size on the command line,
are refused with ValueError (exit 2, one line), never a traceback or a run on nonsense."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from biflag.cli import main
from biflag.runfiles import RunSpec
from biflag.storage import genome_from_dict

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=8,
)
SPEC = {"rb": 5.0, "mode": "S", "seed": 0, "generations": 3, "population": 20, "steps": 300, "jitter": 0.1,
        "snapshot_every": 100, "reward": "speed", "reward_args": {}}
numbers = st.one_of(st.integers(-10**30, 10**30), st.floats(allow_nan=True, allow_infinity=True))


@given(st.sampled_from(sorted(SPEC)), json_values)
def test_a_spec_file_with_any_field_value_is_a_spec_or_a_value_error(key, value):
    try:
        spec = RunSpec.from_dict({**SPEC, key: value})
    except ValueError:
        return
    assert spec.population >= 20 and spec.steps >= 1 and math.isfinite(spec.rb) and math.isfinite(spec.jitter)


@given(json_values)
def test_any_json_is_a_spec_or_a_value_error(value):
    try:
        RunSpec.from_dict(value)
    except ValueError:
        pass


@given(st.sampled_from(["key", "nodes", "connections"]), json_values)
def test_a_genome_record_with_any_field_value_is_a_genome_or_a_value_error(key, value):
    record = {"key": 1, "fitness": 0.1, "nodes": [{"key": 0, "bias": 0.0, "response": 1.0, "activation": "tanh",
                                                 "aggregation": "sum"}],
              "connections": [{"in": -1, "out": 0, "weight": 0.5, "enabled": True, "innovation": 0}]}
    try:
        genome_from_dict({**record, key: value})
    except ValueError:
        pass


_FLAGS = {
    "simulate": ["--rb", "--la", "--lb", "--ca", "--steps", "--jitter", "--seed"],
    "circular": ["--rb", "--radius", "--period"],
    "train": ["--rb", "--seed", "--generations", "--population", "--steps", "--jitter", "--dipole-max"],
}
_BASE = {
    "simulate": ["simulate", "--steps", "4000", "--json"],
    "circular": ["circular", "--rb", "5", "--radius", "2.5", "--center", "9", "3.5", "--period", "55", "--json"],
    "train": ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--generations", "1", "--population", "20",
              "--steps", "300"],
}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(sorted(_FLAGS)).flatmap(lambda c: st.tuples(st.just(c), st.sampled_from(_FLAGS[c]))),
       numbers)
def test_any_number_on_the_command_line_is_run_or_refused_in_one_line(tmp_path, capsys, command_flag, value):
    command, flag = command_flag
    if flag == "--steps" and isinstance(value, int) and value > 20_000 and command != "train":
        value = value % 20_000  # long simulations are allowed, and slow: keep the fuzzing fast
    if command == "train" and flag in ("--generations", "--steps", "--population") and isinstance(value, int) \
            and value > 50:
        value = 50 + value % 50  # large sizes are refused by the other tests; keep training fast here
    argv = [*_BASE[command], f"{flag}={value!r}"]  # --flag=VALUE, as a negative number must be written
    if command == "train":
        argv += ["--out", str(tmp_path / "runs"), "--resume"]
        if flag == "--dipole-max":
            argv += ["--reward", "speed-dipole"]
    capsys.readouterr()
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse: a float for an integer flag
        status = exc.code
    out, err = capsys.readouterr()
    assert status in (0, 2), (argv, err)
    if status == 2:
        assert err.startswith("biflag: error:") and err.count("\n") == 1, (argv, err)
    elif "--json" in argv:
        assert all(math.isfinite(v) for v in json.loads(out).values() if isinstance(v, float)), (argv, out)


@pytest.mark.parametrize("flag", ["--seed", "--steps", "--population"])
def test_an_integer_flag_refuses_a_float(flag, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--rb", "5", "--mode", "S", "--seed", "0", flag, "1e20"])
    assert exit_.value.code == 2 and capsys.readouterr().err.count("\n") == 1
