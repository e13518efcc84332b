"""Trained results in data/: shipping finished runs there, and loading them back.

data/runs/<run>/ holds per run what `biflag train` wrote, minus the checkpoint (never
shared) and the periodic genome snapshots: spec.json, config.ini, metadata.json,
best_genome.json, final_genome.json (best of the last generation), last_bests.json (the bests
of the last `LAST_BESTS` generations, in runs trained since they are kept) and history.csv
(fitness columns rounded to 7 significant digits, which keeps the whole sweep within
the size budget of the repository). data/index.csv lists every run, and
data/MANIFEST.sha256 (`sha256sum -c` format) the checksum of every file, and of each study
folder's own manifest (data/noise/, data/rewards/): each file is checked against it
whenever it is loaded, and the index, byte for byte, against what the run folders give, so
that a changed, cut, deleted or added file or study, or a symbolic link, stops the analysis
with a line naming it. A shipped run is never replaced, and the readers select the runs of
a study's protocol (`runs`).

`python -m biflag.data.results RUNS [DATA]` ships; `python -m biflag.data.results --manifest DIR
--force DIR` re-approves a data folder's files as they are (see `--help`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sys
from collections import Counter
from dataclasses import dataclass, fields
from pathlib import Path
from typing import NoReturn

import numpy as np

from biflag.model.kernel import simulate
from biflag.model.params import ANALYSIS_STEPS
from biflag.model.policies import Policy, check_mode, compile_genome, load_config
from biflag.model.rewards import reward_arguments
from biflag.model.trajectory import Trajectory
from biflag.storage import (
    MANIFEST,
    check_writable_folder,
    csv_text,
    current_manifest,
    describe_os_error,
    genome_from_dict,
    manifest_files,
    own_manifest_folders,
    read_csv,
    read_csv_columns,
    read_json,
    read_manifest,
    refuse_link,
    sha256,
    temp_files,
    write_atomic,
    write_changed,
    write_manifest,
)
from biflag.training.protocol import generation_kicks, generation_lights, generation_start
from biflag.training.runfiles import (
    HISTORY_COLUMNS,
    LAST_BESTS,
    RunSpec,
    index_columns,
    is_finished,
    read_spec,
    run_summary,
)

DATA = Path(__file__).resolve().parents[2] / "data"
#: The steering study's runs (docs/steering.md, `make sweep-steering`), and what selects them: `runs(rb, "N",
#: STEERING, **STEERING_TASK)`.
STEERING = DATA / "steering"
STEERING_TASK = {"reward": "toward", "sense": "direction"}
_ROUNDED = ("best", "mean", "std")


class MissingResult(LookupError):
    """data/ lacks a result that an analysis needs."""


class TamperedData(ValueError):
    """A file in data/ is not the one shipped: changed, cut, deleted or added since data/MANIFEST.sha256."""


_REPAIR = ("restore the data folder (git checkout data/), or after a deliberate change re-approve it with "
           "`python -m biflag.data.results --manifest DIR --force DIR`")
_COPIED = ("spec.json", "config.ini", "metadata.json", "best_genome.json")  # copied as they are
#: The best genomes of a run's last generations, in one compact file (`_last_bests`, `Run.last_bests`).
LAST_BESTS_FILE = "last_bests.json"
_SUMMARIZED = ("spec.json", "metadata.json", "history.csv")  # what a run's index row is made of (`run_summary`)
#: The fields of a run's spec that make a study's training protocol, beside what the studies compare (R_b, the
#: mode, the reward and kT): a run trained with other values (shorter, smaller) is another study's.
PROTOCOL = ("generations", "population", "steps", "jitter", "realizations", "directions")
_manifests: dict[Path, tuple[tuple[int, ...], dict[str, str] | None, dict[str, str]]] = {}  # stamp, outer, digests
_indexes: dict[Path, tuple[dict[str, str], list[tuple[Path, RunSpec]]]] = {}  # per data folder: manifest, runs


def _tampered(exc: Exception) -> TamperedData:
    """exc's one line (it names the file) as TamperedData, with how to repair."""
    return TamperedData(f"{describe_os_error(exc) if isinstance(exc, OSError) else exc}; {_REPAIR}")


def _outer(data: Path) -> Path | None:
    """The folder that data is shipped inside (data/ for data/noise): its parent, if that has a manifest."""
    data = Path(os.path.abspath(data))
    return data.parent if data.parent != data and os.path.lexists(data.parent / MANIFEST) else None


def _listed_in_outer(data: Path) -> bool:
    """Whether data's manifest is listed in the manifest of the folder data is shipped inside."""
    outer = _outer(data)
    return outer is not None and f"{Path(os.path.abspath(data)).name}/{MANIFEST}" in _manifest(outer)


def _manifest(data: Path) -> dict[str, str]:
    """data's manifest, read once per process (and again only if it, or the manifest listing it, changes);
    TamperedData naming it if it is missing, not a manifest, or not the one the manifest over it lists."""
    path = Path(os.path.abspath(Path(data) / MANIFEST))
    outer = _outer(path.parent)
    listing = _manifest(outer) if outer else None
    try:
        stat = path.lstat()
    except FileNotFoundError:
        raise TamperedData(f"{path}: missing, so the shipped files cannot be checked; {_REPAIR}") from None
    stamp = (stat.st_mtime_ns, stat.st_ctime_ns, stat.st_size, stat.st_ino, stat.st_mode)
    cached = _manifests.get(path)
    if cached is None or cached[0] != stamp or cached[1] is not listing:
        if outer:
            checked(path, outer)
        try:
            _manifests[path] = (stamp, listing, read_manifest(path.parent))
        except (OSError, ValueError) as exc:
            raise _tampered(exc) from None
    return _manifests[path][2]


def _name(path: Path, data: Path) -> str:
    """path's name in data's manifest; TamperedData if path is not under data or a symbolic link is on the way."""
    path, data = Path(os.path.abspath(path)), Path(os.path.abspath(data))
    try:
        parts = path.relative_to(data).parts
    except ValueError:
        raise TamperedData(f"{path}: not under {data}, so not shipped in it; {_REPAIR}") from None
    try:
        for n in range(len(parts) + 1):  # the data folder itself included
            refuse_link(data.joinpath(*parts[:n]))
    except ValueError as exc:
        raise _tampered(exc) from None
    return "/".join(parts)


def checked(path: Path, data: Path = DATA) -> Path:
    """path, a file under data, once its sha256 matches data's manifest (TamperedData naming it otherwise)."""
    path, data = Path(path), Path(data)
    expected = _manifest(data).get(_name(path, data))
    if expected is None:
        raise TamperedData(f"{path}: not in {data / MANIFEST}; {_REPAIR}")
    if not path.is_file():
        raise TamperedData(f"{path}: shipped, but missing; {_REPAIR}")
    if sha256(path) != expected:
        raise TamperedData(f"{path}: changed since it was shipped (its sha256 is not the manifest's); {_REPAIR}")
    return path


def _tops(data: Path, names: set[str], listed: dict[str, str]) -> list[Path]:
    """For files under data that `listed` lacks, the topmost folder or file of each that it does not know at all:
    what to remove."""
    known = {"/".join(name.split("/")[:n]) for name in listed for n in range(1, name.count("/") + 2)}
    tops = set()
    for name in names:
        parts = name.split("/")
        tops.add(next("/".join(parts[:n]) for n in range(1, len(parts) + 1) if "/".join(parts[:n]) not in known))
    return [data / top for top in sorted(tops)]


def _shipped(data: Path, rewritten: frozenset[str] = frozenset()) -> list[str]:
    """The names of data's files, once they are exactly those its manifest lists (TamperedData naming what is
    not: a symbolic link, a file or folder missing, every one not shipped), but for `rewritten` ones (which a
    shipping under way writes anew). Cheap: no file is read."""
    data = Path(data)
    listed = _manifest(data)
    try:
        present = {p.relative_to(data).as_posix() for p in manifest_files(data)}
    except ValueError as exc:
        raise _tampered(exc) from None
    if present and not listed:
        raise TamperedData(f"{data / MANIFEST}: empty, but {data} holds {len(present)} files; {_REPAIR}")
    missing = sorted(set(listed) - present - rewritten)
    if missing:
        raise TamperedData(f"{data / missing[0]}: shipped, but missing; {_REPAIR}")
    unlisted = _tops(data, present - set(listed) - rewritten, listed)
    if unlisted:
        raise TamperedData(f"{', '.join(map(str, unlisted))}: not shipped (not in {data / MANIFEST}): remove "
                           f"{'them' if len(unlisted) > 1 else 'it'} (git checkout leaves what git does not track), "
                           "or run again the shipping that was cut short")
    return sorted(present)


def _verify_files(data: Path, rewritten: frozenset[str] = frozenset()) -> None:
    """`_shipped`, then each file's checksum (but the rewritten ones'), and `verify` of the folders shipped on
    their own inside data."""
    data = Path(data)
    for name in _shipped(data, rewritten):
        if name not in rewritten:
            checked(data / name, data)
    for study in own_manifest_folders(data):
        verify(study)


def verify(data: Path = DATA) -> None:
    """Check every file of data against its manifest, the manifest against the files and data/index.csv against
    the run folders (TamperedData); then, the same way, each sub-folder shipped on its own (data/noise/,
    data/rewards/: a folder with a manifest, whose manifest data's lists)."""
    _verify_files(data)
    if _has_runs(data):
        _shipped_runs(data)


def _has_runs(data: Path) -> bool:
    """Whether data holds runs (an index or a runs folder), as a study does; a folder of tables holds neither."""
    return os.path.lexists(Path(data) / "index.csv") or os.path.lexists(Path(data) / "runs")


def _index_rows(data: Path) -> list[tuple[Path, RunSpec, dict]]:
    """data/runs's run folders, each with its spec and its index row (`run_summary`), in the index's order: by
    reward, R_b, mode and seed, then by name. ValueError naming an entry that is not a run folder, or not its
    spec's."""
    runs = Path(data) / "runs"
    if os.path.lexists(runs) and not runs.is_dir():
        raise ValueError(f"{runs}: not a folder of runs")
    entries = []
    for folder in sorted(f for f in runs.iterdir() if not f.name.startswith(".")) if runs.is_dir() else []:
        spec = read_spec(folder) if folder.is_dir() and folder.match("rb*_seed*") else None
        if spec is None or spec.name != folder.name:
            raise ValueError(f"{folder}: not a run folder (an rb*_seed* folder named as its spec.json's run)")
        entries.append((folder, spec, run_summary(folder)))
    return sorted(entries, key=lambda entry: (entry[2]["reward"], entry[2]["rb"], entry[2]["mode"], entry[2]["seed"]))


def _index_text(entries: list[tuple[Path, RunSpec, dict]]) -> str:
    """The index of these runs, with the protocol columns its runs use (`runfiles.index_columns`)."""
    columns = index_columns([row for _, _, row in entries])
    return csv_text([{k: row[k] for k in columns} for _, _, row in entries], columns)


def _index_problem(data: Path, entries: list[tuple[Path, RunSpec, dict]]) -> str | None:
    """Where data/index.csv is not what its run folders give (their `_index_rows`), byte for byte: a row
    changed, duplicated or missing, a column more, a CRLF line end; None if it is exactly that."""
    table = Path(data) / "index.csv"
    if not table.is_file():
        return f"{table}: missing"
    have, want = table.read_bytes().split(b"\n"), _index_text(entries).encode().split(b"\n")
    if have == want:
        return None
    line = next(n for n in range(max(len(have), len(want))) if have[n:n + 1] != want[n:n + 1])
    source = ("the header" if line == 0 else f"the row of {entries[line - 1][0]}" if line <= len(entries) else
              "no row")
    return (f"{table}, line {line + 1}: {have[line] if line < len(have) else b''!r} where the run folders give "
            f"{source} ({want[line] if line < len(want) else b''!r})")


def _shipped_runs(data: Path) -> list[tuple[Path, RunSpec]]:
    """data's runs with their specs, in the index's order, once data's files are those its manifest lists and
    data/index.csv is exactly what its run folders give (TamperedData naming what is not). Each call costs a stat
    per shipped file; the run folders' specs, metadata and histories are read once per manifest."""
    data = Path(data)
    names = _shipped(data)
    checked(data / "index.csv", data)
    digests, key = _manifest(data), Path(os.path.abspath(data))
    if key not in _indexes or _indexes[key][0] is not digests:
        try:
            for name in names:
                if name.startswith("runs/") and name.rpartition("/")[2] in _SUMMARIZED:
                    checked(data / name, data)
            entries = _index_rows(data)
        except TamperedData:
            raise
        except (OSError, ValueError) as exc:
            raise _tampered(exc) from None
        problem = _index_problem(data, entries)
        if problem:
            raise TamperedData(f"{problem}; {_REPAIR}")
        _indexes[key] = (digests, [(folder, spec) for folder, spec, _ in entries])
    return _indexes[key][1]


def index(data: Path = DATA) -> list[dict[str, str]]:
    """data/index.csv, once it is exactly what the run folders give and every file is the manifest's
    (`_shipped_runs`: TamperedData otherwise)."""
    _shipped_runs(data)
    return read_csv(Path(data) / "index.csv")


@dataclass(frozen=True)
class Run:
    """One shipped training run."""

    folder: Path

    def file(self, name: str) -> Path:
        """The run's file `name`, checked against the manifest of the data folder holding the run."""
        return checked(self.folder / name, self.folder.parent.parent)

    @property
    def spec(self) -> RunSpec:
        return RunSpec.from_dict(read_json(self.file("spec.json")))

    @property
    def history(self) -> dict[str, np.ndarray]:
        columns = read_csv_columns(self.file("history.csv"))
        return {key: np.array([float(x) for x in columns[key]]) for key in HISTORY_COLUMNS}

    @property
    def ended_early(self) -> str | None:
        """Why neat-python stopped the run before its last generation (docs/model.md, Decisions); None if it did not."""
        return read_json(self.file("metadata.json")).get("ended_early")

    @property
    def best_record(self) -> dict:
        return read_json(self.file("best_genome.json"))

    @property
    def final_record(self) -> dict:
        """The best genome of the last generation."""
        return read_json(self.file("final_genome.json"))

    def last_bests(self) -> list[dict] | None:
        """The best genome records of the run's last generations, oldest first, each as `best_record` (with its
        generation and fitness); None for a run that ships none (trained before they were kept). LAST_BESTS of
        them, or those from the generation a run was resumed on if it was resumed from a checkpoint written
        before they were kept."""
        data = self.folder.parent.parent
        if _name(self.folder / LAST_BESTS_FILE, data) not in _manifest(data):
            return None
        packed = read_json(self.file(LAST_BESTS_FILE))
        return [{**packed["genomes"][b["genome"]], "generation": b["generation"], "fitness": b["fitness"]}
                for b in packed["bests"]]

    def policy(self) -> Policy:
        """The best genome of the run, compiled with the run's own NEAT config."""
        mode = self.spec.mode
        config = load_config(mode, self.spec.population, self.file("config.ini"))
        return compile_genome(genome_from_dict(self.best_record), config, mode)

    def initial_positions(self) -> np.ndarray:
        """The initial conditions the best genome's fitness was measured in (its generation's)."""
        return generation_start(self.spec, self.best_record["generation"])

    def kicks(self, steps: int) -> np.ndarray | None:
        """The thermal realization of the best genome's generation, `steps` long (None at kT = 0)."""
        return generation_kicks(self.spec, self.best_record["generation"], steps)

    def lights(self) -> np.ndarray | None:
        """A sensed run's light directions (directions, 2) of the best genome's generation (None: unsensed)."""
        return None if self.spec.sense is None else generation_lights(self.spec, self.best_record["generation"])

    def trajectory(self, steps: int = ANALYSIS_STEPS, direction: int = 0) -> Trajectory:
        """The best genome swimming from the initial conditions its fitness was measured in (a sensed run's:
        toward its generation's light `direction`, one of `lights`).

        The paper analyses the best policies "using the same conditions as in the RL
        training runs"; the first 10^4 steps reproduce the recorded fitness exactly (a sensed run's
        fitness is the mean over its directions).
        """
        lights = self.lights()
        return simulate(self.policy(), self.spec.params, steps, pos0=self.initial_positions(), kicks=self.kicks(steps),
                        sensor=self.spec.sense, light=None if lights is None else lights[direction])


def _nothing_shipped(data: Path) -> bool:
    """Whether nothing was shipped into data yet: it has no manifest, no entry in the manifest over it, and no
    file (or it does not exist). A folder with files but no manifest (a first shipping cut short, say) is not
    "nothing", nor is a study deleted or emptied from the data folder that lists it."""
    data = Path(data)
    if os.path.lexists(data / MANIFEST) or _listed_in_outer(data):
        return False
    try:
        return not os.path.lexists(data) or not manifest_files(data)
    except ValueError as exc:  # a link on the way
        raise _tampered(exc) from None


def _study(data: Path) -> list[tuple[Path, RunSpec]]:
    """`_shipped_runs` of a study's folder, or none if nothing was shipped there yet (`_nothing_shipped`)."""
    return [] if _nothing_shipped(data) else _shipped_runs(data)


def _protocol(data: Path, specs: list[RunSpec], keys: list[str]) -> dict[str, object]:
    """The study's protocol, its values of `keys` (of PROTOCOL): those most of its runs were trained with.
    ValueError if two protocols have as many runs, as the study's would then be a guess."""
    ranked = Counter(tuple(getattr(spec, k) for k in keys) for spec in specs).most_common(2)
    if len(ranked) == 2 and ranked[0][1] == ranked[1][1]:
        (one, _), (other, _) = ranked
        differ = [(k, a, b) for k, a, b in zip(keys, one, other) if a != b]
        raise ValueError(f"{data} holds as many runs trained with {', '.join(f'{k} {a}' for k, a, _ in differ)} as "
                         f"with {', '.join(f'{k} {b}' for k, _, b in differ)}: name the protocol "
                         f"(runs(rb, mode, data, {differ[0][0]}={differ[0][1]!r}))")
    return dict(zip(keys, ranked[0][0])) if ranked else {}


def study_index(data: Path) -> list[dict[str, str]]:
    """`index` of a study's folder, or no rows if nothing was shipped there yet (`_nothing_shipped`): a folder
    with files but no index or manifest, or a study its data folder lists but that is gone, is TamperedData."""
    return [] if _nothing_shipped(data) else index(data)


def available(data: Path = DATA) -> list[tuple[float, str]]:
    """The (R_b, mode) pairs with at least one run shipped in data of the study's protocol (`runs`)."""
    shipped = [spec for _, spec in _study(data)]
    protocol = _protocol(data, shipped, list(PROTOCOL))
    return sorted({(float(s.rb), s.mode) for s in shipped if all(getattr(s, k) == v for k, v in protocol.items())})


def select(rbs: list[float], modes: list[str], data: Path = DATA) -> list[tuple[float, str]]:
    """The requested (R_b, mode) pairs that data/ holds; prints how to make the others.

    Raises MissingResult (saying how to make them) if data/ holds none of them.
    """
    present = set(available(data))
    wanted = [(float(rb), m) for rb in rbs for m in modes]
    missing = [key for key in wanted if key not in present]
    if missing:
        message = (f"{data} lacks runs for {', '.join(f'R_b={rb:g} {m}' for rb, m in missing)}: train them with "
                   "`make sweep` (or `biflag sweep --rb ... --mode ...`), then `python -m biflag.data.results runs`")
        if len(missing) == len(wanted):
            raise MissingResult(message)
        print(message)
    return [key for key in wanted if key in present]


def runs(rb: float, mode: str, data: Path = DATA, **spec: object) -> list[Run]:
    """All shipped runs of (R_b, mode), by seed, whose RunSpec matches `spec`: by default the paper's reward
    (speed) without noise, trained under the study's protocol (`PROTOCOL`, the values most of data's runs were
    trained with), so that a run trained otherwise (shorter, smaller) is never among them unless asked for by
    its values; e.g. kT=0.01, or reward="speed-dipole", reward_args={...}. MissingResult if there are none.

    R_b and the mode match the run's spec exactly; a mode other than 'S' or 'N', or a field no spec has, is a
    ValueError.
    """
    check_mode(mode)
    unknown = sorted(set(spec) - {f.name for f in fields(RunSpec)})
    if unknown:
        raise ValueError(f"no run spec has the fields {unknown}")
    shipped = _study(data)
    protocol = _protocol(data, [s for _, s in shipped], [k for k in PROTOCOL if k not in spec])
    wanted = {"rb": rb, "mode": mode, "reward": "speed", "kT": 0.0, **protocol, **spec}
    if "reward_args" in wanted:  # as RunSpec keeps them: with their defaults
        wanted["reward_args"] = reward_arguments(str(wanted["reward"]), wanted["reward_args"])
    matching = [(s, folder) for folder, s in shipped if all(getattr(s, k) == v for k, v in wanted.items())]
    found = [Run(folder) for _, folder in sorted(matching, key=lambda pair: pair[0].seed)]
    if not found:
        extra = "".join(f" --{k.replace('_', '-')} {v}" for k, v in spec.items() if k != "reward_args")
        raise MissingResult(
            f"{data}/runs has no trained runs for R_b = {rb:g}, mode {mode}{extra}: train them with "
            f"`biflag sweep --rb {rb:g} --mode {mode}{extra} --seeds 5 --out runs` (or `make sweep`, "
            f"`make sweep-noise`, `make sweep-rewards`, `make sweep-steering`), then ship them with "
            f"`python -m biflag.data.results runs {data}`"
        )
    return found


def best_run(rb: float, mode: str, data: Path = DATA, **spec: object) -> Run:
    """The run (of `runs`) whose best genome (the one analysed) has the highest recorded fitness.

    The paper analyses the best run; ranking runs by the fitness of the very genome that
    is then analysed keeps the choice and the analysis consistent.
    """
    return max(runs(rb, mode, data, **spec), key=lambda r: r.best_record["fitness"])


# -- shipping ----------------------------------------------------------------


def _finished(runs: Path) -> list[Path]:
    """The finished run folders in runs; ValueError unless runs is a folder holding at least one."""
    runs = Path(runs)
    if not runs.is_dir():
        raise ValueError(f"RUNS {runs}: {'not a folder' if runs.exists() else 'no such folder'}")
    found = [f for f in sorted(runs.glob("rb*_seed*")) if f.is_dir() and is_finished(f)]
    if not found:
        raise ValueError(f"RUNS {runs}: holds no finished run (an rb*_seed* folder whose metadata.json says "
                         "finished), so there is nothing to ship")
    return found


def _last_bests(folder: Path, genomes: list[Path], generations: int) -> bytes | None:
    """last_bests.json of a run folder: its genomes/ records of the last LAST_BESTS generations, each genome once
    (the same genome, an elite, is often the best of several generations) and each generation's fitness, compact
    (about 1 KB a genome); None if it kept only the last generation's (trained before they were kept). A run
    shipped before ships its own as it is."""
    if (folder / LAST_BESTS_FILE).is_file():
        return (folder / LAST_BESTS_FILE).read_bytes()
    records = [read_json(p) for p in genomes
               if p.parent.name == "genomes" and int(p.stem.removeprefix("gen_")) >= generations - LAST_BESTS]
    if len(records) < 2:
        return None
    unique: list[dict] = []
    bests = []
    for record in records:
        genome = {k: v for k, v in record.items() if k not in ("generation", "fitness")}
        if genome not in unique:
            unique.append(genome)
        bests.append({"generation": record["generation"], "fitness": record["fitness"],
                      "genome": unique.index(genome)})
    return (json.dumps({"genomes": unique, "bests": bests}, sort_keys=True, separators=(",", ":")) + "\n").encode()


def _shipment(folder: Path) -> dict[str, bytes]:
    """What shipping the finished run `folder` writes into its data/runs/ folder, {file name: content};
    ValueError naming a missing or malformed file. A run shipped before (its final_genome.json in place of
    the genome snapshots: a data folder's run copied back to resume a sweep) ships as it is."""
    run_summary(folder)  # its spec, metadata and history make an index row
    name = read_spec(folder).name
    if name != folder.name:
        raise ValueError(f"{folder}: holds the run {name}, so it cannot be shipped under another name")
    missing = [folder / name for name in _COPIED if not (folder / name).is_file()]
    genomes = sorted((folder / "genomes").glob("gen_*.json")) or [folder / "final_genome.json"]
    if missing or not genomes[-1].is_file():
        raise ValueError(f"{missing[0] if missing else folder / 'genomes'}: missing, so the run cannot be shipped")
    rows = read_csv(folder / "history.csv")
    try:
        for row in rows:
            for key in _ROUNDED:
                row[key] = f"{float(row[key]):.7g}"
        history = csv_text(rows, HISTORY_COLUMNS)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{folder / 'history.csv'}: malformed ({exc!r})") from None
    last = _last_bests(folder, genomes, read_spec(folder).generations)
    return {**{name: (folder / name).read_bytes() for name in _COPIED},
            "final_genome.json": genomes[-1].read_bytes(), "history.csv": history.encode(),
            **({LAST_BESTS_FILE: last} if last else {})}


def _difference(folder: Path, files: dict[str, bytes]) -> str | None:
    """The first of `files` ({name: content}) that the folder does not hold as it is; None if it holds them all."""
    return next((name for name, content in files.items()
                 if not (folder / name).is_file() or (folder / name).read_bytes() != content), None)


def _refuse_replacing(shipped: Path, source: Path, differing: str) -> None:
    """ValueError for shipping `source` over the run folder `shipped`, whose file `differing` it would change: a
    shipped run is never replaced, neither by another of its name nor by the same run trained again."""
    ours, theirs = read_spec(shipped).to_dict(), read_spec(source).to_dict()
    advice = f"a shipped run is never replaced: ship {source} into another data folder"
    if ours != theirs:
        diff = ", ".join(f"{k} {ours[k]!r} and {theirs[k]!r}" for k in ours if ours[k] != theirs[k])
        raise ValueError(f"{shipped / 'spec.json'} and {source / 'spec.json'} are two runs of one name ({diff}): "
                         f"{advice}")
    raise ValueError(f"{shipped / differing}: not what {source} ships (the same spec, trained again?): {advice}")


def _approved_by_outer(data: Path) -> bool:
    """Whether the manifest over data (data/'s, for data/noise) lists as data's manifest the one of data's files
    as they are, though data's manifest is another: a shipping stopped between the two writes of
    `write_manifest`, which the same command finishes."""
    outer = _outer(data)
    entry = _manifest(outer).get(f"{Path(os.path.abspath(data)).name}/{MANIFEST}") if outer else None
    if entry is None or (data / MANIFEST).is_file() and sha256(data / MANIFEST) == entry:
        return False
    try:
        return hashlib.sha256(current_manifest(data).encode()).hexdigest() == entry
    except ValueError as exc:  # a link on the way
        raise _tampered(exc) from None


def _check_target(data: Path, shipments: dict[Path, dict[str, bytes]]) -> None:
    """Refuse (ValueError, TamperedData), writing nothing, unless data is as shipping leaves it, or as a shipping
    of these runs cut short did: run folders whole (`_place`) but not yet listed, the index not yet rewritten,
    the manifest over data naming the one about to be written; and unless each run shipped already is shipped
    again as it is (`_refuse_replacing`)."""
    there = {source: data / "runs" / source.name for source in shipments if (data / "runs" / source.name).is_dir()}
    differing = {source: _difference(folder, shipments[source]) for source, folder in there.items()}
    rewritten = frozenset({f"runs/{source.name}/{name}" for source, differs in differing.items() if differs is None
                           for name in shipments[source]} | {"index.csv"})  # as they are, or anew from the runs
    if os.path.lexists(data / MANIFEST) or _listed_in_outer(data):
        if not _approved_by_outer(data):
            _verify_files(data, rewritten)
    else:
        try:
            stray = [p for p in manifest_files(data) if p.relative_to(data).as_posix() not in rewritten]
        except ValueError as exc:
            raise _tampered(exc) from None
        if stray:
            raise ValueError(f"DATA {data}: holds files but no {MANIFEST} (never shipped, or a shipping of other "
                             f"runs cut short, e.g. {stray[0]}): ship into a new or empty folder")
    for source, differs in differing.items():
        if differs is not None:
            _refuse_replacing(there[source], source, differs)


def _place(folder: Path, files: dict[str, bytes]) -> None:
    """Write a run folder whole or not at all: into a hidden folder (which no reader opens), renamed into place."""
    hidden = folder.with_name(f".{folder.name}.tmp")
    hidden.mkdir(parents=True)
    for name, content in files.items():
        write_atomic(hidden / name, content)
    os.rename(hidden, folder)


def ship(runs: Path, data: Path = DATA) -> list[dict]:
    """Copy every finished run under `runs` into data/runs/ and rewrite data/index.csv and data's manifest (and
    its entry in the manifest over it: data/'s, for data/noise); its index rows.

    Everything is checked first (ValueError, nothing written): runs holds a finished run, each with all its
    files; data is a folder that can be written and either holds no file yet or matches its manifest (`verify`),
    so that shipping never approves a file changed since the last shipping; a run of data is shipped again only
    as it is, to no effect. Each run folder is written whole or not at all, so a shipping cut short (kill -9) is
    finished by the same command.
    """
    data = Path(data)
    shipments = {folder: _shipment(folder) for folder in _finished(runs)}
    check_writable_folder(data, "DATA")
    _check_target(data, shipments)
    outer = _outer(data)
    for stale in (*(data / "runs").glob(".rb*_seed*.tmp"), *temp_files(data), *(temp_files(outer) if outer else ())):
        shutil.rmtree(stale) if stale.is_dir() else stale.unlink()  # what a shipping cut short was writing
    for source, files in shipments.items():
        if not os.path.lexists(data / "runs" / source.name):
            _place(data / "runs" / source.name, files)
    shipped = write_index(data)
    write_manifest(data)
    return shipped


def write_index(data: Path = DATA) -> list[dict]:
    """Rewrite data/index.csv from the run folders in data/runs/: one `run_summary` row per run."""
    entries = _index_rows(data)
    write_changed(Path(data) / "index.csv", _index_text(entries))
    return [row for _, _, row in entries]


def approve(data: Path) -> int:
    """Rewrite data's manifest from its files as they are now, re-approving them all as shipped (and its entry in
    the manifest over it); the number of files. ValueError, nothing written, unless data is an existing folder
    without a symbolic link whose manifest lists every file (a folder without one is approved whole; the manifest
    of a folder in it shipped on its own is that folder's to approve) and whose index.csv is exactly what its run
    folders give (a folder with neither is consistent)."""
    data = Path(data)
    if not data.is_dir():
        raise ValueError(f"--manifest {data}: {'not a folder' if data.exists() else 'no such folder'}; "
                         "a manifest is written only into an existing data folder")
    files = manifest_files(data)  # refuses a symbolic link
    if os.path.lexists(data / MANIFEST):
        listed = read_manifest(data)
        own = {f"{d.name}/{MANIFEST}" for d in own_manifest_folders(data)}
        new = _tops(data, {p.relative_to(data).as_posix() for p in files} - set(listed) - own, listed)
        if new:
            raise ValueError(f"{', '.join(map(str, new))}: not in {data / MANIFEST}, and --manifest approves no new "
                             f"file: remove {'them' if len(new) > 1 else 'it'}, ship runs with `python -m "
                             f"biflag.data.results RUNS {data}`, or delete {data / MANIFEST} to approve all afresh")
    if _has_runs(data):
        problem = _index_problem(data, _index_rows(data))
        if problem:
            raise ValueError(f"{problem}, so {data} is inconsistent: restore it, or ship the runs again "
                             "(`python -m biflag.data.results RUNS DATA`)")
    write_manifest(data)
    return len(files)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        """One line on stderr (no usage), exit status 2."""
        self.exit(2, f"{self.prog}: error: {' '.join(message.splitlines())}\n")


def _path(text: str) -> Path:
    """A folder argument; an empty one is refused, as it would name the current folder."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path names no folder")
    return Path(text)


def _parser() -> _Parser:
    parser = _Parser(
        prog="biflag.data.results", allow_abbrev=False,
        usage="python -m biflag.data.results [-h] RUNS [DATA]\n"
              "       python -m biflag.data.results --manifest DIR --force DIR",
        description="Ship the finished training runs in RUNS into the data folder DATA (copying their files and "
                    "rewriting DATA's index.csv and MANIFEST.sha256), or, with --manifest, re-approve a data "
                    "folder's files as they are now. Nothing is written unless everything checks.")
    parser.add_argument("runs", nargs="?", metavar="RUNS", type=_path,
                        help="a folder of training runs (`biflag sweep --out`); its finished rb*_seed* runs are "
                             "shipped")
    parser.add_argument("data", nargs="?", metavar="DATA", type=_path,
                        help=f"the data folder to ship into (default: {DATA}); new or empty, or matching its "
                             "manifest: a changed file is never re-approved by shipping")
    parser.add_argument("--manifest", metavar="DIR", type=_path,
                        help="rewrite DIR/MANIFEST.sha256 from DIR's files as they are, approving every one of them "
                             "as shipped; needs --force with the same folder, DIR must exist, hold no symbolic "
                             "link and no file its manifest does not list, and its index.csv must be what its run "
                             "folders give")
    parser.add_argument("--force", metavar="DIR", type=_path,
                        help="confirms --manifest DIR: the same folder again")
    return parser


def main(argv: list[str] | None = None) -> int:
    """`python -m biflag.data.results`: exit status 0, or 2 with one line on stderr and nothing written."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.manifest is None and args.force is not None:
        parser.error("--force only confirms --manifest DIR")
    if args.manifest is not None and args.runs is not None:
        parser.error(f"--manifest takes no RUNS or DATA (got {args.runs!r})")
    if args.manifest is not None and (args.force is None or os.path.abspath(args.force) != os.path.abspath(
            args.manifest)):
        parser.error(f"--manifest {args.manifest} re-approves every file in it: confirm with --force {args.manifest}")
    if args.manifest is None and args.runs is None:
        parser.error("RUNS is required: python -m biflag.data.results RUNS [DATA] (or --manifest DIR --force DIR)")
    try:
        if args.manifest is not None:
            count = approve(args.manifest)
            print(f"wrote {args.manifest / MANIFEST}: {count} files approved")
        else:
            target = args.data if args.data is not None else DATA
            rows = ship(args.runs, target)
            print(f"shipped {args.runs} into {target}: {len(rows)} runs in its index")
    except (OSError, ValueError) as exc:
        parser.error(describe_os_error(exc) if isinstance(exc, OSError) else str(exc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
