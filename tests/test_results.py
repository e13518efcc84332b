"""Shipping runs into a data folder, and loading them back through the checked door (`biflag.data.results`)."""

import ast
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from biflag import storage
from biflag.data import results
from biflag.storage import MANIFEST, read_csv, read_manifest


def test_ship_copies_finished_runs_without_checkpoints(shipped):
    names = sorted(p.name for p in (shipped / "runs").iterdir())
    assert names == ["rb5_S_seed0", "rb5_S_seed1"]
    assert not list(shipped.rglob("*.pkl"))
    assert [r["seed"] for r in read_csv(shipped / "index.csv")] == ["0", "1"]
    assert results.available(shipped) == [(5.0, "S")]


def test_a_shipped_run_copied_back_ships_as_it_is(shipped, tmp_path):
    """How a sweep resumes across machines: the data folder's runs copied back into its run folder are finished
    (training leaves them alone) and ship again to the same bytes, beside the newly finished runs."""
    runs = shutil.copytree(shipped / "runs", tmp_path / "runs")
    shutil.rmtree(runs / "rb5_S_seed1")
    (runs / "rb5_S_seed0" / "final_genome.json").unlink()
    with pytest.raises(ValueError, match="rb5_S_seed0/genomes: missing, so the run cannot be shipped"):
        results.ship(runs, tmp_path / "refused")
    assert not (tmp_path / "refused").exists()
    shutil.copy(shipped / "runs" / "rb5_S_seed0" / "final_genome.json", runs / "rb5_S_seed0")
    results.ship(runs, tmp_path / "again")
    again = tmp_path / "again" / "runs" / "rb5_S_seed0"
    assert {p.name: p.read_bytes() for p in again.iterdir()} == {
        p.name: p.read_bytes() for p in (shipped / "runs" / "rb5_S_seed0").iterdir()}


def test_best_run_is_the_one_whose_analysed_genome_scored_highest(shipped):
    best = results.best_run(5.0, "S", shipped)
    assert best.best_record["fitness"] == max(r.best_record["fitness"] for r in results.runs(5.0, "S", shipped))


def test_a_run_that_ended_early_ships_and_says_why(shipped, tmp_path):
    runs = shutil.copytree(shipped / "runs", tmp_path / "runs")
    meta = runs / "rb5_S_seed1" / "metadata.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "ended_early": "neat-python could not reproduce"}))
    results.ship(runs, tmp_path / "data")
    assert {r.spec.seed: r.ended_early for r in results.runs(5.0, "S", tmp_path / "data")} == {
        0: None, 1: "neat-python could not reproduce"}


def test_importing_results_does_not_load_dask_or_training():
    code = "import sys, biflag.data.results; print(sorted(m for m in ('dask', 'distributed', 'biflag.training.trainer', " \
           "'biflag.training.sweep') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.fixture
def copy(shipped, tmp_path):
    """A copy of the shipped data folder to tamper with."""
    return shutil.copytree(shipped, tmp_path / "data")


def test_ship_writes_a_manifest_of_every_file(shipped):
    listed = read_manifest(shipped)
    assert sorted(listed) == sorted(p.relative_to(shipped).as_posix() for p in shipped.rglob("*")
                                    if p.is_file() and p.name != MANIFEST)
    results.verify(shipped)


@pytest.mark.parametrize("damage", ["weight", "cut history", "config", "spec"])
def test_a_changed_shipped_file_is_refused_naming_it(copy, damage):
    folder = copy / "runs" / "rb5_S_seed1"
    if damage == "weight":
        path = folder / "best_genome.json"
        record = json.loads(path.read_text())
        record["connections"][0]["weight"] += 0.01
        path.write_text(json.dumps(record))
    elif damage == "cut history":
        path = folder / "history.csv"
        path.write_text("".join(path.read_text().splitlines(keepends=True)[:20]))
    else:
        path = folder / f"{damage}.ini" if damage == "config" else folder / "spec.json"
        path.write_text(path.read_text() + "\n")
    with pytest.raises(results.TamperedData, match=f"{path}: changed since it was shipped"):
        for run in results.runs(5.0, "S", copy):
            run.best_record, run.history, run.policy()
    with pytest.raises(results.TamperedData, match=str(path)):
        results.verify(copy)


def test_the_index_is_checked_against_the_run_folders(copy):
    shutil.rmtree(copy / "runs" / "rb5_S_seed0")
    with pytest.raises(results.TamperedData, match="rb5_S_seed0/.*shipped, but missing"):
        results.available(copy)
    shutil.copytree(copy / "runs" / "rb5_S_seed1", copy / "runs" / "rb5_S_seed0")  # seed 1 passed off as seed 0
    with pytest.raises(results.TamperedData, match="rb5_S_seed0/.*: changed since it was shipped"):
        results.index(copy)
    shutil.copytree(copy / "runs" / "rb5_S_seed1", copy / "runs" / "rb5_S_seed7")
    with pytest.raises(results.TamperedData, match="rb5_S_seed7: not shipped"):
        results.runs(5.0, "S", copy)


def test_a_deliberate_reship_rewrites_the_manifest(copy):
    (copy / MANIFEST).unlink()
    with pytest.raises(results.TamperedData, match="MANIFEST.sha256: missing"):
        results.runs(5.0, "S", copy)
    storage.write_manifest(copy)
    assert len(results.runs(5.0, "S", copy)) == 2


def test_a_garbled_manifest_is_named(copy):
    (copy / MANIFEST).write_text("not a checksum line\n")
    with pytest.raises(ValueError, match="MANIFEST.sha256, line 1: not a sha256sum line"):
        results.available(copy)


def test_runs_of_several_reward_arguments_share_seeds_and_come_sorted_by_seed():
    study = results.DATA / "rewards"
    found = results.runs(5.0, "S", study, reward="speed-dipole")
    seeds = [r.spec.seed for r in found]
    assert len(seeds) > len(set(seeds)) and seeds == sorted(seeds)  # several bounds X per seed


def _code_sources() -> dict[str, str]:
    """Every module of the package and the code of every notebook, by name."""
    root = Path(__file__).resolve().parent.parent
    sources = {str(p.relative_to(root)): p.read_text() for p in (root / "biflag").rglob("*.py")}
    for nb in (root / "notebooks").glob("*.ipynb"):
        cells = json.loads(nb.read_text())["cells"]
        sources[str(nb.relative_to(root))] = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
    return sources


def test_only_results_names_an_index_file():
    """The one checked door: no module or notebook but `results` builds a path to an index.csv (docstrings may
    mention it), so every read of data/ goes through `results.index` and the manifest."""
    named = [name for name, source in _code_sources().items() if name != "biflag/data/results.py"
             for node in ast.walk(ast.parse(source))
             if isinstance(node, ast.Constant) and node.value == "index.csv"]
    assert not named, f"reads an index.csv around biflag.data.results: {named}"


def test_a_study_without_shipped_runs_has_no_rows_and_an_emptied_index_is_tampered(shipped, tmp_path):
    assert results.study_index(tmp_path / "nothing_shipped_yet") == []
    copy = tmp_path / "copy"
    shutil.copytree(shipped, copy)
    (copy / "index.csv").write_text("")
    with pytest.raises(results.TamperedData):
        results.study_index(copy)


def test_a_study_folder_with_files_but_no_manifest_is_tampered_not_empty(shipped, tmp_path):
    """What a first shipping cut short leaves (run folders, no index, no manifest) is not "nothing shipped"."""
    assert results.study_index(tmp_path) == []  # an empty folder: nothing shipped yet
    cut = shutil.copytree(shipped, tmp_path / "cut")
    (cut / "index.csv").unlink()
    (cut / MANIFEST).unlink()
    with pytest.raises(results.TamperedData, match="MANIFEST.sha256: missing"):
        results.study_index(cut)


def test_a_study_folder_that_is_itself_a_link_is_tampered(shipped, tmp_path):
    """A consistent folder linked in place of a study's: refused, like a link anywhere inside one."""
    study = tmp_path / "rewards"
    study.symlink_to(shipped, target_is_directory=True)
    with pytest.raises(results.TamperedData, match="a symbolic link"):
        results.runs(5.0, "S", study)


def test_verify_checks_the_folders_shipped_on_their_own_too(shipped, tmp_path):
    """A sub-folder with a manifest of its own is listed in its parent's manifest by that manifest's checksum
    only, and `verify` checks its files against its own."""
    data = shutil.copytree(shipped, tmp_path / "data")
    study = shutil.copytree(shipped, data / "study")
    with pytest.raises(results.TamperedData, match="data/study: not shipped"):  # copied in, not approved
        results.verify(data)
    results.approve(study)
    results.verify(data)
    (study / "runs" / "rb5_S_seed0" / "spec.json").write_text("{}")
    with pytest.raises(results.TamperedData, match="study/runs/rb5_S_seed0/spec.json: changed"):
        results.verify(data)
    shutil.rmtree(study)
    with pytest.raises(results.TamperedData, match="study/MANIFEST.sha256: shipped, but missing"):
        results.verify(data)
    results.approve(data)  # the study removed on purpose
    results.verify(data)
    (data / "forged").mkdir()
    (data / "forged" / MANIFEST).write_text("not a checksum line\n")
    with pytest.raises(results.TamperedData, match="data/forged: not shipped"):
        results.verify(data)


def test_a_study_s_manifest_keeps_its_entry_in_the_data_folder_s_true(shipped, tmp_path):
    """Written by any writer of a manifest (a study computed elsewhere and staged in a hidden folder too): a
    hidden folder is listed nowhere, the study once in place and approved is."""
    data = shutil.copytree(shipped, tmp_path / "data")
    staging = shutil.copytree(shipped, data / ".study.staging")
    storage.write_manifest(staging)
    assert read_manifest(data) == read_manifest(shipped)
    staging.rename(data / "study")
    with pytest.raises(results.TamperedData, match="data/study: not shipped"):
        results.verify(data)
    storage.write_manifest(data / "study")
    assert read_manifest(data)[f"study/{MANIFEST}"] == storage.sha256(data / "study" / MANIFEST)
    results.verify(data)
