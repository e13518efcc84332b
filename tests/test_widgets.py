"""The explorers build, draw a complete picture without a display, and redraw in place when a control moves."""

import io

import ipywidgets as w
import numpy as np
import PIL.Image
import pytest

from biflag.analysis import noise, noise_levels, other_rewards
from biflag.data import results
from biflag.figures import widgets
from biflag.model.kernel import simulate
from biflag.model.params import Params
from biflag.model.policies import sign_policy

# The paper's values everywhere: they stroke at R_b = 5 and not at R_b = 8 (no optimisation needed here).
PAPER = {rb: (-5.0, 8.0, 1.5) for rb in widgets.RB_STEPS}


def _controls(box):
    return {c.description.split(" ")[0]: c for row in box.children if isinstance(row, w.HBox) for c in row.children}


def _opaque(png: bytes) -> bool:
    return bool(np.asarray(PIL.Image.open(io.BytesIO(png)).convert("RGBA"))[..., 3].min() == 255)


def test_policy_explorer_redraws_in_place_and_says_when_there_is_no_stroke():
    box = widgets.policy_explorer(starts=PAPER)
    figure, first = box.figure, box.image.value
    assert "µm/s" in box.status.value and _opaque(first)
    controls = _controls(box)
    controls["l_b"].value = 9.5
    assert box.figure is figure and box.image.value != first and _opaque(box.image.value)
    controls["R_b"].value = 8.0  # the paper's values do not stroke there
    assert "no stroke" in box.status.value and "1/s" not in box.status.value
    assert controls["l_b"].value == 8.0  # a new body size starts from its own values


def test_a_stuck_swimmer_is_no_stroke():
    g, why = widgets._stroke(sign_policy(-5.0, 8.0, 1.5), Params(R_b=6.0), 0.1)
    assert g is None and "the swimmer stops" in why and "no stroke" in why


def test_policy_explorer_starts_from_given_values():
    box = widgets.policy_explorer(rb=6.0, starts={**PAPER, 6.0: (-6.0, 10.0, 1.5)})
    assert [_controls(box)[k].value for k in ("l_a", "l_b", "c_a")] == [-6.0, 10.0, 1.5]


def test_flow_viewer_precomputes_its_frames():
    traj = simulate(sign_policy(-5.0, 8.0, 1.5), Params(R_b=5.0), 6000)
    box = widgets.flow_viewer(traj, n=12, frames=4)
    frame = _controls(box)["frame"]
    pictures = {box.image.value}
    for k in range(1, 4):
        frame.value = k
        pictures.add(box.image.value)
    assert len(pictures) == 4 and all(map(_opaque, pictures))


@pytest.mark.skipif(not results.available(), reason="data/ holds no trained runs")
def test_run_browser_names_the_run_and_spans_the_shipped_seeds():
    box = widgets.run_browser(results.DATA)
    controls = _controls(box)
    seeds = [r.spec.seed for r in results.runs(controls["R_b"].value, controls["mode"].value)]
    assert (controls["seed"].min, controls["seed"].max) == (min(seeds), max(seeds))
    controls["seed"].value = seeds[-1]
    assert f"seed{seeds[-1]}" in box.status.value
    before = box.image.value
    controls["frame"].value = 30
    assert box.image.value != before and _opaque(box.image.value)



def _moves(box, moves):
    """Set each control to each value in turn: after every move the status and picture are new and complete."""
    controls = _controls(box)
    for name, value in moves:
        before = (box.status.value, box.image.value)
        controls[name].value = value
        assert controls[name].value == value and _opaque(box.image.value), (name, value)
        assert box.image.value != before[1] and box.status.value != before[0], (name, value)


@pytest.mark.skipif(not results.available(), reason="data/ holds no trained runs")
def test_noise_explorer_moves_and_swims_the_study_s_realization():
    box = widgets.noise_explorer(results.DATA)
    controls = _controls(box)
    assert controls["kT"].options[0][0] == f"{noise.ROOM_KT:.3g}" and len(controls["kT"].options) == len(
        noise.KT_LEVELS)
    _moves(box, [("kT", 13), ("realization", 3), ("mode", "N"), ("R_b", 8.0), ("kT", 9), ("mode", "S")])
    assert "locking" in box.status.value and "per stroke" in box.status.value
    # the record shown is the first NOISE_STEPS steps of the study's record of that realization (its kicks, its start)
    level, r = len(noise.KT_LEVELS) - 1, 1
    shown = widgets._noisy_record(results.DATA, 5.0, "S", level, r)
    study = noise_levels.record(5.0, "S", noise.KT_LEVELS[level], level, r, widgets.NOISE_STEPS, results.DATA)
    assert (shown.sync.slips, shown.sync.flips, shown.sync.locking, shown.D) == (
        study["slips"], study["flips"], study["locking"], study["D"])
    assert shown.sync.slips > 0 and len(shown.slips) >= shown.sync.slips and len(shown.flips) >= shown.sync.flips
    assert np.all(np.diff(shown.slips) >= 0) and shown.slips[-1] < shown.traj.steps + 1


@pytest.mark.skipif(not other_rewards.trained(results.DATA / "rewards", other_rewards.DIPOLE_REWARD)
                    or not other_rewards.trained(results.DATA / "rewards", other_rewards.EFFICIENCY_REWARD),
                    reason="data/rewards holds no runs of the two rewards")
def test_rewards_explorer_moves_and_keeps_the_body_size():
    box = widgets.rewards_explorer(results.DATA)
    controls = _controls(box)
    assert "trained for speed" in box.status.value and "trained for stroke-efficiency" in box.status.value
    _moves(box, [("reward", "dipole"), ("R_b", 8.0)])
    assert all("X =" in v for v in controls["variant"].options)
    _moves(box, [("variant", controls["variant"].options[-1])])
    _moves(box, [("reward", "efficiency")])
    assert controls["R_b"].value == 8.0 and controls["variant"].options == ("S",)  # the body size kept
    _moves(box, [("R_b", 5.0), ("variant", "N")])
