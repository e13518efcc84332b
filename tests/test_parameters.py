"""The notebooks' parameters: a bad one is one line naming it, before anything is drawn."""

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
