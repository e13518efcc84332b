"""The shipped results in data/: every run re-simulates its recorded fitness bit for bit; no pickles; size budget;
every file is the one its manifest lists."""

from __future__ import annotations

import pytest

from biflag.data import results
from biflag.storage import MANIFEST, own_manifest_folders, read_manifest, sha256
from biflag.training.protocol import generation_fitness

RUNS = sorted((results.DATA / "runs").glob("rb*_seed*"))
#: The studies beyond the paper (notebooks 08, 09, 10): data folders of their own, each with its index and
#: manifest; and the finished runs of a sweep still in progress (pending/, `make pending-noise`, `make
#: pending-steering`), checked the same way.
PENDING = results.DATA.parent / "pending"
STUDIES = [d for d in (results.DATA / "noise", results.DATA / "rewards", results.DATA / "steering",
                       PENDING / "noise", PENDING / "steering") if (d / "index.csv").exists()]
STUDY_RUNS = sorted(f for d in STUDIES for f in (d / "runs").glob("rb*_seed*"))


def test_data_is_plain_json_and_csv_within_budget():
    files = [p for p in results.DATA.rglob("*") if p.is_file()]
    assert {p.suffix for p in files} <= {".json", ".csv", ".ini", ".sha256"}  # .sha256: the plain-text manifest
    assert sum(p.stat().st_size for p in files) < 60 * 2**20  # the paper's runs and the studies'


def test_every_file_matches_the_manifest_and_loading_is_cheap(monkeypatch):
    """Loading checks the files it reads and no others, and parses the manifest at most once."""
    if not RUNS:
        pytest.skip("no runs shipped yet")
    results.verify()
    hashed, parsed = [], []
    monkeypatch.setattr(results, "sha256", lambda path: hashed.append(path) or sha256(path))
    monkeypatch.setattr(results, "read_manifest", lambda data: parsed.append(data) or read_manifest(data))
    for rb, mode in results.available():
        for run in results.runs(rb, mode):
            run.best_record, run.spec
    read = {results.DATA / "index.csv"} | {folder / name for folder in RUNS for name in ("spec.json",
                                                                                          "best_genome.json")}
    assert set(hashed) == read  # each run's two files and the index: not the whole folder on every call
    assert len(parsed) <= 1


def test_index_lists_every_run():
    if not RUNS:
        pytest.skip("no runs shipped yet")
    index = results.index()
    assert sorted(f"rb{float(r['rb']):g}_{r['mode']}_seed{r['seed']}" for r in index) == sorted(p.name for p in RUNS)


def test_the_manifest_lists_every_study_folder_by_its_manifest_s_checksum():
    """So that a study deleted or emptied is TamperedData, not a study with nothing shipped yet."""
    listed, studies = read_manifest(results.DATA), own_manifest_folders(results.DATA)
    assert {study.name for study in studies} >= {"noise", "rewards"}
    assert {name for name in listed if "/" in name and not name.startswith("runs/")} == {
        f"{study.name}/{MANIFEST}" for study in studies}
    for study in studies:
        assert listed[f"{study.name}/{MANIFEST}"] == sha256(study / MANIFEST)


@pytest.mark.parametrize("study", STUDIES, ids=lambda p: p.name)
def test_study_folders_match_their_manifests_and_indexes(study):
    results.verify(study)
    assert len(results.index(study)) == len(list((study / "runs").glob("rb*_seed*")))


@pytest.mark.parametrize("folder", RUNS + STUDY_RUNS, ids=lambda p: str(p.relative_to(results.DATA.parent)))
def test_best_genome_reproduces_its_recorded_fitness(folder):
    """Bit for bit, under its reward and, for runs trained under noise, in its generation's realizations."""
    run = results.Run(folder)
    fitness = generation_fitness([run.policy()], run.spec, run.best_record["generation"])
    assert fitness[0] == run.best_record["fitness"]  # bit for bit
    assert run.history["best"].max() == pytest.approx(run.best_record["fitness"], rel=1e-6)


@pytest.mark.parametrize("folder", RUNS + STUDY_RUNS, ids=lambda p: str(p.relative_to(results.DATA.parent)))
def test_the_final_genome_is_the_last_generation_s_best_and_only_a_run_that_ended_early_is_short(folder):
    run = results.Run(folder)
    history = run.history
    assert run.final_record["generation"] == history["generation"][-1]
    assert run.final_record["fitness"] == pytest.approx(history["best"][-1], rel=1e-6)  # history.csv: 8 digits
    assert (len(history["generation"]) < run.spec.generations) == (run.ended_early is not None)


def test_missing_results_say_how_to_make_them(tmp_path):
    (tmp_path / "runs").mkdir()
    with pytest.raises(results.MissingResult, match="make sweep"):
        results.runs(6.0, "S", tmp_path)
    with pytest.raises(results.MissingResult, match="R_b=6 S"):
        results.select([6.0], ["S"], tmp_path)
