"""The notebooks' parameters: a bad one is one line naming it, before anything is drawn."""

import ast
import json
from pathlib import Path

import papermill
import pytest

from biflag.figures import parameters

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


@pytest.mark.parametrize("given, words", [
    ({"rb": 1e308}, "parameter rb: R_b must exceed 2.667 and be at most 20 "),
    ({"rb": 20.5}, "parameter rb: R_b must exceed 2.667 and be at most 20 "),
    ({"rb": 1.0}, "parameter rb: R_b must exceed 2.667"),
    ({"rb": float("nan")}, "parameter rb: R_b must be a finite number"),
    ({"network_rb": "6"}, "parameter network_rb must be a body radius"),
    ({"rbs": []}, "parameter rbs must be a non-empty list"),
    ({"fit_rbs": [5.0, 2.0]}, "parameter fit_rbs entry: R_b must exceed"),
    ({"realizations": 1}, "parameter realizations must be an integer >= 2"),
    ({"evaluations": 2.5}, "parameter evaluations must be an integer"),
    ({"quick": "no"}, "parameter quick must be True or False"),
    ({"mode": "X"}, "parameter mode must be 'S' or 'N'"),
    ({"data_dir": "/nonexistent/data"}, "parameter data_dir must be a folder"),
    ({"colour": 1}, "unknown notebook parameter colour"),
])
def test_a_bad_parameter_is_one_line_naming_it(given, words):
    with pytest.raises(ValueError, match=words) as info:
        parameters.check(**given)
    assert "\n" not in str(info.value)


def test_the_defaults_pass():
    parameters.check(data_dir=".", out_dir="figures", quick=False, explore=True, rb=5.0, rbs=[3.0, 8.0],
                     realizations=32, mode="N", evaluations=480)


@pytest.mark.parametrize("notebook, given, words", [
    ("01_model", {"rb": 1e308}, "parameter rb: R_b must exceed 2.667 and be at most 20"),
    ("02_training", {"rbs": []}, "parameter rbs must be a non-empty list"),
])
def test_a_notebook_refuses_a_bad_parameter_in_its_first_cell(tmp_path, notebook, given, words):
    with pytest.raises(papermill.PapermillExecutionError, match=words) as info:
        papermill.execute_notebook(NOTEBOOKS / f"{notebook}.ipynb", tmp_path / "out.ipynb", cwd=str(NOTEBOOKS),
                                   parameters={**given, "explore": False, "out_dir": str(tmp_path)},
                                   progress_bar=False)
    assert info.value.exec_count <= 3  # the cell after the parameters (and papermill's injected one)


@pytest.mark.parametrize("path", sorted(NOTEBOOKS.glob("*.ipynb")), ids=lambda path: path.stem)
def test_every_notebook_checks_every_parameter_in_the_cell_after_them(path):
    """Issue 34.14: `-y "rbs: []"` ended notebooks 02, 04 and 06 in matplotlib's StopIteration. Each notebook's
    cell after its parameters passes each parameter, by its own name, to parameters.check, before anything else."""
    cells = json.loads(path.read_text())["cells"]
    (at,) = [i for i, cell in enumerate(cells) if "parameters" in cell["metadata"].get("tags", [])]
    names = {target.id for node in ast.parse("".join(cells[at]["source"])).body if isinstance(node, ast.Assign)
             for target in node.targets}
    first = ast.parse("".join(cells[at + 1]["source"])).body
    calls = [node.value for node in first if isinstance(node, ast.Expr) and isinstance(node.value, ast.Call)]
    assert calls and ast.unparse(calls[0].func) == "parameters.check", path.stem
    before = first[: next(i for i, node in enumerate(first) if isinstance(node, ast.Expr) and node.value is calls[0])]
    assert all(isinstance(node, (ast.Import, ast.ImportFrom)) for node in before), path.stem  # nothing runs first
    passed = {(k.arg, ast.unparse(k.value)) for k in calls[0].keywords}
    assert passed == {(name, name) for name in names}, (path.stem, names ^ {k for k, _ in passed})
