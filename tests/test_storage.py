import copy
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


RECORD = {"key": 1, "fitness": 0.1,
          "nodes": [{"key": 0, "bias": 0.0, "response": 1.0, "activation": "tanh", "aggregation": "sum"}],
          "connections": [{"in": -1, "out": 0, "weight": 0.5, "enabled": True, "innovation": 0}]}


def record_with(part: str, key: str, value) -> dict:
    """RECORD with one field of the genome, of its node or of its connection set to value."""
    record = copy.deepcopy(RECORD)
    (record if part == "genome" else record[f"{part}s"][0])[key] = value
    return record


@pytest.mark.parametrize("part, key, value", [
    ("connection", "enabled", "false"), ("connection", "enabled", 0), ("connection", "enabled", None),
    ("genome", "key", 0.9), ("genome", "key", "1"), ("node", "key", 0.9), ("node", "key", True),
    ("connection", "in", -1.0), ("connection", "out", "0"), ("connection", "innovation", False),
    ("connection", "weight", "0.5"), ("connection", "weight", True), ("connection", "weight", float("inf")),
    ("node", "bias", None), ("node", "response", float("nan")), ("node", "activation", 1),
    ("genome", "fitness", "0.1"), ("genome", "nodes", {"0": {}}),
])
def test_a_genome_field_of_another_json_type_is_refused_naming_it(part, key, value):
    """A boolean must be a boolean ("false" is not false), a key an integer (0.9 is not node 0), a number a number."""
    with pytest.raises(ValueError, match=f"not a genome record: {key} must be a JSON"):
        storage.genome_from_dict(record_with(part, key, value))


def test_a_genome_record_as_written_is_read_and_a_gene_twice_is_refused():
    genome = storage.genome_from_dict(RECORD)
    assert storage.genome_to_dict(genome) == RECORD
    assert not storage.genome_from_dict(record_with("connection", "enabled", False)).connections[-1, 0].enabled
    for part in ("node", "connection"):
        record = copy.deepcopy(RECORD)
        record[f"{part}s"].append(record[f"{part}s"][0])
        with pytest.raises(ValueError, match=f"not a genome record: {part} .* twice"):
            storage.genome_from_dict(record)


@pytest.mark.parametrize("part, count", [("nodes", 20_000), ("connections", 20_000)])
def test_a_genome_over_the_bound_is_refused_before_anything_is_built(tmp_path, monkeypatch, part, count):
    """The 1.7 MB file of 20,000 nodes took 4 minutes and 8 GB to fail; now it is refused from its counts."""
    gene = RECORD[part][0]
    record = {**RECORD, part: [{**gene, "key" if part == "nodes" else "innovation": k} for k in range(count)]}
    built = []
    monkeypatch.setattr(storage.neat, "DefaultGenome", lambda key: built.append(key))
    with pytest.raises(ValueError, match=f"{count} {part}.*more than a genome may have"):
        storage.genome_from_dict(record)
    assert built == []
    monkeypatch.undo()
    path = tmp_path / "genome.json"
    path.write_text(json.dumps(record))
    with pytest.raises(ValueError, match=f"{path}: not a genome record: .*more than a genome may have"):
        storage.load_genome(path)


def test_a_genome_at_the_bound_is_read():
    nodes = [{**RECORD["nodes"][0], "key": k} for k in range(storage.MAX_GENOME_NODES)]
    connections = [{**RECORD["connections"][0], "in": -1 - k, "innovation": k}
                   for k in range(storage.MAX_GENOME_CONNECTIONS)]
    genome = storage.genome_from_dict({**RECORD, "nodes": nodes, "connections": connections})
    assert (len(genome.nodes), len(genome.connections)) == (storage.MAX_GENOME_NODES, storage.MAX_GENOME_CONNECTIONS)
    with pytest.raises(ValueError, match="more than a genome may have"):
        storage.genome_from_dict({**RECORD, "nodes": nodes + [{**nodes[0], "key": len(nodes)}]})
