"""The studies' answers kept between the notebook that computes them and the report that prints them.

Notebook 08 (09) writes its `NoiseStudy` (`RewardsStudy`) into one JSON file in its output folder (`write`);
`REPRODUCTION.md` reads it back (`read`). Only the answers are kept: a field marked `NOT_CACHED` (what the figures
draw) is left out and read back as its default. A cache written by another biflag version, or that does not parse
into this version's rows, is `StaleAnswers`.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from pathlib import Path

import biflag
from biflag.analysis.noise import NoiseStudy
from biflag.analysis.other_rewards import RewardsStudy
from biflag.storage import read_json, write_json

#: A study's cache file in the notebooks' output folder, by study, and the notebook that writes it.
STUDIES = {"noise": (NoiseStudy, "08"), "rewards": (RewardsStudy, "09")}

Study = NoiseStudy | RewardsStudy


class StaleAnswers(ValueError):
    """A study's cache that this version cannot read: the one-line reason and what to run."""


def path(out: Path, study: str) -> Path:
    return Path(out) / f"answers_{study}.json"


def _cached(cls: type) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if f.metadata.get("cached", True)]


def write(out: Path, study: Study) -> Path:
    """Write a study's answers into its cache in `out` (the notebooks' output folder); its path."""
    name = next(name for name, (cls, _) in STUDIES.items() if isinstance(study, cls))
    rows = {f.name: [dataclasses.asdict(row) for row in getattr(study, f.name)] for f in _cached(type(study))}
    file = path(out, name)
    write_json(file, {"biflag": biflag.__version__, "study": name, "rows": rows})
    return file


def read(out: Path, study: str) -> Study | None:
    """A study's answers from its cache in `out`; None if its notebook has not written one (StaleAnswers if it
    cannot be read as this version's rows)."""
    file = path(out, study)
    if not file.exists():
        return None
    cls, notebook = STUDIES[study]
    redo = f"run `make paper` (or notebook {notebook})"
    try:
        cached = read_json(file)
        if cached.get("biflag") != biflag.__version__ or cached.get("study") != study:
            raise StaleAnswers(f"{file}: written by biflag {cached.get('biflag')}, this is"
                               f" {biflag.__version__}: {redo}")
        return _load(cls, cached["rows"])
    except StaleAnswers:
        raise
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise StaleAnswers(f"{file}: unreadable ({type(exc).__name__}: {str(exc).splitlines()[0][:80]}): {redo}"
                           ) from None


def _load(cls: type, values: Mapping):
    """A dataclass from its cached fields (tuples of rows, tuples of numbers), refusing missing or unknown ones."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in _cached(cls)}
    if set(values) != names:
        raise TypeError(f"{cls.__name__} fields differ: {sorted(set(values) ^ names)}")
    out = {}
    for name, value in values.items():
        args = typing.get_args(hints[name])
        if typing.get_origin(hints[name]) is tuple:
            out[name] = tuple(_load(args[0], v) if dataclasses.is_dataclass(args[0]) else v for v in value)
        else:
            out[name] = value
    return cls(**out)
