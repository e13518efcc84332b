"""The notebooks' parameters, checked in the cell after the parameters cell: one line naming a bad one.

Papermill injects parameters as they are typed (`-p rb 1e308`, `-y "rbs: []"`); without a check they end deep in
matplotlib or in max() of nothing. A notebook calls `check(name=value, ...)` with its parameters; each is checked
by its name's kind.
"""

from __future__ import annotations

from pathlib import Path

from biflag.model.params import Params

_RADII = {"rb", "network_rb", "rb_gait", "rb_forces", "sync_rb", "shown"}
_RADIUS_LISTS = {"rbs", "fit_rbs", "trained_rbs", "front_rbs"}
_COUNTS = {"realizations": 2, "evaluations": 1}  # the smallest allowed
_FLAGS = {"quick", "explore"}


def _radius(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"parameter {name} must be a body radius (a number), got {value!r}")
    try:
        Params(R_b=float(value))
    except ValueError as exc:  # R_b's own bounds (params.MAX_RB: also the largest the pictures hold), said of it
        raise ValueError(f"parameter {name}: {str(exc).removeprefix('parameter ')}") from None
    return float(value)


def check(**parameters: object) -> None:
    """ValueError (one line, naming the parameter) unless every parameter is of its kind and in range."""
    for name, value in parameters.items():
        if name in _RADII:
            _radius(name, value)
        elif name in _RADIUS_LISTS:
            if not isinstance(value, (list, tuple)) or not value:
                raise ValueError(f"parameter {name} must be a non-empty list of body radii, got {value!r}")
            for rb in value:
                _radius(f"{name} entry", rb)
        elif name in _COUNTS:
            if isinstance(value, bool) or not isinstance(value, int) or value < _COUNTS[name]:
                raise ValueError(f"parameter {name} must be an integer >= {_COUNTS[name]}, got {value!r}")
        elif name in _FLAGS:
            if not isinstance(value, bool):
                raise ValueError(f"parameter {name} must be True or False, got {value!r}")
        elif name == "mode":
            if value not in ("S", "N"):
                raise ValueError(f"parameter mode must be 'S' or 'N', got {value!r}")
        elif name == "data_dir":
            if not Path(str(value)).is_dir():
                raise ValueError(f"parameter data_dir must be a folder of shipped results, got {value!r}")
        elif name == "out_dir":
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"parameter out_dir must name a folder, got {value!r}")
        else:
            raise ValueError(f"unknown notebook parameter {name}")
