"""Hostile input, generated: every numeric flag of every command, and JSON run files and genomes of any shape.

Each is refused in one line (exit 2), or it runs and what it prints is physically meaningful: finite numbers,
whole stroke periods that fit in the steps simulated, a speed no swimmer exceeds, and a stroke only where the
arms swing (sign policies at any body size, shipped genomes at body sizes they were not trained for: most of
them stop). Deterministic (derandomized, no example database) and modest in size, so that CI runs the same
examples every time in about a minute.
"""

from __future__ import annotations

import json
import math
import tempfile
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from biflag.analysis.circular import MIN_NET
from biflag.cli import main
from biflag.data import results
from biflag.model import metrics
from biflag.model.kernel import simulate
from biflag.model.params import ANALYSIS_STEPS, MAX_RB, TRANSIENT, Params
from biflag.model.policies import compile_genome, load_config, sign_policy
from biflag.model.trajectory import Trajectory
from biflag.storage import genome_from_dict, load_genome, read_csv, read_json
from biflag.training.runfiles import RunSpec

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
    max_leaves=8,
)
SPEC = {"rb": 5.0, "mode": "S", "seed": 0, "generations": 3, "population": 20, "steps": 300, "jitter": 0.1,
        "snapshot_every": 100, "reward": "speed", "reward_args": {}, "kT": 0.0}

#: Numbers of every kind: huge, tiny, special, and those at the model's bounds (R_b's 8/3, kT's, the circle's).
numbers = st.one_of(
    st.integers(-10**30, 10**30), st.floats(allow_nan=True, allow_infinity=True), st.floats(-20, 20),
    st.sampled_from([0, 1, -1, 5e-324, 1e-3, 8 / 3, Params().max_kT, 0.7, 1e6, 1e200, 1e308]),
)


def fuzz(examples: int):
    """Hypothesis settings for a fuzz: deterministic, no deadline (the machine may be loaded), `examples` cases."""
    return settings(max_examples=examples, derandomize=True, database=None, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def run(argv: list[str], capsys) -> tuple[int, str]:
    """Exit status and stdout of the command line; a refusal must be one line on stderr."""
    capsys.readouterr()
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse: a float for an integer flag
        status = exc.code
    out, err = capsys.readouterr()
    assert status in (0, 2), (argv, err)
    if status == 2:
        assert err.startswith("biflag: error:") and err.count("\n") == 1, (argv, err)
    return status, out


def assert_meaningful_stroke(m: dict) -> None:
    """simulate --json: finite, at least two whole periods inside the steps after the transient, d_power - d_recov
    = v T, and no faster than a lone flagellum bead dragged with f_max (v0), which no swimmer outruns."""
    assert all(math.isfinite(v) for v in m.values() if isinstance(v, float)), m
    assert m["periods"] >= 2 and m["period"] > 0, m
    assert m["periods"] * m["period"] <= (m["steps"] - TRANSIENT) * m["dt"] * (1 + 1e-9), m
    assert m["frequency"] * m["period"] == pytest.approx(1, rel=1e-12), m
    assert m["d_power"] - m["d_recov"] == pytest.approx(m["speed"] * m["period"], rel=1e-6, abs=1e-12), m
    assert abs(m["speed"]) < Params(R_b=m["rb"]).v0, m


@fuzz(40)
@given(st.sampled_from(sorted(SPEC)), json_values)
def test_a_spec_file_with_any_field_value_is_a_spec_or_a_value_error(key, value):
    try:
        spec = RunSpec.from_dict({**SPEC, key: value})
    except ValueError:
        return
    assert spec.population >= 20 and spec.steps >= 1 and math.isfinite(spec.rb) and math.isfinite(spec.jitter)
    assert 0 <= spec.kT <= spec.params.max_kT and 8 / 3 < spec.rb <= MAX_RB


@fuzz(30)
@given(json_values)
def test_any_json_is_a_spec_or_a_value_error(value):
    try:
        RunSpec.from_dict(value)
    except ValueError:
        pass


@fuzz(30)
@given(st.sampled_from(["key", "nodes", "connections"]), json_values)
def test_a_genome_record_with_any_field_value_is_a_genome_or_a_value_error(key, value):
    record = {"key": 1, "fitness": 0.1, "nodes": [{"key": 0, "bias": 0.0, "response": 1.0, "activation": "tanh",
                                                 "aggregation": "sum"}],
              "connections": [{"in": -1, "out": 0, "weight": 0.5, "enabled": True, "innovation": 0}]}
    try:
        genome_from_dict({**record, key: value})
    except ValueError:
        pass


_SHIPPED = results.DATA / "runs" / "rb5_S_seed0" / "best_genome.json"


@pytest.mark.skipif(not _SHIPPED.exists(), reason="data/ holds no trained runs")
@fuzz(30)
@given(st.one_of(
    st.tuples(st.sampled_from(["rb", "mode", "generation", "fitness", "key", "nodes", "connections"]), json_values),
    st.tuples(st.sampled_from(["node bias", "node response", "connection weight", "connection in"]), numbers),
))
def test_a_genome_file_with_any_field_value_is_simulated_meaningfully_or_refused(tmp_path, capsys, field_value):
    """The genome file simulate reads: any value of a field, top-level or of its first node or connection."""
    field, value = field_value
    record = json.loads(_SHIPPED.read_text())
    if " " in field:
        part, key = field.split()
        record[f"{part}s"][0][key] = value
    else:
        record[field] = value
    genome = tmp_path / "genome.json"
    genome.write_text(json.dumps(record))
    status, out = run(["simulate", "--policy", "genome", "--genome", str(genome), "--json"], capsys)
    if status == 0:
        assert_meaningful_stroke(json.loads(out))


_SIMULATE = ["--rb", "--la", "--lb", "--ca", "--steps", "--jitter", "--seed", "--kT"]


@fuzz(40)
@given(st.sampled_from(_SIMULATE), numbers)
def test_any_number_given_to_simulate_is_simulated_meaningfully_or_refused(capsys, flag, value):
    if flag == "--steps" and isinstance(value, int) and value > 20_000:
        value = value % 20_000  # long simulations are allowed, and slow: keep the fuzzing fast
    status, out = run(["simulate", "--steps", "8000", "--json", f"{flag}={value!r}"], capsys)
    if status == 0:
        assert_meaningful_stroke(json.loads(out))


def assert_a_stroke_or_a_refusal(argv: list[str], traj: Trajectory, capsys) -> None:
    """`simulate --json argv`, which swims `traj`: refused in one line where the metrics find no stroke
    (`metrics.NoStroke`), else a meaningful stroke whose arms swing: (l12 + l13)/2 moves by at least the floor
    in every stretch of three periods, back from the end to the transient."""
    status, out = run(["simulate", "--json", *argv], capsys)
    try:
        expected = metrics.stroke_metrics(traj)
    except metrics.NoStroke:
        assert status == 2, argv
        return
    assert status == 0, argv
    m = json.loads(out)
    assert m == {**expected, "kT": 0.0, "seed": 0}, argv  # the command swam this trajectory
    assert_meaningful_stroke(m)
    arm = traj.arm_lengths[TRANSIENT:, :2].mean(axis=1)
    n = math.ceil(3 * m["period"] / traj.params.dt)
    swings = [np.ptp(arm[k : k + n + 1]) for k in range(len(arm) - 1 - n, -1, -n)]
    assert min(swings) >= metrics.MIN_SWING * traj.params.R_f, (argv, min(swings))


#: Body sizes: the trained ones, and any from just above the 8/3 R_f where the arms' range closes.
body_sizes = st.one_of(st.sampled_from([3.0, 4.0, 5.0, 6.0, 7.0, 8.0]), st.floats(2.67, 12.0))


@st.composite
def sign_policies(draw: st.DrawFn) -> tuple[float, float, float, float]:
    """(R_b, l_a, l_b, c_a), l_b around the body-flagellum arm's range (where f23 switches): a few swim, most stop."""
    rb = draw(body_sizes)
    params = Params(R_b=rb)
    l_b = params.l_bf_min + draw(st.floats(-0.5, 1.5)) * (params.l_bf_max - params.l_bf_min)
    return rb, draw(st.floats(-10, 5)), l_b, draw(st.floats(-1, 3))


@fuzz(100)  # cheap, and enough to meet a stopped swimmer the old stroke detection took for a stroke
@example(policy=(7.0, -4.05, 8.97, -0.79))  # issue 34: at rest by step 3000, once reported as 4.99 % efficient
@given(policy=sign_policies())
def test_a_sign_policy_at_any_body_size_is_a_stroke_whose_arms_swing_or_refused(capsys, policy):
    rb, l_a, l_b, c_a = policy
    traj = simulate(sign_policy(l_a, l_b, c_a), Params(R_b=rb), ANALYSIS_STEPS)
    assert_a_stroke_or_a_refusal([f"--rb={rb!r}", f"--la={l_a!r}", f"--lb={l_b!r}", f"--ca={c_a!r}"], traj, capsys)


@pytest.mark.parametrize("kT", ["4.1e-4", "0.01"])
def test_issue_34s_swimmer_at_rest_under_noise_is_refused_in_every_realization(capsys, kT):
    """Under noise its arms jitter by far more than MIN_SWING: they must swing by more than the noise moves them."""
    for seed in range(4):
        status, _ = run(["simulate", "--json", "--rb", "7", "--la=-4.05", "--lb", "8.97", "--ca=-0.79", "--kT", kT,
                         "--seed", str(seed)], capsys)
        assert status == 2, seed


_GENOMES = sorted(path.parent.name for path in (results.DATA / "runs").glob("*/best_genome.json"))


@pytest.mark.skipif(not _GENOMES, reason="data/ holds no trained runs")
@fuzz(30)
@example(name="rb5_S_seed0", rb=6.0)  # issue 34: at rest, once reported as 5.10 % efficient
@given(name=st.sampled_from(_GENOMES or ["none"]), rb=body_sizes)
def test_a_shipped_genome_at_any_body_size_is_a_stroke_whose_arms_swing_or_refused(capsys, name, rb):
    path = results.DATA / "runs" / name / "best_genome.json"
    mode = read_json(path)["mode"]
    traj = simulate(compile_genome(load_genome(path), load_config(mode), mode), Params(R_b=rb), ANALYSIS_STEPS)
    assert_a_stroke_or_a_refusal(["--policy", "genome", "--genome", str(path), "--any-rb", f"--rb={rb!r}"], traj,
                                 capsys)


_CIRCULAR = {"--rb": "5", "--radius": "2.5", "--period": "55"}


@fuzz(40)
@example(flag="--period", value=1e-300)  # issue 34.9: printed a speed of 4.7e298
@example(flag="--center y", value=6.7e153)  # printed rounding as a speed of 5e-17
@given(st.sampled_from([*_CIRCULAR, "--center x", "--center y"]), numbers)
def test_any_number_given_to_circular_moves_the_body_meaningfully_or_is_refused(capsys, flag, value):
    options = {**_CIRCULAR, "--center": ["9", "3.5"]}
    if flag.startswith("--center"):
        options["--center"][flag.endswith("y")] = repr(value)
    else:
        options[flag] = repr(value)
    argv = ["circular", "--json", f"--rb={options['--rb']}", f"--radius={options['--radius']}",
            f"--period={options['--period']}", "--center", *options["--center"]]
    status, out = run(argv, capsys)
    if status == 0:
        c = json.loads(out)
        assert all(math.isfinite(v) for v in c.values() if isinstance(v, float)), c
        assert c["d_power"] > 0 and 2.2250738585072014e-308 <= abs(c["speed"]) < Params(R_b=c["rb"]).v0, c
        assert abs(c["speed"] * c["period"]) >= MIN_NET * (c["d_power"] + c["d_recov"]), c  # no rounding as a speed
        assert c["d_power"] - c["d_recov"] == pytest.approx(c["speed"] * c["period"], rel=1e-9), c


#: train's numeric options (the reward's parameters through --reward-arg), and the reward each needs.
_TRAIN = {"--rb": "speed", "--seed": "speed", "--generations": "speed", "--population": "speed", "--steps": "speed",
          "--jitter": "speed", "--kT": "speed", "--threads": "speed", "--dipole-max": "speed-dipole",
          "--reward-arg penalty": "efficiency", "--reward-arg min_speed": "stroke-efficiency"}
_SIZES = {"--generations": (1, 4), "--population": (20, 30), "--steps": (1, 300)}  # in range: (lowest, how many)


@fuzz(25)
@example(flag="--dipole-max", value=-1e300)  # issue 34.10: overflowed at generation 0, after making its folder
@given(st.sampled_from(sorted(_TRAIN)), numbers)
def test_any_number_given_to_train_trains_meaningfully_or_is_refused(capsys, flag, value):
    if flag in _SIZES and isinstance(value, int) and value > _SIZES[flag][0] + _SIZES[flag][1]:
        low, span = _SIZES[flag]
        value = low + value % span  # large sizes are refused by test_cli; keep training fast here
    with tempfile.TemporaryDirectory() as out:
        argv = ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--generations", "2", "--population", "20",
                "--steps", "300", "--out", out, "--reward", _TRAIN[flag]]
        argv += ["--reward-arg", f"{flag.split()[1]}={value!r}"] if " " in flag else [f"{flag}={value!r}"]
        if flag != "--dipole-max" and _TRAIN[flag] == "speed-dipole":
            argv += ["--dipole-max", "1"]
        status, printed = run(argv, capsys)
        folders = [p for p in Path(out).iterdir() if not p.name.startswith(".")]
        if status == 2:
            assert not folders, (argv, folders)  # nothing left by a refused or failed run
        else:
            (folder,) = folders
            assert printed.strip() == str(folder)
            history = read_csv(folder / "history.csv")
            assert history and all(math.isfinite(float(r[k])) for r in history for k in ("best", "mean", "std"))


_SWEEP = ["--rb", "--seeds", "--generations", "--population", "--steps", "--jitter", "--kT", "--dipole-max"]


@fuzz(25)
@given(st.sampled_from(_SWEEP), numbers)
def test_any_number_given_to_sweep_is_a_sweep_of_valid_runs_or_refused(capsys, monkeypatch, tmp_path, flag, value):
    """Up to the cluster: the specs it would train (the cluster and the runs are test_sweep's)."""
    from biflag.training import sweep

    asked = []
    monkeypatch.setattr(sweep, "connect", lambda scheduler: nullcontext())
    monkeypatch.setattr(sweep, "run_sweep", lambda specs, out, client: asked.extend(specs) or [])
    if flag == "--seeds" and isinstance(value, int) and value > 50:
        value = value % 50  # a large sweep is refused by sweep_specs' bound; keep the list short here
    argv = ["sweep", "--rb", "5", "--mode", "S", "N", "--seeds", "2", "--out", str(tmp_path), f"{flag}={value!r}"]
    if flag == "--dipole-max":
        argv += ["--reward", "speed-dipole"]
    status, _ = run(argv, capsys)
    if status == 0:
        assert asked and len({s.name for s in asked}) == len(asked)
        assert all(0 <= s.kT <= s.params.max_kT and math.isfinite(s.jitter) for s in asked)


@pytest.mark.parametrize("flag", ["--seed", "--steps", "--population"])
def test_an_integer_flag_refuses_a_float(flag, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["train", "--rb", "5", "--mode", "S", "--seed", "0", flag, "1e20"])
    assert exit_.value.code == 2 and capsys.readouterr().err.count("\n") == 1
