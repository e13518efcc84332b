"""Trained results in data/: shipping finished runs there, and loading them back.

data/runs/<run>/ holds per run what `biflag train` wrote, minus the checkpoint (never
shared) and the periodic genome snapshots: spec.json, config.ini, metadata.json,
best_genome.json, final_genome.json (best of the last generation) and history.csv
(fitness columns rounded to 7 significant digits, which keeps the whole sweep within
the size budget of the repository). data/index.csv lists every run, and
data/MANIFEST.sha256 (`sha256sum -c` format) the checksum of every file: each file is
checked against it whenever it is loaded, and the index against the run folders, so
that a changed, cut, deleted or added file, or a symbolic link, stops the analysis with a
line naming it.

`python -m biflag.data.results RUNS [DATA]` ships; `python -m biflag.data.results --manifest DIR
--force DIR` re-approves a data folder's files as they are (see `--help`).
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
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
    write_atomic,
    write_manifest,
)
from biflag.training.protocol import generation_kicks, generation_start
from biflag.training.runfiles import (
    HISTORY_COLUMNS,
    INDEX_COLUMNS,
    RunSpec,
    is_finished,
    run_summary,
)

DATA = Path(__file__).resolve().parents[2] / "data"
_ROUNDED = ("best", "mean", "std")


class MissingResult(LookupError):
    """data/ lacks a result that an analysis needs."""


class TamperedData(ValueError):
    """A file in data/ is not the one shipped: changed, cut, deleted or added since data/MANIFEST.sha256."""


_REPAIR = ("restore the data folder (git checkout data/), or after a deliberate change re-approve it with "
           "`python -m biflag.data.results --manifest DIR --force DIR`")
_COPIED = ("spec.json", "config.ini", "metadata.json", "best_genome.json")  # copied as they are
_manifests: dict[Path, tuple[tuple[int, ...], dict[str, str]]] = {}  # per manifest: its stat stamp, its digests


def _tampered(exc: Exception) -> TamperedData:
    """exc's one line (it names the file) as TamperedData, with how to repair."""
    return TamperedData(f"{describe_os_error(exc) if isinstance(exc, OSError) else exc}; {_REPAIR}")


def _manifest(data: Path) -> dict[str, str]:
    """data's manifest, read once per process (and again only if the file changes); TamperedData naming it if
    it is missing or not a manifest."""
    path = Path(os.path.abspath(Path(data) / MANIFEST))
    try:
        stat = path.lstat()
    except FileNotFoundError:
        raise TamperedData(f"{path}: missing, so the shipped files cannot be checked; {_REPAIR}") from None
    stamp = (stat.st_mtime_ns, stat.st_ctime_ns, stat.st_size, stat.st_ino, stat.st_mode)
    if path not in _manifests or _manifests[path][0] != stamp:
        try:
            _manifests[path] = (stamp, read_manifest(path.parent))
        except (OSError, ValueError) as exc:
            raise _tampered(exc) from None
    return _manifests[path][1]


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


def _shipped(data: Path) -> list[str]:
    """The names of data's files, once they are exactly those its manifest lists (TamperedData naming the first
    that is not: a symbolic link, a file or folder missing, or one not shipped). Cheap: no file is read."""
    data = Path(data)
    listed = _manifest(data)
    try:
        present = {p.relative_to(data).as_posix() for p in manifest_files(data)}
    except ValueError as exc:
        raise _tampered(exc) from None
    if present and not listed:
        raise TamperedData(f"{data / MANIFEST}: empty, but {data} holds {len(present)} files; {_REPAIR}")
    missing = sorted(set(listed) - present)
    if missing:
        raise TamperedData(f"{data / missing[0]}: shipped, but missing; {_REPAIR}")
    known = {"/".join(name.split("/")[:n]) for name in listed for n in range(1, name.count("/") + 2)}
    for name in sorted(present - set(listed)):
        parts = name.split("/")
        top = next("/".join(parts[:n]) for n in range(1, len(parts) + 1) if "/".join(parts[:n]) not in known)
        raise TamperedData(f"{data / top}: not shipped (not in {data / MANIFEST}); {_REPAIR}")
    return sorted(present)


def verify(data: Path = DATA) -> None:
    """Check every file of data against its manifest, and the manifest against the files (TamperedData); then,
    the same way, each sub-folder shipped on its own (data/noise/, data/rewards/: a folder with a manifest)."""
    data = Path(data)
    for name in _shipped(data):
        checked(data / name, data)
    for study in own_manifest_folders(data):
        verify(study)


def index(data: Path = DATA) -> list[dict[str, str]]:
    """data/index.csv, checked against the manifest, and the run folders in data/runs against both.

    Cheap (a stat per shipped file): the files themselves are checked when they are read.
    """
    data = Path(data)
    rows = read_csv(checked(data / "index.csv", data))
    shipped = {name.split("/")[1] for name in _shipped(data) if name.startswith("runs/")}
    folders = {f.name for f in (data / "runs").iterdir() if not f.name.startswith(".")} if (
        data / "runs").is_dir() else set()
    if folders - shipped:
        raise TamperedData(f"{data / 'runs' / sorted(folders - shipped)[0]}: not shipped (not in {MANIFEST}); "
                           f"{_REPAIR}")
    if len(rows) != len(shipped):
        raise TamperedData(f"{data / 'index.csv'} lists {len(rows)} runs, {data / 'runs'} holds {len(shipped)}; "
                           f"{_REPAIR}")
    return rows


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


def _shipment(folder: Path) -> dict[str, bytes]:
    """What shipping the finished run `folder` writes into its data/runs/ folder, {file name: content};
    ValueError naming a missing or malformed file. A run shipped before (its final_genome.json in place of
    the genome snapshots: a data folder's run copied back to resume a sweep) ships as it is."""
    run_summary(folder)  # its spec, metadata and history make an index row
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
    return {**{name: (folder / name).read_bytes() for name in _COPIED},
            "final_genome.json": genomes[-1].read_bytes(), "history.csv": history.encode()}


def ship(runs: Path, data: Path = DATA) -> list[dict]:
    """Copy every finished run under `runs` into data/runs/ and rewrite data/index.csv and data's manifest.

    Everything is checked first (ValueError, nothing written): runs holds a finished run, each with all its
    files; data is a folder that can be written and either holds no file yet or matches its manifest (`verify`),
    so that shipping never approves a file changed since the last shipping.
    """
    data = Path(data)
    shipments = {folder.name: _shipment(folder) for folder in _finished(runs)}
    check_writable_folder(data, "DATA")
    if os.path.lexists(data / MANIFEST):
        verify(data)
    else:
        try:
            stray = manifest_files(data)
        except ValueError as exc:
            raise _tampered(exc) from None
        if stray:
            raise ValueError(f"DATA {data}: holds files but no {MANIFEST} (never shipped, or a shipping cut short, "
                             f"e.g. {stray[0]}): ship into a new or empty folder")
    for name, files in shipments.items():
        for file, content in files.items():
            write_atomic(data / "runs" / name / file, content)
    shipped = write_index(data)
    write_manifest(data)
    return shipped


def _index_rows(data: Path) -> list[dict]:
    """data/index.csv's rows as data/runs/'s run folders give them: one `run_summary` row per run."""
    index = [run_summary(f) for f in sorted((Path(data) / "runs").glob("rb*_seed*"))]
    index.sort(key=lambda r: (r["reward"], r["rb"], r["mode"], r["seed"]))
    return index


def write_index(data: Path = DATA) -> list[dict]:
    """Rewrite data/index.csv from the run folders in data/runs/: one `run_summary` row per run."""
    index = _index_rows(data)
    write_atomic(Path(data) / "index.csv", csv_text(index, INDEX_COLUMNS))
    return index


def approve(data: Path) -> int:
    """Rewrite data's manifest from its files as they are now, re-approving them all as shipped; the number of
    files. ValueError, nothing written, unless data is an existing folder without a symbolic link whose
    index.csv is exactly what its run folders give (a folder with neither is consistent)."""
    data = Path(data)
    if not data.is_dir():
        raise ValueError(f"--manifest {data}: {'not a folder' if data.exists() else 'no such folder'}; "
                         "a manifest is written only into an existing data folder")
    files = manifest_files(data)  # refuses a symbolic link
    table, runs = data / "index.csv", data / "runs"
    if table.exists() or runs.exists():
        entries = sorted(f for f in runs.iterdir() if not f.name.startswith(".")) if runs.is_dir() else (
            [runs] if runs.exists() else [])
        others = [f for f in entries if not (f.is_dir() and f.match("rb*_seed*"))]
        if others:
            raise ValueError(f"{others[0]}: not a run folder, so {data} is not a data folder to approve")
        if not table.is_file() or table.read_bytes() != csv_text(_index_rows(data), INDEX_COLUMNS).encode():
            raise ValueError(f"{table}: not what the run folders in {runs} give, so {data} is inconsistent: "
                             "restore it, or ship the runs again (`python -m biflag.data.results RUNS DATA`)")
    write_manifest(data)
    return len(files)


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


def study_index(data: Path) -> list[dict[str, str]]:
    """`index` of a study's folder, or no rows if the folder is missing or empty (nothing shipped yet); a folder
    with files but no index or manifest (a first shipping cut short, say) is TamperedData, not "nothing"."""
    data = Path(data)
    if not os.path.lexists(data):
        return []
    try:
        if not os.path.lexists(data / MANIFEST) and not manifest_files(data):
            return []
    except ValueError as exc:  # a link on the way
        raise _tampered(exc) from None
    return index(data)


def available(data: Path = DATA) -> list[tuple[float, str]]:
    """The (R_b, mode) pairs with at least one shipped run (none if data holds neither index nor manifest)."""
    return sorted({(float(r["rb"]), r["mode"]) for r in study_index(data)})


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
    """All shipped runs of (R_b, mode), by seed, whose RunSpec matches `spec` (default: the paper's, speed
    without noise; e.g. kT=0.01, or reward="speed-dipole", reward_args={...}); MissingResult if there are none.

    R_b and the mode match the run's spec exactly; a mode other than 'S' or 'N' is a ValueError.
    """
    check_mode(mode)
    if os.path.lexists(Path(data) / MANIFEST):
        index(data)  # the folders are the shipped ones
    wanted = {"rb": rb, "mode": mode, "reward": "speed", "kT": 0.0, **spec}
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
            f"`make sweep-noise`, `make sweep-rewards`), then ship them with `python -m biflag.data.results runs {data}`"
        )
    return found


def best_run(rb: float, mode: str, data: Path = DATA, **spec: object) -> Run:
    """The run (of `runs`) whose best genome (the one analysed) has the highest recorded fitness.

    The paper analyses the best run; ranking runs by the fitness of the very genome that
    is then analysed keeps the choice and the analysis consistent.
    """
    return max(runs(rb, mode, data, **spec), key=lambda r: r.best_record["fitness"])


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        """One line on stderr (no usage), exit status 2."""
        self.exit(2, f"{self.prog}: error: {' '.join(message.splitlines())}\n")


def _parser() -> _Parser:
    parser = _Parser(
        prog="biflag.data.results", allow_abbrev=False,
        usage="python -m biflag.data.results [-h] RUNS [DATA]\n       python -m biflag.data.results --manifest DIR --force DIR",
        description="Ship the finished training runs in RUNS into the data folder DATA (copying their files and "
                    "rewriting DATA's index.csv and MANIFEST.sha256), or, with --manifest, re-approve a data "
                    "folder's files as they are now. Nothing is written unless everything checks.")
    parser.add_argument("runs", nargs="?", metavar="RUNS",
                        help="a folder of training runs (`biflag sweep --out`); its finished rb*_seed* runs are "
                             "shipped")
    parser.add_argument("data", nargs="?", metavar="DATA",
                        help=f"the data folder to ship into (default: {DATA}); new or empty, or matching its "
                             "manifest: a changed file is never re-approved by shipping")
    parser.add_argument("--manifest", metavar="DIR", type=Path,
                        help="rewrite DIR/MANIFEST.sha256 from DIR's files as they are, approving every one of them "
                             "as shipped; needs --force with the same folder, DIR must exist, hold no symbolic "
                             "link, and its index.csv must be what its run folders give")
    parser.add_argument("--force", metavar="DIR", type=Path,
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
            target = Path(args.data) if args.data is not None else DATA
            rows = ship(Path(args.runs), target)
            print(f"shipped {args.runs} into {target}: {len(rows)} runs in its index")
    except (OSError, ValueError) as exc:
        parser.error(describe_os_error(exc) if isinstance(exc, OSError) else str(exc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
