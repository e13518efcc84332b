"""`python -m biflag.data.results`: shipped data is re-approved only on purpose, a shipped run is never replaced, a
shipping cut short is finished by the same command; symbolic links, stray files, broken manifests, a deleted study
and an index that is not what its run folders give are TamperedData; `results.runs` matches R_b, the mode and the
study's protocol exactly.

Everything runs on copies in tmp_path of three shipped runs (data/ itself is only read).
"""

import hashlib
import itertools
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from biflag import storage
from biflag.data import results
from biflag.storage import MANIFEST, read_manifest
from biflag.training.runfiles import RunSpec
from biflag.training.trainer import train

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


def tree(folder):
    """Every file and folder under folder, hidden ones included, by relative path: a file's content, a folder's None."""
    return {p.relative_to(folder): p.read_bytes() if p.is_file() else None for p in sorted(folder.rglob("*"))}


def rehash(data, name):
    """Write data/name's new checksum into data's manifest, as an edit followed by `sha256sum` would."""
    digest = hashlib.sha256((data / name).read_bytes()).hexdigest()
    lines = (data / MANIFEST).read_text().splitlines()
    (data / MANIFEST).write_text("".join(f"{digest}  {name}\n" if line.endswith(f"  {name}") else f"{line}\n"
                                         for line in lines))


def variant(run, runs, fitness=None, meta=(), **changes):
    """A copy of the finished run folder `run` in runs, its spec changed (spec.json and metadata.json's), under its
    new spec's name; its best genome's fitness and metadata fields changed too if given."""
    spec = RunSpec.from_dict({**RunSpec.from_dict(json.loads((run / "spec.json").read_text())).to_dict(), **changes})
    folder = shutil.copytree(run, runs / spec.name)
    old = json.loads((folder / "metadata.json").read_text())
    if changes:
        (folder / "spec.json").write_text(json.dumps(spec.to_dict()))
        old["spec"] = spec.to_dict()
    (folder / "metadata.json").write_text(json.dumps({**old, **dict(meta)}))
    if fitness is not None:
        best = json.loads((folder / "best_genome.json").read_text())
        (folder / "best_genome.json").write_text(json.dumps({**best, "fitness": fitness}))
    return folder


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


# -- a shipped run is never replaced, and the readers select the study's protocol ------------------------------


def test_shipping_refuses_a_run_of_a_shipped_name_trained_otherwise_and_writes_nothing(copy, tmp_path, capsys):
    """The issue's case: a 2-generation rb5_S_seed0 shipped over the paper's, which it then beat as `best_run`."""
    train(RunSpec(rb=5.0, mode="S", seed=0, generations=2, population=20, steps=500), tmp_path / "X", progress=False)
    before = snapshot(copy)
    code, out, err = cli(tmp_path / "X", copy, capsys=capsys)
    shipped, ours = copy / "runs" / "rb5_S_seed0" / "spec.json", tmp_path / "X" / "rb5_S_seed0" / "spec.json"
    assert code == 2 and out == "" and err.count("\n") == 1
    assert f"{shipped} and {ours}" in err and "generations 2000 and 2" in err and "steps 10000 and 500" in err
    assert "a shipped run is never replaced" in err
    assert snapshot(copy) == before
    results.verify(copy)
    assert results.best_run(5, "S", copy).spec.generations == 2000


@pytest.mark.parametrize("change, meta, named", [
    ({"steps": 9999}, {}, "steps 10000 and 9999"), ({"population": 99}, {}, "population 100 and 99"),
    ({"jitter": 0.05}, {}, "jitter 0.1 and 0.05"), ({"snapshot_every": 50}, {}, "snapshot_every 100 and 50"),
    ({"generations": 2001}, {"ended_early": "no room"}, "generations 2000 and 2001"),
    ({}, {"wall_time_s": 1.0}, "metadata.json: not what"),  # the same spec, trained again
], ids=lambda x: str(x))
def test_shipping_refuses_any_other_run_under_a_shipped_name(source, copy, tmp_path, capsys, change, meta, named):
    runs = tmp_path / "runs"
    variant(source / "rb5_S_seed1", runs, meta=meta, **change)
    before = snapshot(copy)
    code, out, err = cli(runs, copy, capsys=capsys)
    assert code == 2 and err.count("\n") == 1 and named in err and "a shipped run is never replaced" in err
    assert snapshot(copy) == before


def test_shipping_a_shipped_run_again_writes_nothing(source, copy, capsys):
    stamps = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in copy.rglob("*")}
    assert cli(source, copy, capsys=capsys)[:2] == (0, f"shipped {source} into {copy}: 3 runs in its index\n")
    assert {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in copy.rglob("*")} == stamps


def test_a_run_trained_otherwise_is_never_selected_unless_asked_for(source, copy, tmp_path, capsys):
    """Shorter runs under new names ship, but are not the study's: not its best run, nor a (R_b, mode) pair of it."""
    runs = tmp_path / "runs"
    short = variant(source / "rb5_S_seed0", runs, seed=7, steps=500, fitness=1.0)  # beats every real run
    variant(source / "rb5_N_seed0", runs, rb=9.0, steps=500)  # the only (9, N) run
    assert cli(runs, copy, capsys=capsys)[0] == 0
    assert [r.spec.seed for r in results.runs(5, "S", copy)] == [0, 1]
    assert results.best_run(5, "S", copy).spec.seed in (0, 1)
    assert [r.folder for r in results.runs(5, "S", copy, steps=500)] == [copy / "runs" / short.name]
    assert results.available(copy) == [(5.0, "N"), (5.0, "S")]
    with pytest.raises(results.MissingResult):
        results.runs(9, "N", copy)
    tie = tmp_path / "tie"
    shutil.rmtree(runs / "rb9_N_seed0")
    shutil.copytree(source / "rb5_S_seed0", runs / "rb5_S_seed0")
    results.ship(runs, tie)  # one run of each protocol: which is the study's is a guess
    with pytest.raises(ValueError, match="as many runs trained with steps (500|10000) as with steps (10000|500):"):
        results.runs(5, "S", tie)
    assert [r.spec.seed for r in results.runs(5, "S", tie, steps=10000)] == [0]


# -- the manifest knows its studies; the index is what its run folders give ---------------------------------------


@pytest.fixture
def with_study(source, copy):
    """The copy with the three runs shipped into copy/noise, a study of its own."""
    results.ship(source, copy / "noise")
    return copy


def test_the_data_folder_s_manifest_lists_each_study_by_its_manifest(with_study):
    listed = read_manifest(with_study)
    study = with_study / "noise"
    assert listed["noise/MANIFEST.sha256"] == hashlib.sha256((study / MANIFEST).read_bytes()).hexdigest()
    assert [name for name in listed if name.startswith("noise/")] == ["noise/MANIFEST.sha256"]
    results.verify(with_study)
    assert len(results.study_index(study)) == 3 and results.available(study) == [(5.0, "N"), (5.0, "S")]


@pytest.mark.parametrize("damage", ["deleted", "emptied", "runs removed, re-hashed", "index edited, re-hashed",
                                    "an unshipped study"])
def test_a_deleted_emptied_or_altered_study_is_tampered_data(with_study, tmp_path, damage):
    study = with_study / "noise"
    if damage == "deleted":
        shutil.rmtree(study)
    elif damage == "emptied":
        for entry in study.iterdir():
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
    elif damage == "runs removed, re-hashed":  # a consistent empty study in place of the shipped one
        shutil.rmtree(study / "runs")
        (study / "index.csv").write_text((study / "index.csv").read_text().splitlines(keepends=True)[0])
        (study / MANIFEST).write_text(f"{hashlib.sha256((study / 'index.csv').read_bytes()).hexdigest()}  index.csv\n")
    elif damage == "index edited, re-hashed":
        (study / "index.csv").write_text((study / "index.csv").read_text().replace(",speed,,0.0,", ",speed,,0.5,"))
        rehash(study, "index.csv")
    else:
        study = shutil.copytree(study, with_study / "rewards")
    checks = [lambda: results.verify(with_study), lambda: results.study_index(study),
              lambda: results.available(study), lambda: results.runs(5, "S", study)]
    for check in checks:
        with pytest.raises(results.TamperedData):
            check()


INDEX_DAMAGE = {  # each a change of data/index.csv's text (header and rows 5 N 0, 5 S 0, 5 S 1), then re-hashed
    "a duplicated row hiding a run": lambda t: t.replace(t.splitlines(True)[3], t.splitlines(True)[2]),
    "R_b 9: a phantom (9, N) pair": lambda t: t.replace("\n5.0,N,0,", "\n9.0,N,0,"),
    "a seed changed": lambda t: t.replace("\n5.0,S,1,", "\n5.0,S,4,"),
    "kT 0.5": lambda t: t.replace("\n5.0,S,0,speed,,0.0,", "\n5.0,S,0,speed,,0.5,"),
    "a best fitness changed": lambda t: t.replace(t.splitlines()[2].split(",")[7], "0.5", 1),
    "an extra column": lambda t: "".join(line.replace("\n", ",x\n") for line in t.splitlines(True)),
    "CRLF line ends": lambda t: t.replace("\n", "\r\n"),
    "columns in another order": lambda t: t.replace("rb,mode,", "mode,rb,", 1),
}


@pytest.mark.parametrize("damage", INDEX_DAMAGE)
def test_an_index_that_is_not_what_its_run_folders_give_is_tampered_data(copy, damage):
    """Even with its checksum re-hashed into the manifest, as an edit followed by `sha256sum` leaves it."""
    table = copy / "index.csv"
    text = table.read_bytes().decode()
    table.write_bytes(INDEX_DAMAGE[damage](text).encode())
    assert table.read_bytes() != text.encode()
    rehash(copy, "index.csv")
    checks = [lambda: results.index(copy), lambda: results.study_index(copy), lambda: results.available(copy),
              lambda: results.runs(5, "S", copy), lambda: results.best_run(5, "N", copy), lambda: results.verify(copy)]
    for check in checks:
        with pytest.raises(results.TamperedData, match=re.escape(f"{table}, line ")):
            check()


# -- --manifest: no new file, no empty path -------------------------------------------------------------------


@pytest.mark.parametrize("stray, named", [("notes.txt", "notes.txt"), ("extra.csv", "extra.csv"),
                                          ("runs/rb5_S_seed0/notes.json", "runs/rb5_S_seed0/notes.json"),
                                          ("noise/index.csv", "noise")])
def test_the_manifest_command_refuses_a_file_its_manifest_does_not_list(copy, capsys, stray, named):
    (copy / stray).parent.mkdir(exist_ok=True)
    (copy / stray).write_text("a,b\n1,2\n")
    before = snapshot(copy)
    code, out, err = cli("--manifest", copy, "--force", copy, capsys=capsys)
    assert code == 2 and err.count("\n") == 1 and f"{copy / named}: not in {copy / MANIFEST}" in err
    assert snapshot(copy) == before
    (copy / stray).unlink()
    assert cli("--manifest", copy, "--force", copy, capsys=capsys)[0] == 0


@pytest.mark.parametrize("argv", [["--manifest", "", "--force", ""], ["", "{copy}"], ["{source}", ""]],
                         ids=["--manifest ''", "RUNS ''", "DATA ''"])
def test_an_empty_path_is_refused(argv, source, copy, capsys, monkeypatch):
    """An empty path would name the current folder: `--manifest "" --force ""` re-approved it, tampering included."""
    changed = tamper(copy)
    monkeypatch.chdir(copy)
    before = snapshot(copy)
    code, out, err = cli(*(a.format(copy=copy, source=source) for a in argv), capsys=capsys)
    assert code == 2 and err.count("\n") == 1 and "an empty path names no folder" in err
    assert snapshot(copy) == before
    with pytest.raises(results.TamperedData, match=re.escape(f"{changed}: changed since it was shipped")):
        results.verify(copy)


# -- a shipping cut short is finished by the same command -----------------------------------------------------


class Killed(BaseException):
    """kill -9 at a write of a shipping: nothing after it runs."""


def kill_at(monkeypatch, point):
    """Make the write number `point` (from 0) of the next shipping the moment it is killed: a file written
    atomically (`write_atomic`, which then leaves half its temporary file) or a folder renamed into place."""
    count, write, rename = itertools.count(), storage.write_atomic, os.rename

    def killed(function):
        def at(path, *args):
            if next(count) == point:
                if function is write:
                    Path(path).parent.joinpath(f".{Path(path).name}.killed.tmp").write_bytes(b"half")
                raise Killed
            return function(path, *args)
        return at

    monkeypatch.setattr(storage, "write_atomic", killed(write))
    monkeypatch.setattr(results, "write_atomic", killed(write))
    monkeypatch.setattr(results.os, "rename", killed(rename))


@pytest.mark.parametrize("into", ["a new folder", "a new study", "a study shipped before"])
def test_a_shipping_killed_at_any_write_is_finished_by_the_same_command(source, shipped, tmp_path, monkeypatch,
                                                                        capsys, into):
    """After a kill at each write in turn, the same command ends with the tree (hidden files included) of a
    shipping never killed; in between, a reader sees the runs shipped before, or TamperedData."""
    first = tmp_path / "first"  # the runs shipped before, into the study shipped before
    shutil.copytree(source / NAMES[0], first / NAMES[0])

    def prepare(root):
        """The data folder (root) and the folder in it that the shipping writes into."""
        if into == "a new folder":
            return root, root
        shutil.copytree(shipped, root)
        if into == "a study shipped before":
            results.ship(first, root / "noise")
        return root, root / "noise"

    twin, target = prepare(tmp_path / "twin")
    results.ship(source, target)
    expected = tree(twin)
    for point in itertools.count():
        root, target = prepare(tmp_path / f"killed_at_{point}")
        before = results.study_index(target)
        with monkeypatch.context() as patch:
            kill_at(patch, point)
            try:
                results.ship(source, target)
                break  # no write left to kill the shipping at
            except Killed:
                pass
        try:
            assert results.study_index(target) == before
        except results.TamperedData:
            pass
        code, out, err = cli(source, target, capsys=capsys)
        assert (code, err) == (0, ""), (point, err)
        assert tree(root) == expected, point
        results.verify(root)
    assert point >= 7 * (len(NAMES) - len(before))  # each new run's six files and its folder's rename


def test_what_a_shipping_cut_short_leaves_names_the_folders_to_remove(source, copy, tmp_path, monkeypatch, capsys):
    runs, other = tmp_path / "runs", tmp_path / "other"
    for seed in (5, 6):
        variant(source / "rb5_S_seed0", runs, seed=seed)
    shutil.copytree(runs / "rb5_S_seed5", other / "rb5_S_seed5")
    with monkeypatch.context() as patch:
        kill_at(patch, 2 * 7)  # both run folders in place, the index and the manifest not yet written
        with pytest.raises(Killed):
            results.ship(runs, copy)
    left = f"{copy / 'runs' / 'rb5_S_seed5'}, {copy / 'runs' / 'rb5_S_seed6'}: not shipped"
    with pytest.raises(results.TamperedData, match=re.escape(left) + ".*remove them"):
        results.verify(copy)
    code, _, err = cli(other, copy, capsys=capsys)  # another shipping: its own run may be there, not the other
    assert code == 2 and f"{copy / 'runs' / 'rb5_S_seed6'}: not shipped" in err and "seed5" not in err
    assert cli(runs, copy, capsys=capsys)[0] == 0
    assert [r.spec.seed for r in results.runs(5, "S", copy)] == [0, 1, 5, 6]
