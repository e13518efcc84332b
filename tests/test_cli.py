import contextlib
import ctypes
import errno
import fcntl
import json
import math
import os
import re
import shlex
import signal
import subprocess
import sys

import pytest
from conftest import wait_until
from numba.core.compiler_lock import global_compiler_lock

from biflag import storage
from biflag.cli import main
from biflag.data import results

KEYS = {"rb", "steps", "dt", "period", "frequency", "speed", "fitness", "power", "power_ratio", "efficiency",
        "dipole_mean", "d_power", "d_recov", "kT", "seed"}


def test_simulate_json_has_the_promised_keys(capsys):
    assert main(["simulate", "--rb", "5", "--policy", "sign", "--la", "-5", "--lb", "8", "--ca", "1.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert KEYS <= out.keys()
    assert out["rb"] == 5 and out["steps"] == 13000 and out["speed"] > 0


def test_simulate_table_gives_physical_units(capsys):
    assert main(["simulate", "--rb", "5", "--steps", "8000"]) == 0
    table = capsys.readouterr().out
    assert "1/s" in table and "um/s" in table


def test_simulate_with_thermal_noise_is_seeded(capsys):
    runs = []
    for seed in (1, 1, 2):
        assert main(["simulate", "--rb", "5", "--kT", "0.001", "--seed", str(seed), "--json"]) == 0
        runs.append(json.loads(capsys.readouterr().out))
    assert runs[0] == runs[1] != runs[2]
    assert runs[0]["kT"] == 0.001 and runs[0]["seed"] == 1 and runs[0]["speed"] > 0


def test_train_with_thermal_noise_names_its_run_by_kT(tmp_path, capsys):
    assert main(["train", "--rb", "5", "--mode", "S", "--seed", "0", "--generations", "3", "--population", "20",
                 "--steps", "300", "--kT", "0.01", "--out", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "rb5_S_kT0.01_seed0" / "spec.json").read_text())["kT"] == 0.01


def test_train_writes_a_genome_that_simulate_reads(tmp_path, capsys):
    assert main(["train", "--rb", "4", "--mode", "S", "--seed", "0", "--generations", "3", "--population", "20",
                 "--steps", "300", "--out", str(tmp_path)]) == 0
    genome = tmp_path / "rb4_S_seed0" / "best_genome.json"
    assert json.loads(genome.read_text())["mode"] == "S"


def test_a_sensed_run_trains_with_toward_and_its_genome_says_what_it_senses(tmp_path, capsys):
    assert main(["train", "--rb", "5", "--mode", "N", "--seed", "0", "--generations", "2", "--population", "20",
                 "--steps", "300", "--sense", "direction", "--directions", "2", "--out", str(tmp_path)]) == 0
    folder = tmp_path / "rb5_N_toward_sense-direction_D2_seed0"
    spec = json.loads((folder / "spec.json").read_text())
    assert (spec["reward"], spec["sense"], spec["directions"]) == ("toward", "direction", 2)
    assert json.loads((folder / "best_genome.json").read_text())["sense"] == "direction"
    assert re.search(r"^num_inputs *= 5$", (folder / "config.ini").read_text(), re.M)


def test_simulate_gives_a_sensed_genome_its_light(tmp_path, capsys):
    """The speed-trained N best of data/, its f13 also linked to sin psi: simulate reads that it senses, and the
    light it is given turns it."""
    record = json.loads((results.DATA / "runs" / "rb5_N_seed0" / "best_genome.json").read_text())
    links = [{"in": i, "out": 1, "weight": 0.5, "enabled": True, "innovation": 10**6 - i} for i in (-4, -5)]
    genome = tmp_path / "sensed.json"
    genome.write_text(json.dumps({**record, "connections": record["connections"] + links, "sense": "direction"}))
    speeds = []
    for light in ("90", "90", "-90"):
        assert main(["simulate", "--policy", "genome", "--genome", str(genome), "--light", light, "--json"]) == 0
        speeds.append(json.loads(capsys.readouterr().out)["speed"])
    assert speeds[0] == speeds[1] != speeds[2]


ROOT = results.DATA.parent


@pytest.mark.skipif(not results.available(), reason="data/ holds no trained runs")
def test_simulate_a_shipped_genome_at_its_own_body_size(capsys):
    run = results.Run(sorted((results.DATA / "runs").glob("rb*"))[0])
    assert main(["simulate", "--policy", "genome", "--genome", str(run.folder / "best_genome.json"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rb"] == run.spec.rb  # read from the genome, not the --rb default
    assert KEYS <= out.keys() and out["speed"] > 0
    other = ["simulate", "--policy", "genome", "--genome", str(run.folder / "best_genome.json"), "--json",
             "--rb", str(run.spec.rb + 1), "--any-rb"]
    main(other)  # asked for explicitly: not refused (the genome may well not stroke there)
    assert "trained at" not in capsys.readouterr().err
    assert main(other[:-1]) == 2 and f"trained at R_b = {run.spec.rb:g}" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--rb", "0.5"],
        ["simulate", "--rb", "nan"],
        ["simulate", "--policy", "genome"],
        ["simulate", "--policy", "genome", "--genome", "/no/such/file.json"],
        ["simulate", "--steps", "0"],
        ["train", "--rb", "5", "--mode", "Q", "--seed", "0"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--population", "0"],
        ["simulate", "--bogus"],
        ["simulate", "--policy", "genome", "--genome", "{root}/data/runs/rb5_S_seed0/best_genome.json", "--rb", "6"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--reward", "bogus"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--dipole-max", "1"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--reward-arg", "dipole_max"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--jitter", "-1"],
        ["simulate", "--jitter", "-1"],
        ["simulate", "--jitter", "nan"],
        ["simulate", "--seed=-1", "--jitter", "0.1"],
        ["simulate", "--policy", "genome", "--genome", "{root}/data"],
        ["simulate", "--steps", "100000000000000000000"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--population", "5", "--out", "{tmp}"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--population", "100000000", "--out", "{tmp}"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--steps", "100000000000000000000", "--out", "{tmp}"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--out", ""],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--out", "{root}/README.md"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--out", "{root}/README.md/runs"],
        ["sweep", "--rb", "5", "--seeds", "0"],
        ["sweep", "--rb", "5", "5", "--seeds", "1"],
        ["sweep", "--rb", "5", "--seeds", "1", "--scheduler", "tcp://127.0.0.1:9"],
        ["sweep", "--rb", "5", "--seeds", "1", "--out", "/proc/runs"],
        ["sweep", "--rb", "5", "--seeds", "1", "--out", "{tmp}", "--record", "/proc/no/timing.json"],
        ["sweep", "--rb", "5", "--seeds", "1", "--out", "{tmp}", "--record", "{tmp}"],
        ["circular", "--rb", "5", "--radius", "2.5", "--center", "1e300", "4", "--period", "55"],
        ["simulate", "--kT", "-1e-3"],
        ["simulate", "--kT", "nan"],
        ["simulate", "--kT", "inf"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--kT", "-1"],
        ["sweep", "--rb", "5", "--mode", "S", "--seeds", "1", "--kT", "nan"],
        ["simulate", "--kT", "1e6"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--kT", "1e300"],
        ["simulate", "--rb", "2"],
        ["simulate", "--jitter", "1e200"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--jitter", "1e200", "--population", "20", "--steps",
         "300"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--reward", "efficiency", "--reward-arg", "penalty=1",
         "--reward-arg", "penalty=2"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--reward", "speed-dipole", "--dipole-max", "1",
         "--reward-arg", "dipole_max=5"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--reward", "efficiency", "--reward-arg", "penalty=x"],
        ["sweep", "--rb", "5", "5.0000001", "--mode", "S", "--seeds", "1"],
        ["circular", "--rb", "5", "--radius", "0", "--center", "9", "3.5", "--period", "55"],
        ["circular", "--rb", "5", "--radius", "5e-324", "--center", "9", "3.5", "--period", "55"],
        ["circular", "--rb", "5", "--radius", "2.5", "--center", "9", "3.5", "--period", "1e308"],
        ["circular", "--rb", "5", "--radius", "2.5", "--center", "9", "3.5", "--period", "1e-300"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--threads", "0"],
        ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--sense", "direction"],
        ["sweep", "--rb", "5", "--mode", "S", "--seeds", "1", "--sense", "direction", "--out", "{tmp}"],
        ["simulate", "--light", "90"],
    ],
)
def test_bad_input_exits_2_with_one_line(argv, tmp_path):
    """Refused in one line, and nothing written: run in an empty folder, whose default --out is runs/."""
    argv = [a.replace("{tmp}", str(tmp_path)).replace("{root}", str(ROOT)) for a in argv]
    proc = subprocess.run([sys.executable, "-m", "biflag.cli", *argv], capture_output=True, text=True, cwd=tmp_path,
                          timeout=600)  # only against a hang: an unreachable scheduler is reported after 10 s
    assert proc.returncode == 2
    assert proc.stderr.startswith("biflag: error:") and proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr and "Warning" not in proc.stderr
    assert not list(tmp_path.rglob("rb*"))  # refused, or failed, leaving no run folder


@pytest.mark.parametrize(
    "argv, message",
    [
        (["simulate", "--kT", "1e6"], "parameter kT must be non-negative and at most 0.8653 (where one step's thermal "
                                      "displacement of a flagellum bead, sqrt(2 kT mu_f dt), reaches 0.3 R_f"),
        (["train", "--rb", "5", "--mode", "S", "--seed", "0", "--kT", "1e300"], "kT must be non-negative and at most"),
        (["train", "--rb", "5", "--mode", "S", "--seed", "0", "--reward", "efficiency", "--reward-arg", "penalty=1",
          "--reward-arg", "penalty=2"], "penalty is given twice (--reward-arg penalty=1, --reward-arg penalty=2)"),
        (["train", "--rb", "5", "--mode", "S", "--seed", "0", "--reward", "speed-dipole", "--dipole-max", "1",
          "--reward-arg", "dipole_max=5"], "dipole_max is given twice (--reward-arg dipole_max=5, --dipole-max 1)"),
        (["sweep", "--rb", "5", "5.0000001", "--mode", "S", "--seeds", "1"], "would share the run folder rb5_S_seed0"),
        (["simulate", "--jitter", "1e200"], "overflow encountered in dot"),  # a warning outside the tests
        (["circular", "--rb", "5", "--radius", "5e-324", "--center", "9", "3.5", "--period", "55"],
         "circle radius must be a finite number of at least 0.001 R_f"),
        (["simulate", "--rb", "2.5"], "R_b must exceed 2.667"),
        (["circular", "--rb", "5", "--radius", "2.5", "--center", "9", "3.5", "--period", "1e-300"],
         "would swim at 2.598e+299, not below v0 = 0.5305"),
        (["train", "--rb", "5", "--mode", "S", "--seed", "0", "--threads", "0"], "threads must be from 1 to"),
        (["train", "--rb", "5", "--mode", "S", "--seed", "0", "--sense", "direction"],
         "mode S cannot turn, its f12 = f13 and its mirror symmetry forbid any net rotation"),
        (["train", "--rb", "5", "--mode", "N", "--seed", "0", "--reward", "toward"], "only a swimmer with a sensor"),
        (["simulate", "--light", "90"], "--light is what a sensed genome"),
    ],
)
def test_a_refusal_names_its_cause(argv, message, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path)] if argv[0] in ("train", "sweep") else argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not list(tmp_path.iterdir())


GENOME = {"key": 1, "nodes": [], "connections": []}


@pytest.mark.parametrize("content", ["{ not json", "[1, 2]", '{"key": 1, "nodes": [], "connections": '
                                     '[{"in": -1, "out": 7, "weight": 1.0, "enabled": true, "innovation": 1}]}',
                                     json.dumps({**GENOME, "mode": "S", "rb": [5]}),
                                     json.dumps({**GENOME, "mode": "S", "rb": True}),
                                     json.dumps({**GENOME, "mode": ["S"]}), json.dumps({**GENOME, "mode": "Q"})])
def test_corrupt_genome_file_is_named(tmp_path, content):
    bad = tmp_path / "g.json"
    bad.write_text(content)
    for mode in ([], ["--mode", "S"]):
        proc = subprocess.run([sys.executable, "-m", "biflag.cli", "simulate", "--policy", "genome", "--genome",
                               str(bad), "--rb", "5", *mode], capture_output=True, text=True)
        if '"mode"' in content and mode:
            continue  # --mode overrides the file's
        assert proc.returncode == 2 and str(bad) in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr


def test_circular_json(capsys):
    assert main(["circular", "--rb", "5", "--radius", "2.5", "--center", "9", "3.5", "--period", "55", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"speed", "d_power", "d_recov"} <= out.keys()
    assert out["d_power"] - out["d_recov"] == pytest.approx(out["speed"] * 55, rel=1e-9)
    assert main(["circular", "--rb", "5", "--radius", "-1", "--center", "9", "3.5", "--period", "55"]) == 2
    assert "at least 0.001 R_f" in capsys.readouterr().err


def test_a_full_disk_is_one_line_and_loses_nothing(tmp_path, monkeypatch, capsys):
    args = ["train", "--rb", "5", "--mode", "S", "--generations", "3", "--population", "20", "--steps", "300",
            "--out", str(tmp_path), "--seed"]
    assert main([*args, "0"]) == 0
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(storage.os, "fsync", full)
    capsys.readouterr()
    assert main([*args, "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("biflag: error: no space left on the device: ") and "rb5_S_seed1" in err
    assert err.count("\n") == 1
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file() and "seed1" not in str(p)} == before
    assert not list(tmp_path.rglob("*.tmp"))  # nothing half-written left behind


@pytest.mark.parametrize("code", [errno.EROFS, errno.EACCES])
def test_a_read_only_or_unwritable_out_is_refused_up_front(tmp_path, monkeypatch, capsys, code):
    def refuse(*args, **kwargs):
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(storage.tempfile, "mkstemp", refuse)  # as on a read-only mount (and for root, who may write)
    assert main(["train", "--rb", "5", "--mode", "S", "--seed", "0", "--out", str(tmp_path / "runs")]) == 2
    assert f"--out {tmp_path / 'runs'}: cannot write there ({os.strerror(code)})" in capsys.readouterr().err
    assert not (tmp_path / "runs" / "rb5_S_seed0").exists()


TRAIN = ["train", "--rb", "5", "--mode", "S", "--seed", "0", "--generations", "3", "--population", "20", "--steps",
         "300"]


def _typed(err: str) -> list[str]:
    """The command a message tells one to type (after "type "), as argv for main."""
    assert err.startswith("biflag: error: interrupted") and err.count("\n") == 1, err
    command = shlex.split(err.split(" type ", 1)[1])
    assert command[0] == "biflag"
    return command[1:]


def test_ctrl_c_says_what_to_type_and_that_command_continues(tmp_path, monkeypatch, capsys):
    from biflag.training import trainer

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    argv = [*TRAIN, "--out", str(tmp_path)]
    monkeypatch.setattr(trainer, "train", interrupt)  # before anything is written
    assert main(argv) == 130
    assert "nothing was written" in capsys.readouterr().err
    monkeypatch.undo()
    monkeypatch.setattr(trainer, "_write_outputs", interrupt)  # after spec.json and config.ini, before any output
    assert main(argv) == 130
    again = _typed(capsys.readouterr().err)
    assert again == [*argv, "--resume"]
    monkeypatch.undo()
    assert main(again) == 0 and (tmp_path / "rb5_S_seed0" / "best_genome.json").exists()
    monkeypatch.setattr("biflag.cli._simulate", interrupt)
    assert main(["simulate"]) == 130 and capsys.readouterr().err == "biflag: error: interrupted\n"


def test_ctrl_c_in_a_sweep_says_to_type_it_again_without_record(tmp_path, monkeypatch, capsys):
    from biflag.training import sweep

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep, "connect", interrupt)
    argv = ["sweep", "--rb", "5", "--mode", "S", "--seeds", "1", "--out", str(tmp_path)]
    for record in (["--record", str(tmp_path / "t.json")], [f"--rec={tmp_path / 't.json'}"], []):
        assert main([*argv[:3], *record, *argv[3:]]) == 130
        assert _typed(capsys.readouterr().err) == argv


def test_a_resume_of_a_run_that_is_not_there_says_so_and_why(tmp_path, capsys):
    assert main([*TRAIN, "--kT", "0.003", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    assert main([*TRAIN, "--kT", "0.01", "--out", str(tmp_path), "--resume"]) == 2
    err = capsys.readouterr().err
    assert "nothing to resume" in err and "holds no run rb5_S_kT0.01_seed0" in err
    assert "rb5_S_kT0.003_seed0 has kT 0.003 (asked 0.01)" in err and err.count("\n") == 1
    assert main([*TRAIN, "--rb", "6", "--out", str(tmp_path), "--resume"]) == 2
    assert "holds no run rb6_S_seed0; leave out --resume" in capsys.readouterr().err  # nothing similar to name
    assert sorted(p.name for p in tmp_path.iterdir()) == [".rb5_S_kT0.003_seed0.lock", "rb5_S_kT0.003_seed0"]


def test_a_non_finite_step_inside_the_kT_bound_is_one_line_naming_the_step(monkeypatch, capsys):
    """At the largest kT allowed the model integrates: the paper's policy, its stroke drowned (the noise moves the
    arms by more than the stroke over a period), is refused as no stroke in one line, not a non-finite step; should
    a number still leave the float range (here a NaN planted in the thermal kicks at step 123), the command ends
    with one line naming the step."""
    import numpy as np

    from biflag.model import kernel
    from biflag.model.params import Params

    top = repr(Params().max_kT)
    assert main(["simulate", "--kT", top, "--steps", "4000", "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no stroke" in err[0] and "finite" not in err[0]
    real = kernel.thermal_kicks

    def planted(entropy, steps):
        kicks = real(entropy, steps)
        kicks[123, 2] = np.nan
        return kicks

    monkeypatch.setattr(kernel, "thermal_kicks", planted)
    assert main(["simulate", "--kT", top, "--steps", "4000"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("biflag: error:") and "at step 123" in err and err.count("\n") == 1


@pytest.mark.parametrize("argv", [
    ["--threads", "0"], ["--threads", "1000000"], ["--threads=-1"], ["--rb", "1e308"],
    ["--reward", "speed-dipole", "--dipole-max=-1e300"],
])
def test_a_refused_run_leaves_no_folder_at_any_depth_of_out(argv, tmp_path, capsys):
    """Refused before anything is written, or failed at generation 0: no run folder, and none of --out's."""
    assert main([*TRAIN, *argv, "--out", str(tmp_path / "new" / "deep")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("biflag: error:") and err.count("\n") == 1, err
    assert "--threads" not in argv[0] or "threads must be from 1 to" in err
    assert not list(tmp_path.iterdir())


def test_minus_zero_prints_and_is_written_as_zero(tmp_path, capsys):
    def plain(x: float) -> bool:
        return x == 0 and math.copysign(1, x) == 1

    assert main(["simulate", "--kT", "-0", "--steps", "8000"]) == 0
    table = capsys.readouterr().out
    assert next(line for line in table.splitlines() if line.startswith("kT")).endswith(" 0  (0 K), seed 0"), table
    assert main(["simulate", "--kT", "-0", "--steps", "8000", "--json"]) == 0
    assert plain(json.loads(capsys.readouterr().out)["kT"])
    assert main([*TRAIN, "--kT=-0", "--reward", "efficiency", "--reward-arg", "penalty=-0", "--out",
                 str(tmp_path)]) == 0
    spec = json.loads((tmp_path / "rb5_S_efficiency_penalty0_seed0" / "spec.json").read_text())
    assert plain(spec["kT"]) and plain(spec["reward_args"]["penalty"])
    capsys.readouterr()
    assert main(["circular", "--radius", "2.5", "--center", "-0", "9", "--period", "55", "--json"]) == 0
    assert plain(json.loads(capsys.readouterr().out)["center"][0])


STARTUP = """import sys
class Interrupt:  # a Ctrl-C as {module} loads
    def find_spec(self, name, path=None, target=None):
        if name == {module!r}:
            raise KeyboardInterrupt
sys.meta_path.insert(0, Interrupt())
from biflag.cli import main  # what the biflag command runs
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize("command, module", [
    ("train", "numba"), ("train", "neat"), ("train", "biflag.training.trainer"), ("sweep", "distributed"),
    ("sweep", "numba"),
])
def test_ctrl_c_during_start_up_is_one_line(command, module, tmp_path):
    """While the libraries load, before the command has parsed its options even: one line, nothing written."""
    argv = [command, "--rb", "5", "--mode", "S", "--seed" if command == "train" else "--seeds", "1", "--out", "runs"]
    proc = subprocess.run([sys.executable, "-c", STARTUP.format(module=module), *argv], capture_output=True,
                          text=True, cwd=tmp_path, timeout=600)
    assert proc.returncode == 130, proc.stderr
    assert _typed(proc.stderr) == argv
    assert not list(tmp_path.iterdir())


def test_ctrl_c_while_numba_compiles_is_not_lost(monkeypatch, capsys):
    """numba's compiler calls Python back from C (llvmlite's object cache), where a KeyboardInterrupt is lost
    ("Exception ignored") and the run would go on: the Ctrl-C ends the command once the compile is done."""
    callback = ctypes.CFUNCTYPE(None)(lambda: signal.raise_signal(signal.SIGINT))

    def compile_then_run(args):
        with global_compiler_lock:
            callback()  # Ctrl-C, as the compiler calls back
        wait_until(lambda: False, "the Ctrl-C ending the command", timeout=60)

    monkeypatch.setattr("biflag.cli._simulate", compile_then_run)
    assert main(["simulate"]) == 130
    assert capsys.readouterr().err == "biflag: error: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # as it was


@pytest.mark.parametrize("group", [True, False], ids=["ctrl-c", "sigint-to-the-command"])
def test_ctrl_c_mid_sweep_is_one_line(group, tmp_path):
    """Ctrl-C signals the terminal's whole process group (the command, Dask, the runs); kill -INT the command
    alone. Either way one line, no warning of Dask's as it shuts down; a Ctrl-C ends the runs too."""
    argv = ["sweep", "--rb", "5", "--mode", "S", "--seeds", "2", "--generations", "300", "--population", "30",
            "--steps", "3000", "--out", str(tmp_path)]
    sweep = subprocess.Popen([sys.executable, "-m", "biflag.cli", *argv], stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
    try:
        wait_until(lambda: list(tmp_path.glob("rb5_S_seed*/spec.json")), "the sweep starting a run")
        (os.killpg if group else os.kill)(sweep.pid, signal.SIGINT)
        err = sweep.communicate(timeout=600)[1]  # against a hang only
        for path in tmp_path.glob(".*.lock") if group else []:
            with open(path) as lock:
                wait_until(lambda: _unlocked(lock), f"the run of {path.name} ending")
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(sweep.pid, signal.SIGKILL)  # what is left of it: the runs of a signal to the command alone
        sweep.wait()
    assert sweep.returncode == 130
    assert _typed(err) == argv


def _unlocked(file) -> bool:
    """Whether no process holds the lock on file (taking it and letting it go at once)."""
    try:
        fcntl.flock(file, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    fcntl.flock(file, fcntl.LOCK_UN)
    return True
