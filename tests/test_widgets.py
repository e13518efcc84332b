"""The explorers build, draw once without a display, and redraw when a control moves."""

import ipywidgets as w

from biflag import results, widgets
from biflag.model import simulate
from biflag.params import Params
from biflag.policies import sign_policy


def _outputs(box):
    return [c for c in box.children if isinstance(c, w.Output)]


def _controls(box):
    return [c for row in box.children if isinstance(row, w.HBox) for c in row.children]


def test_policy_explorer_redraws_on_a_slider():
    box = widgets.policy_explorer()
    out = _outputs(box)[0]
    first = out.figure.axes[0].get_title()
    assert "um/s" in first
    slider = next(c for c in _controls(box) if c.description == "l_b")
    slider.value = 9.5
    assert out.figure.axes[0].get_title() != first


def test_flow_viewer_and_run_browser_draw():
    traj = simulate(sign_policy(-5.0, 8.0, 1.5), Params(R_b=5.0), 6000)
    box = widgets.flow_viewer(traj, n=20)
    assert _outputs(box)[0].figure.axes[0].get_title() == "phase 0.00 of the stroke"
    browser = widgets.run_browser(results.DATA)
    if results.available():
        assert len(_outputs(browser)[0].figure.axes) == 3
    else:
        assert isinstance(browser.children[0], w.Label)
