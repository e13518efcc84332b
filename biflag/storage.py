"""Files: atomic writes, genomes as JSON, CSV tables.

Everything meant to be shared (data/) is plain JSON or CSV. Every write goes to a
temporary file in the same folder and is renamed over the target, so a kill at any
moment leaves either the old file or the new one, never half of one.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import io
import json
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path, PurePosixPath
from typing import Any

import neat


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write data to path via a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode() if isinstance(data, str) else data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename is None:
            exc.filename = str(path)  # so that a full disk names the file it could not write
        raise


def write_changed(path: Path, data: str) -> None:
    """`write_atomic` unless path already holds data: a write that changes nothing leaves the file as it is."""
    path = Path(path)
    if not (path.is_file() and not path.is_symlink() and path.read_bytes() == data.encode()):
        write_atomic(path, data)


def temp_files(folder: Path) -> list[Path]:
    """The temporary files `write_atomic` leaves in folder when killed mid-write (kill -9)."""
    return sorted(Path(folder).glob(".*.tmp"))


def config_text(config: neat.Config) -> str:
    """The text neat-python's `config.save` writes (it writes only to a named file), to be written atomically."""
    with tempfile.TemporaryDirectory() as tmp:
        config.save(os.path.join(tmp, "config.ini"))
        return Path(tmp, "config.ini").read_text()


def check_writable_folder(path: Path, what: str) -> None:
    """Check that the folder path is, or can be made, a folder that files can be written into; create nothing.

    Raises ValueError with one line naming `what` (e.g. "--out") and the problem.
    """
    path = Path(path)
    existing = next(p for p in (path, *path.parents) if p.exists() or p == Path(p.anchor or "."))
    if not existing.is_dir():
        raise ValueError(f"{what} {path}: {existing} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=existing, prefix=".write-test.", suffix=".tmp")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ValueError(f"{what} {path}: cannot write there ({exc.strerror or exc})") from exc


def describe_os_error(exc: OSError) -> str:
    """One line for an OSError, with what to do when the disk is full."""
    where = f": {exc.filename}" if exc.filename else ""
    if exc.errno == errno.ENOSPC:
        return f"no space left on the device{where}; free some and run the same command again (nothing written is lost)"
    return f"{exc.strerror or exc}{where}"


# -- checksums ---------------------------------------------------------------

MANIFEST = "MANIFEST.sha256"


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def refuse_link(path: Path) -> None:
    """ValueError naming path if it is a symbolic link: a data folder holds none (a link could point anywhere)."""
    if Path(path).is_symlink():
        raise ValueError(f"{path}: a symbolic link, not a shipped file or folder")


def own_manifest_folders(root: Path) -> list[Path]:
    """root's sub-folders shipped on their own (data/noise/, data/rewards/): those with a manifest of their own,
    of which root's manifest lists only that manifest."""
    return sorted(d for d in Path(root).iterdir() if d.is_dir() and not d.name.startswith(".")
                  and (d / MANIFEST).exists())


def manifest_files(root: Path) -> list[Path]:
    """The files a manifest of root covers: all under root but its manifest and hidden (temporary) files; of a
    sub-folder with a manifest of its own (data/noise/, data/rewards/: shipped on their own), that manifest only,
    so that root's manifest pins each such folder's files through its manifest's checksum.

    ValueError naming the first symbolic link met on the way (`refuse_link`).
    """
    root = Path(root)
    found = []
    for folder, dirs, names in os.walk(root):
        here = Path(folder)
        for name in sorted(dirs + names):
            refuse_link(here / name)
        own = {d.name for d in own_manifest_folders(root)} if here == root else set()
        for d in own:
            refuse_link(here / d / MANIFEST)
            found.append(here / d / MANIFEST)
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d not in own)
        found += [here / n for n in names if not n.startswith(".") and here / n != root / MANIFEST]
    return sorted(found)


def manifest_text(digests: dict[str, str]) -> str:
    """A manifest of {relative path: sha256}, in `sha256sum -c` format, sorted by path."""
    return "".join(f"{digests[name]}  {name}\n" for name in sorted(digests, key=PurePosixPath))


def current_manifest(root: Path) -> str:
    """The manifest of root's files as they are now (`manifest_files`)."""
    root = Path(root)
    return manifest_text({p.relative_to(root).as_posix(): sha256(p) for p in manifest_files(root)})


def write_manifest(root: Path) -> None:
    """Write root/MANIFEST.sha256 from root's files as they are (a file left as it is if already so).

    A folder inside one with a manifest (data/noise in data/) is listed there by its manifest's checksum: that
    entry is written first, so that a kill between the two writes leaves the outer manifest naming the one about
    to be written, which the same command then writes (a reader sees TamperedData until it does). A hidden
    folder (one being staged, say) is not data, and is listed nowhere.
    """
    root = Path(root)
    text, here = current_manifest(root), Path(os.path.abspath(root))
    if not here.name.startswith(".") and here.parent != here and os.path.lexists(here.parent / MANIFEST):
        entries = {**read_manifest(here.parent), f"{here.name}/{MANIFEST}": hashlib.sha256(text.encode()).hexdigest()}
        write_changed(here.parent / MANIFEST, manifest_text(entries))
    write_changed(root / MANIFEST, text)


def ship_study(work: Path, folder: Path) -> None:
    """Copy a finished study's files from its work folder into its data folder (replacing what was shipped there),
    with its manifest and its entry in the manifest above (`write_manifest`). Copied into a hidden folder first,
    so that a kill leaves no half-copied study; the same command then ships it again."""
    folder = Path(folder)
    staging = folder.with_name(f".{folder.name}.shipping")
    shutil.rmtree(staging, ignore_errors=True)
    shutil.copytree(work, staging, ignore=shutil.ignore_patterns(".*", MANIFEST))
    shutil.rmtree(folder, ignore_errors=True)
    staging.rename(folder)
    write_manifest(folder)


def read_manifest(root: Path) -> dict[str, str]:
    """root/MANIFEST.sha256 as {relative path: sha256}; ValueError naming the file if it is not one
    (FileNotFoundError if there is none)."""
    path = Path(root) / MANIFEST
    refuse_link(path)
    if not path.is_file():
        if path.exists():
            raise ValueError(f"{path}: not a file")
        raise FileNotFoundError(f"{path}: no such file")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file") from None
    digests = {}
    for number, line in enumerate(text.splitlines(), 1):
        digest, sep, name = line.partition("  ")
        parts = name.split("/")
        if (not sep or not re.fullmatch("[0-9a-f]{64}", digest) or name in digests or "\0" in name
                or any(part in ("", ".", "..") for part in parts)):
            raise ValueError(f"{path}, line {number}: not a sha256sum line")
        digests[name] = digest
    return digests


def write_json(path: Path, obj: Any) -> None:
    write_atomic(path, json.dumps(obj, indent=1, sort_keys=True) + "\n")


def read_json(path: Path) -> Any:
    """Load a JSON file, naming the file in any error."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: {'a folder, not a file' if path.is_dir() else 'no such file'}")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc


def csv_text(rows: list[dict[str, Any]], columns: list[str]) -> str:
    """The text of a CSV file of rows under the header columns (ValueError for a row with other keys)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def write_csv(path: Path, rows: list[dict[str, Any]], columns: list[str]) -> None:
    write_atomic(path, csv_text(rows, columns))


def read_csv(path: Path) -> list[dict[str, str]]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def read_csv_columns(path: Path) -> dict[str, list[str]]:
    """A CSV file's columns by header (for long files: a third of the time of `read_csv`'s row dicts)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    with path.open(newline="") as f:
        header, *rows = list(csv.reader(f)) or [[]]
    bad = next((n for n, row in enumerate(rows, start=2) if len(row) != len(header)), None)
    if bad is not None:
        raise ValueError(f"{path}, line {bad}: {len(rows[bad - 2])} fields under a header of {len(header)}")
    columns = list(zip(*rows)) or [()] * len(header)
    return {key: list(column) for key, column in zip(header, columns)}


# -- genomes -----------------------------------------------------------------

_NODE_FIELDS = ("bias", "response", "activation", "aggregation")


def genome_to_dict(genome: neat.DefaultGenome) -> dict[str, Any]:
    """A neat-python genome as plain data (floats round-trip exactly through JSON)."""
    return {
        "key": genome.key,
        "fitness": genome.fitness,
        "nodes": [{"key": k, **{f: getattr(n, f) for f in _NODE_FIELDS}} for k, n in sorted(genome.nodes.items())],
        "connections": [
            {"in": i, "out": o, "weight": c.weight, "enabled": c.enabled, "innovation": c.innovation}
            for (i, o), c in genome.connections.items()
        ],
    }


#: Most nodes and connections a genome file may hold: ten times the largest genome trained (21 nodes and 31
#: connections in 2000 generations). Compiling takes time and memory growing as the square of the nodes (the
#: dense weight rows), so a larger record is refused before any of it is built.
MAX_GENOME_NODES = 200
MAX_GENOME_CONNECTIONS = 2000


def _field(record: Any, key: str, kind: str) -> Any:
    """record[key], if it is of kind 'integer', 'number' (finite, as a float), 'boolean', 'name' or 'list' as
    JSON writes it (neither a boolean for a number nor a number for a boolean); ValueError naming the key otherwise."""
    if not isinstance(record, dict):
        raise ValueError(f"not a JSON object: {record!r:.60}")
    if key not in record:
        raise ValueError(f"no {key!r} in {record!r:.60}")
    value = record[key]
    if kind == "number" and type(value) in (int, float) and abs(value) <= sys.float_info.max:  # not NaN, not inf
        return float(value)
    if type(value) is not {"integer": int, "boolean": bool, "name": str, "list": list}.get(kind):
        raise ValueError(f"{key} must be a JSON {kind}, got {value!r:.60}")
    return value


def genome_from_dict(data: dict[str, Any]) -> neat.DefaultGenome:
    """Rebuild the neat-python genome written by genome_to_dict; ValueError for any other record: a field of
    another type (a boolean must be one, a key an integer), a node or connection twice, or more of them than
    MAX_GENOME_NODES and MAX_GENOME_CONNECTIONS (checked before anything is built)."""
    try:
        nodes, connections = _field(data, "nodes", "list"), _field(data, "connections", "list")
        if len(nodes) > MAX_GENOME_NODES or len(connections) > MAX_GENOME_CONNECTIONS:
            raise ValueError(f"{len(nodes)} nodes and {len(connections)} connections, more than a genome may have "
                             f"({MAX_GENOME_NODES} nodes, {MAX_GENOME_CONNECTIONS} connections)")
        genome = neat.DefaultGenome(_field(data, "key", "integer"))
        genome.fitness = None if data.get("fitness") is None else _field(data, "fitness", "number")
        for n in nodes:
            node = neat.genes.DefaultNodeGene(_field(n, "key", "integer"))
            node.bias, node.response = _field(n, "bias", "number"), _field(n, "response", "number")
            node.activation, node.aggregation = _field(n, "activation", "name"), _field(n, "aggregation", "name")
            node.time_constant = 1.0  # unused by feed-forward networks; neat-python's default
            if node.key in genome.nodes:
                raise ValueError(f"node {node.key} twice")
            genome.nodes[node.key] = node
        for c in connections:
            key = (_field(c, "in", "integer"), _field(c, "out", "integer"))
            conn = neat.genes.DefaultConnectionGene(key, innovation=_field(c, "innovation", "integer"))
            conn.weight, conn.enabled = _field(c, "weight", "number"), _field(c, "enabled", "boolean")
            if key in genome.connections:
                raise ValueError(f"connection {key} twice")
            genome.connections[key] = conn
    except ValueError as exc:
        raise ValueError(f"not a genome record: {exc}") from exc
    return genome


def load_genome(path: Path) -> neat.DefaultGenome:
    data = read_json(path)
    try:
        return genome_from_dict(data)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
