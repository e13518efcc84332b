"""Trained results in data/: shipping finished runs there, and loading them back.

data/runs/<run>/ holds per run what `biflag train` wrote, minus the checkpoint (never
shared) and the periodic genome snapshots: spec.json, config.ini, metadata.json,
best_genome.json, final_genome.json (best of the last generation) and history.csv
(fitness columns rounded to 7 significant digits, which keeps the whole sweep within
the size budget of the repository). data/index.csv lists every run, and
data/MANIFEST.sha256 (`sha256sum -c` format) the checksum of every file: each file is
checked against it whenever it is loaded, and the index against the run folders, so
that a changed, cut or deleted file stops the analysis with a line naming it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from biflag.model import simulate
from biflag.params import ANALYSIS_STEPS
from biflag.policies import Policy, compile_genome
from biflag.rewards import reward_arguments
from biflag.runfiles import (
    HISTORY_COLUMNS,
    INDEX_COLUMNS,
    RunSpec,
    generation_kicks,
    generation_start,
    is_finished,
    load_config,
    run_summary,
)
from biflag.storage import (
    MANIFEST,
    genome_from_dict,
    manifest_files,
    read_csv,
    read_csv_columns,
    read_json,
    read_manifest,
    sha256,
    write_atomic,
    write_csv,
    write_manifest,
)
from biflag.trajectory import Trajectory

DATA = Path(__file__).resolve().parent.parent / "data"
_ROUNDED = ("best", "mean", "std")


class MissingResult(LookupError):
    """data/ lacks a result that an analysis needs."""


class TamperedData(ValueError):
    """A file in data/ is not the one shipped: changed, cut, deleted or added since data/MANIFEST.sha256."""


_REPAIR = "restore data/ (git checkout data/), or after a deliberate re-ship run `python -m biflag.results --manifest`"
_manifests: dict[Path, tuple[tuple[int, int], dict[str, str]]] = {}  # per manifest: (mtime_ns, size), its digests


def _manifest(data: Path) -> dict[str, str]:
    """data's manifest, read once per process (and again only if the file changes)."""
    path = (Path(data) / MANIFEST).resolve()
    try:
        stat = path.stat()
    except FileNotFoundError:
        raise TamperedData(f"{path}: missing, so the shipped files cannot be checked; {_REPAIR}") from None
    stamp = (stat.st_mtime_ns, stat.st_size)
    if path not in _manifests or _manifests[path][0] != stamp:
        _manifests[path] = (stamp, read_manifest(path.parent))
    return _manifests[path][1]


def checked(path: Path, data: Path = DATA) -> Path:
    """path, a file under data, once its sha256 matches data's manifest (TamperedData naming it otherwise)."""
    path, data = Path(path), Path(data)
    name = path.resolve().relative_to(data.resolve()).as_posix()
    expected = _manifest(data).get(name)
    if expected is None:
        raise TamperedData(f"{path}: not in {data / MANIFEST}; {_REPAIR}")
    if not path.is_file():
        raise TamperedData(f"{path}: shipped, but missing; {_REPAIR}")
    if sha256(path) != expected:
        raise TamperedData(f"{path}: changed since it was shipped (its sha256 is not the manifest's); {_REPAIR}")
    return path


def verify(data: Path = DATA) -> None:
    """Check every file of data against its manifest, and the manifest against the files (TamperedData)."""
    listed = set(_manifest(data))
    for path in manifest_files(data):
        checked(path, data)
        listed.discard(path.relative_to(data).as_posix())
    if listed:
        raise TamperedData(f"{Path(data) / sorted(listed)[0]}: shipped, but missing; {_REPAIR}")


def index(data: Path = DATA) -> list[dict[str, str]]:
    """data/index.csv, checked against the manifest, and the run folders in data/runs against both.

    Cheap (a stat per shipped file): the files themselves are checked when they are read.
    """
    data = Path(data)
    rows = read_csv(checked(data / "index.csv", data))
    listed = _manifest(data)
    missing = sorted(name for name in listed if not (data / name).is_file())
    if missing:
        raise TamperedData(f"{data / missing[0]}: shipped, but missing; {_REPAIR}")
    shipped = {name.split("/")[1] for name in listed if name.startswith("runs/")}
    folders = {f.name for f in (data / "runs").iterdir() if not f.name.startswith(".")} if (
        data / "runs").is_dir() else set()
    if folders - shipped:
        raise TamperedData(f"{data / 'runs' / sorted(folders - shipped)[0]}: not shipped (not in {MANIFEST}); "
                           f"{_REPAIR}")
    if len(rows) != len(shipped):
        raise TamperedData(f"{data / 'index.csv'} lists {len(rows)} runs, {data / 'runs'} holds {len(shipped)}; "
                           f"{_REPAIR}")
    return rows


def ship(runs: Path, data: Path = DATA) -> list[dict]:
    """Copy every finished run under `runs` into data/runs/ and rewrite data/index.csv."""
    for folder in sorted(Path(runs).glob("rb*_seed*")):
        if not is_finished(folder):
            continue
        target = data / "runs" / folder.name
        target.mkdir(parents=True, exist_ok=True)
        for name in ("spec.json", "config.ini", "metadata.json", "best_genome.json"):
            write_atomic(target / name, (folder / name).read_bytes())
        last = max((folder / "genomes").glob("gen_*.json"))
        write_atomic(target / "final_genome.json", last.read_bytes())
        rows = read_csv(folder / "history.csv")
        for row in rows:
            for key in _ROUNDED:
                row[key] = f"{float(row[key]):.7g}"
        write_csv(target / "history.csv", rows, HISTORY_COLUMNS)
    shipped = write_index(data)
    write_manifest(data)
    return shipped


def write_index(data: Path = DATA) -> list[dict]:
    """Rewrite data/index.csv from the run folders in data/runs/: one `run_summary` row per run."""
    index = [run_summary(f) for f in sorted((data / "runs").glob("rb*_seed*"))]
    index.sort(key=lambda r: (r["reward"], r["rb"], r["mode"], r["seed"]))
    write_csv(data / "index.csv", index, INDEX_COLUMNS)
    return index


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
    def best_record(self) -> dict:
        return read_json(self.file("best_genome.json"))

    @property
    def final_record(self) -> dict:
        """The best genome of the last generation."""
        return read_json(self.file("final_genome.json"))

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

    def trajectory(self, steps: int = ANALYSIS_STEPS) -> Trajectory:
        """The best genome swimming from the initial conditions its fitness was measured in.

        The paper analyses the best policies "using the same conditions as in the RL
        training runs"; the first 10^4 steps reproduce the recorded fitness exactly.
        """
        return simulate(self.policy(), self.spec.params, steps, pos0=self.initial_positions(), kicks=self.kicks(steps))


def available(data: Path = DATA) -> list[tuple[float, str]]:
    """The (R_b, mode) pairs with at least one shipped run (none if data holds neither index nor manifest)."""
    if not ((Path(data) / "index.csv").exists() or (Path(data) / MANIFEST).exists()):
        return []
    return sorted({(float(r["rb"]), r["mode"]) for r in index(data)})


def select(rbs: list[float], modes: list[str], data: Path = DATA) -> list[tuple[float, str]]:
    """The requested (R_b, mode) pairs that data/ holds; prints how to make the others.

    Raises MissingResult (saying how to make them) if data/ holds none of them.
    """
    present = set(available(data))
    wanted = [(float(rb), m) for rb in rbs for m in modes]
    missing = [key for key in wanted if key not in present]
    if missing:
        message = (f"{data} lacks runs for {', '.join(f'R_b={rb:g} {m}' for rb, m in missing)}: train them with "
                   "`make sweep` (or `biflag sweep --rb ... --mode ...`), then `python -m biflag.results runs`")
        if len(missing) == len(wanted):
            raise MissingResult(message)
        print(message)
    return [key for key in wanted if key in present]


def runs(rb: float, mode: str, data: Path = DATA, **spec: object) -> list[Run]:
    """All shipped runs of (R_b, mode), by seed, whose RunSpec matches `spec` (default: the paper's, speed
    without noise; e.g. kT=0.01, or reward="speed-dipole", reward_args={...}); MissingResult if there are none."""
    if (Path(data) / MANIFEST).exists():
        index(data)  # the folders are the shipped ones
    wanted = {"reward": "speed", "kT": 0.0, **spec}
    if "reward_args" in wanted:  # as RunSpec keeps them: with their defaults
        wanted["reward_args"] = reward_arguments(str(wanted["reward"]), wanted["reward_args"])
    specs = ((run, run.spec) for run in (Run(f) for f in (Path(data) / "runs").glob(f"rb{rb:g}_{mode}_*seed*")))
    matching = [(s.seed, run) for run, s in specs if all(getattr(s, k) == v for k, v in wanted.items())]
    found = [run for _, run in sorted(matching, key=lambda pair: pair[0])]
    if not found:
        extra = "".join(f" --{k.replace('_', '-')} {v}" for k, v in spec.items() if k != "reward_args")
        raise MissingResult(
            f"{data}/runs has no trained runs for R_b = {rb:g}, mode {mode}{extra}: train them with "
            f"`biflag sweep --rb {rb:g} --mode {mode}{extra} --seeds 5 --out runs` (or `make sweep`, "
            f"`make sweep-noise`, `make sweep-rewards`), then ship them with `python -m biflag.results runs {data}`"
        )
    return found


def best_run(rb: float, mode: str, data: Path = DATA, **spec: object) -> Run:
    """The run (of `runs`) whose best genome (the one analysed) has the highest recorded fitness.

    The paper analyses the best run; ranking runs by the fitness of the very genome that
    is then analysed keeps the choice and the analysis consistent.
    """
    return max(runs(rb, mode, data, **spec), key=lambda r: r.best_record["fitness"])


if __name__ == "__main__":  # python -m biflag.results [RUNS [DATA]] ships RUNS into DATA; --manifest [DATA] rewrites it
    import sys

    if sys.argv[1:2] == ["--manifest"]:
        target = Path(sys.argv[2]) if len(sys.argv) > 2 else DATA
        write_manifest(target)
        print(f"wrote {target / MANIFEST}: {len(read_manifest(target))} files, {len(index(target))} runs")
    else:
        target = Path(sys.argv[2]) if len(sys.argv) > 2 else DATA
        rows = ship(Path(sys.argv[1] if len(sys.argv) > 1 else "runs"), target)
        print(f"shipped {len(rows)} runs into {target}")
