"""`python -m biflag.data.results`: shipped data is re-approved only on purpose; symbolic links, stray files and broken
manifests are TamperedData; `results.runs` matches R_b and the mode exactly.

Everything runs on copies in tmp_path of three shipped runs (data/ itself is only read).
"""

import re
import shutil
import subprocess
import sys

import pytest

from biflag.data import results
from biflag.storage import MANIFEST, read_manifest

NAMES = ("rb5_S_seed0", "rb5_S_seed1", "rb5_N_seed0")


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """A RUNS folder of three finished runs as `biflag train` leaves them (the last generation's genome included)."""
    runs = tmp_path_factory.mktemp("runs")
    for name in NAMES:
        shutil.copytree(results.DATA / "runs" / name, runs / name)
        (runs / name / "genomes").mkdir()
        shutil.copy(runs / name / "final_genome.json", runs / name / "genomes" / "gen_01999.json")
        (runs / name / "final_genome.json").unlink()
    return runs


@pytest.fixture(scope="module")
def shipped(source, tmp_path_factory):
    data = tmp_path_factory.mktemp("shipped") / "data"
    results.ship(source, data)
    return data


@pytest.fixture
def copy(shipped, tmp_path):
    """A copy of the shipped data folder to tamper with."""
    return shutil.copytree(shipped, tmp_path / "data", symlinks=True)


def cli(*argv, capsys) -> tuple[int, str, str]:
    """results.main's exit status, stdout and stderr."""
    try:
        code = results.main([str(a) for a in argv])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def tamper(data):
    """Change one shipped file; the file."""
    path = data / "runs" / "rb5_S_seed1" / "best_genome.json"
    path.write_text(path.read_text().replace('"fitness": ', '"fitness": 1', 1))
    return path


def snapshot(folder):
    """Every file under folder with its content (to see that nothing was written)."""
    return {p: p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_shipping_copies_the_runs_byte_for_byte_as_data_holds_them(shipped):
    listed, original = read_manifest(shipped), read_manifest(results.DATA)
    assert sorted({name.split("/")[1] for name in listed if name.startswith("runs/")}) == sorted(NAMES)
    assert all(listed[name] == original[name] for name in listed if name.startswith("runs/"))
    results.verify(shipped)
    assert len(results.index(shipped)) == 3


def test_the_command_line_ships_into_a_new_folder_and_again_into_a_shipped_one(source, copy, tmp_path, capsys):
    target = tmp_path / "new" / "noise"
    code, out, err = cli(source, target, capsys=capsys)
    assert (code, err) == (0, "") and f"into {target}: 3 runs" in out
    results.verify(target)
    assert snapshot(target) == {target / p.relative_to(copy): content for p, content in snapshot(copy).items()}
    assert cli(source, copy, capsys=capsys)[0] == 0  # the Makefile's re-ship into data/
    results.verify(copy)


@pytest.mark.parametrize("argv", [
    ["--help", "{copy}"], ["--manfest", "{copy}"], ["/no/such/runs", "{copy}"], ["{source}", "{copy}", "extra"],
    ["--manifest", "{copy}"], ["--manifest", "{copy}", "--force", "{other}"], ["--force", "{copy}"], [],
    ["--man", "{copy}", "--force", "{copy}"], ["--manifest", "{copy}", "--force", "{copy}", "{source}"],
    ["{empty}", "{copy}"], ["{unfinished}", "{copy}"], ["{source}", "{copy}"], ["{broken}", "{copy}"],
], ids=lambda argv: " ".join(argv) or "no arguments")
def test_nothing_re_approves_a_changed_file_but_an_explicit_manifest_command(argv, source, copy, tmp_path, capsys):
    folders = {"copy": copy, "source": source, "other": tmp_path / "other", "empty": tmp_path / "empty",
               "unfinished": tmp_path / "unfinished", "broken": tmp_path / "broken"}
    (tmp_path / "other").mkdir()
    (tmp_path / "empty").mkdir()
    shutil.copytree(source / NAMES[0], tmp_path / "unfinished" / NAMES[0])
    (tmp_path / "unfinished" / NAMES[0] / "metadata.json").write_text('{"finished": false}')
    for name in NAMES:  # the last of its runs lacks its best genome
        shutil.copytree(source / name, tmp_path / "broken" / name)
    (tmp_path / "broken" / NAMES[-1] / "best_genome.json").unlink()
    changed = tamper(copy)
    before = snapshot(copy)
    code, out, err = cli(*(a.format(**folders) for a in argv), capsys=capsys)
    if argv[:1] == ["--help"]:
        assert code == 0 and out.startswith("usage: python -m biflag.data.results [-h] RUNS [DATA]\n") and err == ""
        assert "--manifest DIR --force DIR" in out
    else:
        assert code == 2 and out == "" and err.startswith("biflag.data.results: error: ") and err.count("\n") == 1
    assert snapshot(copy) == before
    with pytest.raises(results.TamperedData, match=re.escape(f"{changed}: changed since it was shipped")):
        results.verify(copy)
    assert not (tmp_path / "other" / MANIFEST).exists()


def test_the_explicit_manifest_command_re_approves(copy, capsys):
    tamper(copy)
    code, out, err = cli("--manifest", copy, "--force", f"{copy}/", capsys=capsys)
    assert (code, err) == (0, "") and f"wrote {copy / MANIFEST}" in out
    results.verify(copy)
    assert len(results.runs(5, "S", copy)) == 2


def test_a_folder_of_tables_only_can_be_re_approved(tmp_path, capsys):
    (tmp_path / "table.csv").write_text("a,b\n1,2\n")
    assert cli("--manifest", tmp_path, "--force", tmp_path, capsys=capsys)[0] == 0
    results.verify(tmp_path)


@pytest.mark.parametrize("damage", ["added run", "removed run", "edited index", "stray file in runs", "link"])
def test_the_manifest_command_refuses_an_inconsistent_folder(copy, damage, capsys):
    runs = copy / "runs"
    if damage == "added run":
        shutil.copytree(runs / "rb5_S_seed1", runs / "rb5_S_seed7")
    elif damage == "removed run":
        shutil.rmtree(runs / "rb5_S_seed1")
    elif damage == "edited index":
        (copy / "index.csv").write_text((copy / "index.csv").read_text().replace("\n5.0,S,0,", "\n5.0,S,3,"))
    elif damage == "stray file in runs":
        (runs / "notes.txt").write_text("hi\n")
    else:
        (runs / "rb5_S_seed0" / "best_genome.json").unlink()
        (runs / "rb5_S_seed0" / "best_genome.json").symlink_to(runs / "rb5_S_seed1" / "best_genome.json")
    before = (copy / MANIFEST).read_bytes()
    code, out, err = cli("--manifest", copy, "--force", copy, capsys=capsys)
    assert code == 2 and err.startswith("biflag.data.results: error: ") and err.count("\n") == 1
    assert (copy / MANIFEST).read_bytes() == before


def test_the_manifest_command_never_creates_a_folder(tmp_path, capsys):
    for target in (tmp_path / "none", tmp_path / "a" / "b"):
        code, _, err = cli("--manifest", target, "--force", target, capsys=capsys)
        assert code == 2 and f"--manifest {target}: no such folder" in err and not target.exists()
    assert sorted(tmp_path.iterdir()) == []


def test_shipping_refuses_data_with_files_but_no_manifest_and_writes_nothing(source, tmp_path, capsys):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "notes.txt").write_text("hi\n")
    code, _, err = cli(source, tmp_path / "data", capsys=capsys)
    assert code == 2 and "no MANIFEST.sha256" in err
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == ["notes.txt"]


def test_the_module_runs_as_a_command_without_a_traceback(tmp_path):
    stamp = (results.DATA / MANIFEST).stat().st_mtime_ns
    command = [sys.executable, "-m", "biflag.data.results"]
    done = subprocess.run([*command, "--help"], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0 and "--manifest DIR --force DIR" in done.stdout
    done = subprocess.run([*command, "/no/such/runs", str(tmp_path / "data")], capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr == "biflag.data.results: error: RUNS /no/such/runs: no such folder\n"
    assert (results.DATA / MANIFEST).stat().st_mtime_ns == stamp and not (tmp_path / "data").exists()


# -- symbolic links, stray files and broken manifests: TamperedData ----------------------------------------------


def every_check(data, path):
    """Each way of loading data: checked, verify, index, runs (reading every run's files)."""
    yield lambda: results.checked(path, data)
    yield lambda: results.verify(data)
    yield lambda: results.index(data)
    yield lambda: [(run.best_record, run.history) for mode in "SN" for run in results.runs(5, mode, data)]


@pytest.mark.parametrize("link", ["file", "run folder", "runs folder", "manifest"])
def test_a_symbolic_link_anywhere_is_tampered_data(copy, tmp_path, link):
    runs = copy / "runs"
    path = runs / "rb5_S_seed0" / "best_genome.json"
    if link == "file":  # seed 1's genome passed off as seed 0's
        path.unlink()
        path.symlink_to(runs / "rb5_S_seed1" / "best_genome.json")
        where = path
    elif link == "run folder":
        shutil.rmtree(runs / "rb5_S_seed0")
        (runs / "rb5_S_seed0").symlink_to(runs / "rb5_S_seed1")
        where = runs / "rb5_S_seed0"
    elif link == "runs folder":
        shutil.move(runs, tmp_path / "elsewhere")
        runs.symlink_to(tmp_path / "elsewhere")
        where = runs
    else:
        shutil.move(copy / MANIFEST, tmp_path / MANIFEST)
        (copy / MANIFEST).symlink_to(tmp_path / MANIFEST)
        where = copy / MANIFEST
    for check in every_check(copy, path):
        with pytest.raises(results.TamperedData, match=re.escape(f"{where}: a symbolic link")):
            check()


def test_a_file_not_in_the_manifest_is_tampered_data(copy):
    stray = copy / "runs" / "rb5_S_seed0" / "notes.json"
    stray.write_text("{}\n")
    for check in every_check(copy, stray):
        with pytest.raises(results.TamperedData, match=re.escape(str(stray)) + ": not (shipped|in)"):
            check()
    stray.unlink()
    (copy / "runs" / "rb5_S_seed0" / MANIFEST).write_text("")  # a manifest is a file like any other below the top
    with pytest.raises(results.TamperedData, match="rb5_S_seed0/MANIFEST.sha256: not shipped"):
        results.verify(copy)


@pytest.mark.parametrize("damage", ["garbage line", "binary", "folder", "empty", "not hex", "parent path",
                                    "absolute path", "duplicate"])
def test_every_broken_manifest_is_tampered_data_naming_it(copy, damage):
    manifest = copy / MANIFEST
    lines = manifest.read_text().splitlines(keepends=True)
    if damage == "garbage line":
        manifest.write_text("".join(lines[:3]) + "not a checksum line\n" + "".join(lines[3:]))
    elif damage == "binary":
        manifest.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe\x00" * 40)
    elif damage == "folder":
        manifest.unlink()
        manifest.mkdir()
        (manifest / "x").write_text("")
    elif damage == "empty":
        manifest.write_text("")
    elif damage == "not hex":
        manifest.write_text("".join(lines[:-1]) + "z" * 64 + lines[-1][64:])
    else:
        digest, name = lines[0].split("  ")
        name = {"parent path": f"runs/../{name}", "absolute path": f"/{name}", "duplicate": name}[damage]
        manifest.write_text("".join(lines) + f"{digest}  {name}")
    for check in every_check(copy, copy / "index.csv"):
        with pytest.raises(results.TamperedData, match=re.escape(str(manifest))):
            check()


# -- runs: R_b and the mode exactly ---------------------------------------------------------------------------


def test_runs_matches_the_body_size_exactly(shipped):
    assert [r.spec.seed for r in results.runs(5, "S", shipped)] == [0, 1]
    assert [r.spec.rb for r in results.runs(5.0, "N", shipped)] == [5.0]
    for rb in (4.9999999, 5.0000001, 5 + 1e-12):
        with pytest.raises(results.MissingResult, match="no trained runs"):
            results.runs(rb, "S", shipped)


@pytest.mark.parametrize("mode", ["*", "?", "[SN]", "s", "SN", ""])
def test_runs_accepts_only_the_modes_s_and_n(shipped, mode):
    with pytest.raises(ValueError, match=re.escape(f"unknown mode '{mode}'")):
        results.runs(5, mode, shipped)
