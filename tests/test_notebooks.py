"""Every notebook runs headlessly through papermill in quick mode and writes its figures."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import papermill
import pytest

from biflag.analysis import noise
from biflag.data import results

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
PRESENT = results.available()
RB = PRESENT[0][0] if PRESENT else None  # any body size that data/ holds, for quick runs
NOISE_RB = next((rb for rb, mode in PRESENT if noise.trained_levels(results.DATA / "noise", rb, mode)), None)

CASES = {
    "01_model": ({}, ["fig1_model"]),
    "02_training": ({"rbs": [RB], "network_rb": RB}, ["figB_training", "figB_network"]),
    "03_performance": ({"rbs": [RB]}, ["fig2_performance", "paper_numbers"]),
    "04_gaits": ({"rb_gait": RB, "rb_forces": RB, "rbs": [RB]}, ["figA_trajectories", "fig3_arm_lengths",
                                                                 "fig4_active_forces"]),
    "05_flows_and_dipoles": ({"rb": RB, "mode": "S", "rbs": [RB]}, ["fig5_flows"]),
    "06_policies": ({"rbs": [RB]}, ["fig_policy"]),
    "07_circular_comparison": ({"rbs": [RB], "shown": RB}, ["figcmp_circular"]),
    "08_noise": ({"rbs": [RB], "sync_rb": RB, "trained_rbs": [NOISE_RB or RB]},
                 ["fig_noise_speed", "fig_noise_synchrony",
                  *(["fig_noise_training", "fig_noise_selection"] if NOISE_RB else [])]),
    "09_rewards": ({"rbs": [RB], "front_rbs": [RB]}, []),  # its figures need data/rewards/, which may be empty
}


def test_every_notebook_is_tested():
    assert {p.stem for p in NOTEBOOKS.glob("[0-9]*.ipynb")} == set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_notebook_runs_in_quick_mode(name, tmp_path):
    params, figures = CASES[name]
    if params and RB is None:
        pytest.skip("data/ holds no trained runs")
    out = tmp_path / "figures"
    papermill.execute_notebook(
        str(NOTEBOOKS / f"{name}.ipynb"), str(tmp_path / f"{name}.ipynb"), cwd=str(NOTEBOOKS),
        parameters={"quick": True, "explore": False, "out_dir": str(out), "data_dir": str(results.DATA), **params},
        progress_bar=False, kernel_name="python3",
    )
    for fig in figures:
        written = list(out.glob(f"{fig}.*"))
        assert written, f"{name} did not write {fig}"


@pytest.mark.parametrize("path", sorted(NOTEBOOKS.glob("*.ipynb")), ids=lambda p: p.stem)
def test_sources_are_committed_without_outputs(path):
    nb = json.loads(path.read_text())
    assert "papermill" not in nb["metadata"]
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [] and cell["execution_count"] is None
            assert "papermill" not in cell["metadata"]
    assert sum("parameters" in c["metadata"].get("tags", []) for c in nb["cells"]) == 1


@pytest.mark.parametrize("path", sorted(NOTEBOOKS.glob("*.ipynb")), ids=lambda p: p.stem)
def test_every_cell_has_its_own_id(path):
    """nbformat 4.5 requires a cell id (a missing one is a warning now, an error in future nbformat)."""
    nb = json.loads(path.read_text())
    ids = [cell.get("id") for cell in nb["cells"]]
    assert (nb["nbformat"], nb["nbformat_minor"]) >= (4, 5) and None not in ids and len(set(ids)) == len(ids), ids


#: The most code lines (not blank, not comments) a notebook cell holds: a call and what shows it.
MAX_CELL_LINES = 12
#: The notebooks whose study is one library call (`noise.study`, `other_rewards.study`): no loop of their own.
STUDIES = ("08_noise", "09_rewards")


def _code_cells(path: Path) -> list[str]:
    return ["".join(c["source"]) for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code"]


def _code_lines(source: str) -> int:
    return sum(bool(line.strip()) and not line.strip().startswith("#") for line in source.splitlines())


@pytest.mark.parametrize("path", sorted(NOTEBOOKS.glob("*.ipynb")), ids=lambda p: p.stem)
def test_every_cell_is_short(path):
    """A notebook calls and shows: the analysis is in the library, so no cell grows past MAX_CELL_LINES."""
    long = {i: n for i, n in enumerate(map(_code_lines, _code_cells(path))) if n > MAX_CELL_LINES}
    assert not long, f"{path.stem}: code cells (index: lines) longer than {MAX_CELL_LINES}: {long}"


@pytest.mark.parametrize("name", STUDIES)
def test_the_studies_notebooks_hold_no_loop(name):
    """Notebooks 08 and 09 call their study and show it: no loop over (R_b, mode), no comprehension picking rows."""
    loops = (ast.For, ast.While, ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)
    found = [type(node).__name__ for source in _code_cells(NOTEBOOKS / f"{name}.ipynb")
             for node in ast.walk(ast.parse(source)) if isinstance(node, loops)]
    assert not found, f"{name} loops itself: {found}"
