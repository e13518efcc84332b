"""ipywidgets explorers for JupyterLab: the analytic policy, trained runs, the flow over a stroke.

Each function returns a widget box whose figure is drawn once at creation, so a
headless papermill run still gets a static figure; sliders re-simulate live in a
running kernel.
"""

from __future__ import annotations

import functools
from pathlib import Path

import ipywidgets as w
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import display

from biflag import plotting, results
from biflag.analysis import flows, gaits, policy_maps
from biflag.params import DEFAULT_JITTER, Params, Units
from biflag.policies import sign_policy
from biflag.runfiles import load_config
from biflag.storage import genome_from_dict
from biflag.trajectory import Trajectory


def _panel(draw, controls: list[w.Widget]) -> w.VBox:
    """Controls above an output area that `draw(**values)` fills; drawn once now.

    The output widget keeps the last figure drawn as `.figure` (to save it, or test it).
    """
    out = w.Output()

    def update(**values):
        with out:
            out.clear_output()
            out.figure = draw(**values)
            display(out.figure)
            plt.close(out.figure)

    w.interactive_output(update, {c.description.split(" ")[0]: c for c in controls})
    return w.VBox([w.HBox(controls[:3]), w.HBox(controls[3:]), out])


def policy_explorer(rb: float = 5.0, l_a: float = -5.0, l_b: float = 8.0, c_a: float = 1.5) -> w.VBox:
    """Sliders for R_b, l_a, l_b, c_a and the start (S: mirror-symmetric, N: noisy) of the analytic policy.

    Shows the stroke of the flagella in the body frame, the (l12, l23) orbit over the
    policy's f12 map, and the speed and frequency in physical units.
    """
    def draw(R_b: float, l_a: float, l_b: float, c_a: float, start: str) -> plt.Figure:
        params = Params(R_b=R_b)
        policy = sign_policy(l_a, l_b, c_a)
        fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
        try:
            g = gaits.gait(policy, params, jitter=DEFAULT_JITTER if start == "N" else 0.0)
        except ValueError as exc:  # no periodic stroke for these parameters
            a.set_title(str(exc)[:60])
            return fig
        orbit = g.body_frame[g.period()]
        for k in (1, 2):
            a.plot(*orbit[:, k].T, color="tab:orange")
        a.add_patch(plt.Circle((0, 0), R_b, fill=False, ls="--"))
        a.set_aspect("equal")
        a.set_xlabel("$x - x_1$")
        a.set_ylabel("$y - y_1$")
        u = Units()
        a.set_title(f"v = {u.um_per_s(g.metrics['speed']):.1f} um/s, f = {u.hertz(g.metrics['frequency']):.1f} 1/s")
        m = policy_maps.policy_map(policy, params, n=80)
        b.pcolormesh(m.l12, m.l23, m.forces[0] / params.f_max, cmap="RdBu_r", vmin=-1, vmax=1)
        b.plot(g.arm_orbit[:, 0], g.arm_orbit[:, 2], "k")
        b.set_xlabel("$l_{12}$")
        b.set_ylabel("$l_{23}$")
        b.set_title("$f^a_{12}$ (red: extension) and the orbit")
        return fig

    controls = [
        w.FloatSlider(rb, min=3.0, max=8.0, step=0.5, description="R_b"),
        w.FloatSlider(l_a, min=-15.0, max=10.0, step=0.25, description="l_a"),
        w.FloatSlider(l_b, min=4.0, max=16.0, step=0.25, description="l_b"),
        w.FloatSlider(c_a, min=0.0, max=3.0, step=0.05, description="c_a"),
        w.ToggleButtons(options=["S", "N"], description="start"),
    ]
    return _panel(draw, controls)


#: Frames of the gait animation per stroke period.
_FRAMES = 120


@functools.lru_cache(maxsize=16)
def _run_view(data_dir: Path, rb: float, mode: str, seed: int) -> tuple[np.ndarray, np.ndarray, gaits.Gait] | None:
    """A shipped run's network drawing (RGBA), best-fitness history and gait; None if absent."""
    found = {r.spec.seed: r for r in results.runs(rb, mode, data_dir)} if (rb, mode) in results.available(
        data_dir) else {}
    if seed not in found:
        return None
    run = found[seed]
    net = plotting.fig_network(genome_from_dict(run.best_record), load_config(mode), mode)
    net.canvas.draw()
    image = np.asarray(net.canvas.buffer_rgba())
    plt.close(net)
    return image, run.history["best"], gaits.Gait.from_trajectory(run.trajectory())


def run_browser(data_dir: Path = results.DATA) -> w.VBox:
    """Pick R_b, mode and seed of a shipped run: its network, training curve and its gait, animated.

    The `frame` control (with a play button) steps through one stroke period.
    """
    present = results.available(data_dir)
    if not present:
        return w.VBox([w.Label(f"{data_dir} holds no trained runs: run `make sweep`")])

    def draw(R_b: float, mode: str, seed: int, frame: int) -> plt.Figure:
        view = _run_view(Path(data_dir), R_b, mode, seed)
        if view is None:
            fig = plt.figure(figsize=(4, 1))
            fig.text(0.1, 0.5, f"no run R_b={R_b:g} {mode} seed {seed} in {data_dir}")
            return fig
        image, best, g = view
        fig, (a, b, c) = plt.subplots(1, 3, figsize=(14, 3.8))
        a.imshow(image)
        a.axis("off")
        b.plot(best, color=plotting.MODE_COLOURS[mode])
        b.set_xlabel("generation")
        b.set_ylabel("best fitness")
        orbit = g.body_frame[g.period()]
        shape = orbit[frame * (len(orbit) - 1) // _FRAMES]
        for k in (1, 2):
            c.plot(*orbit[:, k].T, color="tab:orange", lw=0.8)
        for (x, y), r in zip(shape, Params(R_b=R_b).radii):
            c.add_patch(plt.Circle((x, y), r, fc="gold", ec="k"))
        c.set_aspect("equal")
        c.set_xlabel("$x - x_1$")
        c.set_ylabel("$y - y_1$")
        c.set_title(f"gait: v = {Units().um_per_s(g.metrics['speed']):.1f} um/s")
        return fig

    rbs = sorted({rb for rb, _ in present})
    frame = w.IntSlider(0, min=0, max=_FRAMES, description="frame")
    play = w.Play(0, min=0, max=_FRAMES, interval=60)
    w.jslink((play, "value"), (frame, "value"))
    controls = [
        w.Dropdown(options=rbs, value=rbs[0], description="R_b"),
        w.ToggleButtons(options=["S", "N"], value=present[0][1], description="mode"),
        w.BoundedIntText(0, min=0, max=99, description="seed"),
        frame,
    ]
    box = _panel(draw, controls)
    box.children[1].children += (play,)
    return box


def flow_viewer(traj: Trajectory, half_width: float = 25.0, n: int = 80) -> w.VBox:
    """A slider over the stroke phase showing the instantaneous flow and bead forces."""
    period = gaits.Gait.from_trajectory(traj)
    times = period.time[period.period()]
    grid = flows.body_grid(half_width, n)

    def draw(phase: float) -> plt.Figure:
        step = int(np.searchsorted(traj.time, times[0] + phase * (times[-1] - times[0])))
        rel = traj.positions[step] - traj.positions[step, 0]
        u = flows.flow_field(grid + traj.positions[step, 0], traj.positions[step], traj.forces[step],
                             traj.params.radii, traj.params.eta)
        fig, ax = plt.subplots(figsize=(5, 5))
        ax.streamplot(grid[0, :, 0], grid[:, 0, 1], u[..., 0], u[..., 1], color="k", density=1.0, linewidth=0.6)
        for (x, y), r in zip(rel, traj.params.radii):
            ax.add_patch(plt.Circle((x, y), r, fc="gold", ec="k", zorder=3))
        ax.quiver(*rel.T, *traj.forces[step].T, zorder=4, angles="xy", scale_units="xy", scale=1.0)
        ax.set_aspect("equal")
        ax.set_xlabel("$x - x_1$")
        ax.set_ylabel("$y - y_1$")
        ax.set_title(f"phase {phase:.2f} of the stroke")
        return fig

    return _panel(draw, [w.FloatSlider(0.0, min=0.0, max=1.0, step=0.02, description="phase")])
