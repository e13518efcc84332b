import json
import subprocess
import sys

import pytest

from biflag.cli import main

KEYS = {"rb", "steps", "dt", "period", "frequency", "speed", "fitness", "power", "power_ratio", "efficiency",
        "dipole_mean", "d_power", "d_recov"}


def test_simulate_json_has_the_promised_keys(capsys):
    assert main(["simulate", "--rb", "5", "--policy", "sign", "--la", "-5", "--lb", "8", "--ca", "1.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert KEYS <= out.keys()
    assert out["rb"] == 5 and out["steps"] == 13000 and out["speed"] > 0


def test_simulate_table_gives_physical_units(capsys):
    assert main(["simulate", "--rb", "5", "--steps", "8000"]) == 0
    table = capsys.readouterr().out
    assert "1/s" in table and "um/s" in table


def test_simulate_a_trained_genome(tmp_path, capsys):
    assert main(["train", "--rb", "5", "--mode", "S", "--seed", "0", "--generations", "3", "--population", "10",
                 "--steps", "300", "--out", str(tmp_path)]) == 0
    genome = tmp_path / "rb5_S_seed0" / "best_genome.json"
    capsys.readouterr()
    main(["simulate", "--rb", "5", "--policy", "genome", "--genome", str(genome), "--steps", "300", "--json"])
    captured = capsys.readouterr()
    # a 3-generation network may well not stroke periodically: then a one-line error, status 2
    assert captured.out or captured.err.startswith("biflag: error:")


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
    ],
)
def test_bad_input_exits_2_with_one_line(argv):
    proc = subprocess.run([sys.executable, "-m", "biflag.cli", *argv], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith("biflag: error:") and proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr


def test_corrupt_genome_file_is_named(tmp_path):
    bad = tmp_path / "g.json"
    bad.write_text("{ not json")
    proc = subprocess.run([sys.executable, "-m", "biflag.cli", "simulate", "--policy", "genome", "--genome", str(bad),
                           "--mode", "S"], capture_output=True, text=True)
    assert proc.returncode == 2 and str(bad) in proc.stderr


def test_circular_json(capsys):
    assert main(["circular", "--rb", "5", "--radius", "2.5", "--center", "9", "3.5", "--period", "55", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"speed", "d_power", "d_recov"} <= out.keys()
    assert out["d_power"] - out["d_recov"] == pytest.approx(out["speed"] * 55, rel=1e-9)
    assert main(["circular", "--rb", "5", "--radius", "-1", "--center", "9", "3.5", "--period", "55"]) == 2
