import json

import pytest

from biflag import storage


def test_write_atomic_replaces_whole_files_and_keeps_the_old_one_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "f.json"
    storage.write_json(target, {"a": 1})
    assert json.loads(target.read_text()) == {"a": 1}

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(storage.os, "replace", broken_replace)
    with pytest.raises(OSError):
        storage.write_json(target, {"a": 2})
    assert json.loads(target.read_text()) == {"a": 1}  # the old file survives
    assert [p.name for p in tmp_path.iterdir()] == ["f.json"]  # and no temporary file is left


def test_read_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.json"):
        storage.read_json(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(ValueError, match="bad.json: not valid JSON"):
        storage.read_json(bad)
    bad.write_text('{"nodes": 3}')
    with pytest.raises(ValueError, match="bad.json: not a genome record"):
        storage.load_genome(bad)


def test_csv_round_trip(tmp_path):
    rows = [{"x": 1, "y": "a"}, {"x": 2, "y": "b"}]
    storage.write_csv(tmp_path / "t.csv", rows, ["x", "y"])
    assert storage.read_csv(tmp_path / "t.csv") == [{"x": "1", "y": "a"}, {"x": "2", "y": "b"}]
    assert storage.read_csv_columns(tmp_path / "t.csv") == {"x": ["1", "2"], "y": ["a", "b"]}
    storage.write_csv(tmp_path / "empty.csv", [], ["x", "y"])
    assert storage.read_csv_columns(tmp_path / "empty.csv") == {"x": [], "y": []}


def test_csv_columns_name_a_short_row(tmp_path):
    (tmp_path / "t.csv").write_text("x,y\n1,a\n2\n")
    with pytest.raises(ValueError, match=r"t.csv, line 3: 1 fields under a header of 2"):
        storage.read_csv_columns(tmp_path / "t.csv")
    with pytest.raises(FileNotFoundError, match="no such file"):
        storage.read_csv_columns(tmp_path / "missing.csv")
