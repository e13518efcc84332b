"""ipywidgets explorers for JupyterLab: the analytic policy, trained runs, the flow over a stroke, a trained stroke
under thermal noise, and the strokes trained for other rewards.

Each explorer owns one `matplotlib.figure.Figure`, kept out of pyplot's global state, and
shows it as a PNG in an `ipywidgets.Image`. JupyterLab (>= 4.4) runs widget callbacks on a
kernel subshell thread while pyplot's hooks run on the main thread, so a pyplot figure can
be drawn by both at once and come out blank or half-drawn (jupyterlab/jupyterlab#19719);
a Figure of our own, redrawn under its own lock, cannot. A move changes the figure's
artists in place (`set_data` and the like) and redraws it; the flow viewer's frames and
the rewards explorer's pictures are all drawn at creation, so a move only swaps images.
The figure is drawn once at creation, so a headless run still gets a static picture.
"""

from __future__ import annotations

import contextlib
import functools
import io
import math
import textwrap
import threading
from collections.abc import Callable, Hashable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import ipywidgets as w
import numpy as np
import PIL.Image
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from biflag.analysis import flows, gaits, noise, noise_levels, other_rewards, policy_maps, strokes, synchrony
from biflag.data import results
from biflag.figures import plotting
from biflag.model import metrics, rewards
from biflag.model.params import DEFAULT_JITTER, TRAINING_STEPS, TRANSIENT, Params, Units
from biflag.model.policies import load_config, sign_policy
from biflag.model.trajectory import Trajectory
from biflag.storage import genome_from_dict

#: Pixels per inch of the explorers' pictures: small PNGs travel and encode fast.
DPI = 80

#: An orbit whose arm lengths swing less than this (R_f) over its last period is shown as no stroke: the
#: metrics refuse a swimmer at rest (`metrics.NoStroke`), and this catches a policy chattering on its
#: switching line, a real but tiny oscillation of the stepped model.
MIN_SWING = 0.1

#: The body sizes of the policy explorer's slider (the paper's, and the halves between).
RB_STEPS = tuple(np.arange(3.0, 8.01, 0.5).round(1))

START_HELP = ("start: S = the paper's mirror-symmetric initial shape; N = that shape jittered by "
              f"{DEFAULT_JITTER:g} R_f per coordinate (as in training), which lets the flagella beat out of step.")


#: Still layers a canvas keeps (one per run shown, for the run browser): a few MB each at most.
_STILLS = 48


class _Canvas:
    """A Figure on its own Agg canvas, rendered to PNG by blitting the artists that move.

    The figure without its `moving` artists is drawn once per `layout` (anything that sets
    axes limits or ticks, such as the body size) and kept; a render restores that
    background and draws only the moving artists over it, which is what makes a move cheap.
    """

    def __init__(self, figure: Figure):
        self.figure, self.canvas = figure, FigureCanvasAgg(figure)
        self._backgrounds: dict = {}
        self._stills: dict[Hashable, object] = {}  # (layout, still_key) -> the background with its still artists

    def render(self, layout: Hashable, moving: Sequence[Artist], still: Sequence[Artist] = (),
               still_key: Hashable = None) -> bytes:
        """PNG of the figure; `still` artists change only with `still_key` and are drawn once per key (kept)."""
        for artist in (*moving, *still):
            artist.set_animated(True)
        if layout not in self._backgrounds:
            self.canvas.draw()
            self._backgrounds[layout] = self.canvas.copy_from_bbox(self.figure.bbox)
        key = (layout, still_key)
        if key not in self._stills:
            if len(self._stills) >= _STILLS:
                self._stills.pop(next(iter(self._stills)))
            self.canvas.restore_region(self._backgrounds[layout])
            self._draw(still)
            self._stills[key] = self.canvas.copy_from_bbox(self.figure.bbox)
        self.canvas.restore_region(self._stills[key])
        self._draw(moving)
        return self._png()

    def draw(self) -> bytes:
        """PNG of the whole figure drawn afresh: for a move that changes the axes' limits every time."""
        self.canvas.draw()
        return self._png()

    def _png(self) -> bytes:
        buffer = io.BytesIO()
        PIL.Image.fromarray(np.asarray(self.canvas.buffer_rgba())).save(buffer, format="png", compress_level=1)
        return buffer.getvalue()

    def has_still(self, layout: Hashable, still_key: Hashable) -> bool:
        """Whether the still layer of (layout, still_key) is kept, so that its artists need not be rebuilt."""
        return (layout, still_key) in self._stills

    def _draw(self, artists: Sequence[Artist]) -> None:
        for artist in artists:
            if artist.axes is not None:
                artist.axes.apply_aspect()
            self.figure.draw_artist(artist)


class _Panel:
    """Rows of controls, a status line and a picture; `update(panel)` returns the status and the PNG to show.

    Moves are handled one at a time (a lock), and values set by `update` itself inside
    `quiet()` do not trigger another update.
    """

    def __init__(self, rows: Sequence[Sequence[w.Widget]], update: Callable[[_Panel], tuple[str, bytes]],
                 figure: Figure | None = None, footer: Sequence[w.Widget] = ()):
        self.figure, self._update = figure, update
        self.image = w.Image(format="png")
        self.status = w.HTML()
        self._lock, self._quiet = threading.Lock(), False
        for row in rows:
            for control in row:
                if isinstance(control, w.ValueWidget) and not isinstance(control, w.Play):
                    control.observe(self._changed, names="value")
        self.box = w.VBox([*(w.HBox(list(row)) for row in rows), self.status, self.image, *footer])
        self.box.figure, self.box.status, self.box.image = figure, self.status, self.image  # to save or test
        self.redraw()

    @contextlib.contextmanager
    def quiet(self) -> Iterator[None]:
        self._quiet = True
        try:
            yield
        finally:
            self._quiet = False

    def _changed(self, _change: dict) -> None:
        if not self._quiet:
            self.redraw()

    def redraw(self) -> None:
        with self._lock:
            status, picture = self._update(self)
            self.status.value, self.image.value = status, picture


def _slider(value: float, low: float, high: float, step: float, name: str, unit: str) -> w.FloatSlider:
    """A float slider whose label names the quantity and its unit, e.g. 'l_a [R_f]'."""
    return w.FloatSlider(value, min=low, max=high, step=step, description=f"{name} [{unit}]" if unit else name,
                         style={"description_width": "initial"}, continuous_update=True)


def _stroke(policy, params: Params, jitter: float) -> tuple[gaits.Gait | None, str]:
    """The gait of a policy and '' or, when there is no stroke, None and why."""
    try:
        g = gaits.gait(policy, params, jitter=jitter)
    except ValueError as exc:
        return None, str(exc)
    swing = float(np.ptp(g.arm_orbit, axis=0).max())
    if swing < MIN_SWING:
        return None, (f"the swimmer settles into a fixed shape (arm lengths swing by {swing:.1g} R_f over a period, "
                      f"less than {MIN_SWING:g} R_f): it does not swim")
    return g, ""


def _metrics_html(m: Mapping[str, float]) -> str:
    """A gait's stroke metrics, in physical units where the paper gives them."""
    u = Units()
    return (f"v = <b>{u.um_per_s(m['speed']):.1f} µm/s</b> ({m['speed']:.5f} R_f/τ), "
            f"f = <b>{u.hertz(m['frequency']):.1f} 1/s</b>, P/P0 = {m['power_ratio']:.2f}, "
            f"efficiency {100 * m['efficiency']:.3f} %")


def analytic_optima(rbs: Sequence[float] = RB_STEPS, evaluations: int = 160) -> dict[float, tuple[float, float, float]]:
    """(l_a, l_b, c_a) of the analytic policy optimised for speed (CMA-ES, from the paper's values) per R_b.

    The paper's l_a = -5, l_b = 8, c_a = 1.5 stroke only for R_b ~ 3.5-5; the optimum of each
    body size is a stroke to start exploring from.
    """
    optima = {float(rb): strokes.speed_optimum(float(rb), evaluations=evaluations) for rb in rbs}
    return {rb: (o["l_a"], o["l_b"], o["c_a"]) for rb, o in optima.items()}


def _body_frame_limits(ax, params: Params) -> None:
    """Fixed limits for body-frame pictures of a body size: the body and the flagella's reach."""
    reach = params.l_bf_max + 2
    ax.set_xlim(-params.R_b - 1, reach)
    ax.set_ylim(-0.6 * (reach + params.R_b + 1), 0.6 * (reach + params.R_b + 1))


def policy_explorer(rb: float = 5.0, starts: Mapping[float, tuple[float, float, float]] | None = None) -> w.VBox:
    """Sliders for R_b, l_a, l_b, c_a and the start shape of the analytic policy.

    Moving R_b sets l_a, l_b, c_a to that body size's `starts` (default: `analytic_optima`;
    given ones, e.g. the fits of notebook 6, take precedence). Shows the flagella's paths in
    the body frame, the (l12, l23) orbit over the policy's f12 map with the f23 switch
    l12 = l_b, and the stroke's speed and frequency in physical units, or why there is no stroke.
    """
    starts = {**analytic_optima([r for r in RB_STEPS if r not in (starts or {})]), **(starts or {})}
    # on the sliders' steps: a value between steps would be snapped by the browser and sent back as a second move
    starts = {r: (round(4 * a) / 4, round(4 * b) / 4, round(20 * c) / 20) for r, (a, b, c) in starts.items()}
    rb = min(RB_STEPS, key=lambda r: abs(r - rb))
    l_a, l_b, c_a = starts[rb]
    controls = {
        "R_b": w.SelectionSlider(options=[(f"{r:g}", r) for r in RB_STEPS], value=rb, description="R_b [R_f]",
                                 style={"description_width": "initial"}),
        "l_a": _slider(l_a, -15.0, 10.0, 0.25, "l_a", "R_f"),
        "l_b": _slider(l_b, 4.0, 16.0, 0.25, "l_b", "R_f"),
        "c_a": _slider(c_a, 0.0, 3.0, 0.05, "c_a", ""),
        "start": w.ToggleButtons(options=["S", "N"], description="start",
                                 tooltips=["mirror-symmetric initial shape", "jittered initial shape"]),
    }
    fig = Figure(figsize=(10, 4.2), facecolor="white", dpi=DPI)
    fig.subplots_adjust(left=0.07, right=0.9, bottom=0.13, top=0.86, wspace=0.3)
    canvas = _Canvas(fig)
    paths, ax_map = fig.subplots(1, 2)
    lines = [paths.plot([], [], color="tab:orange")[0] for _ in (1, 2)]
    body = paths.add_patch(Circle((0, 0), rb, fill=False, ls="--"))
    notice = paths.text(0.5, 0.5, "", transform=paths.transAxes, ha="center", va="center", fontsize=10,
                        bbox={"fc": "white", "ec": "tab:red"})
    title = fig.text(0.5, 0.95, "", ha="center", fontsize=11)
    paths.set_aspect("equal")
    paths.set_xlabel("$x - x_1$ [$R_f$]")
    paths.set_ylabel("$y - y_1$ [$R_f$]")
    paths.set_title("flagella paths over a period, body frame", fontsize=10)
    mesh = ax_map.imshow(np.zeros((2, 2)), origin="lower", cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    fig.colorbar(mesh, ax=ax_map, label="$f^a_{12} / f_{max}$ (red: extension)")
    orbit = ax_map.plot([], [], "k")[0]
    switch = ax_map.axvline(l_b, color="k", ls=":", lw=1)
    ax_map.set_xlabel("$l_{12} = l_{13}$ [$R_f$]")
    ax_map.set_ylabel("$l_{23}$ [$R_f$]")
    ax_map.set_title("$f^a_{12}$ map, the orbit, and $l_{12} = l_b$ (dotted)", fontsize=10)
    last_rb = [rb]

    def set_layout(params: Params) -> None:
        (bf_min, bf_max), _, (ff_min, ff_max) = params.arm_limits
        ax_map.set_xlim(bf_min - policy_maps.MARGIN, bf_max + policy_maps.MARGIN)  # as policy_map's default grid
        ax_map.set_ylim(ff_min - policy_maps.MARGIN, ff_max + policy_maps.MARGIN)
        _body_frame_limits(paths, params)

    moving = [mesh, orbit, switch, *lines, body, notice, title]
    for r in RB_STEPS:  # draw every body size's background now, so that no move waits for one
        set_layout(Params(R_b=r))
        canvas.render(r, moving)

    def update(panel: _Panel) -> tuple[str, bytes]:
        if last_rb[0] != controls["R_b"].value:  # a new body size: start from its own parameters
            last_rb[0] = controls["R_b"].value
            with panel.quiet():
                for name, value in zip(("l_a", "l_b", "c_a"), starts[controls["R_b"].value]):
                    controls[name].value = value
        values = {name: c.value for name, c in controls.items()}
        params = Params(R_b=values["R_b"])
        policy = sign_policy(values["l_a"], values["l_b"], values["c_a"])
        g, why = _stroke(policy, params, DEFAULT_JITTER if values["start"] == "N" else 0.0)
        m = policy_maps.policy_map(policy, params, n=80)
        mesh.set_data(m.forces[0] / params.f_max)
        mesh.set_extent((m.l12[0], m.l12[-1], m.l23[0], m.l23[-1]))
        set_layout(params)
        switch.set_xdata([values["l_b"]] * 2)
        body.set_radius(params.R_b)
        # plain text: mathtext costs a parse on every move
        title.set_text(f"R_b = {params.R_b:g},  l_a = {values['l_a']:g},  l_b = {values['l_b']:g},  "
                       f"c_a = {values['c_a']:g},  start {values['start']}")
        shape = g.body_frame[g.period()] if g else np.full((0, 3, 2), np.nan)
        for k, line in zip((1, 2), lines):
            line.set_data(*shape[:, k].T)
        orbit.set_data(*(g.arm_orbit[:, [0, 2]].T if g else ([], [])))
        notice.set_text("" if g else "no stroke:\n" + textwrap.fill(why, 45))
        notice.set_visible(g is None)
        status = _metrics_html(g.metrics) if g else f"<b>no stroke</b> for these parameters: {why}"
        return status, canvas.render(params.R_b, moving)

    return _Panel([list(controls.values())[:3], list(controls.values())[3:]], update, fig,
                  footer=[w.HTML(f"<small>{START_HELP} Moving R_b starts from that body size's optimised "
                                 "analytic policy.</small>")]).box


#: Frames of the run browser's gait animation per stroke period.
_FRAMES = 120


@functools.lru_cache(maxsize=None)
def _shipped(data_dir: Path, rb: float, mode: str) -> dict[int, results.Run]:
    """The shipped runs of (R_b, mode) by seed (loaded and checked once: data/ does not change under a notebook)."""
    return {r.spec.seed: r for r in results.runs(rb, mode, data_dir)} if (rb, mode) in results.available(
        data_dir) else {}


class _RunView(NamedTuple):
    """What the run browser shows of a run, read and simulated once."""

    run: results.Run
    orbit: np.ndarray  # the last stroke period in the body frame, (m, 3, 2)
    metrics: dict[str, float]  # the gait's stroke metrics
    record: dict
    best: np.ndarray  # best fitness per generation


@functools.lru_cache(maxsize=None)
def _run_view(data_dir: Path, rb: float, mode: str, seed: int) -> _RunView | None:
    """A shipped run, its last stroke, best genome and training curve (a few kB); None if data/ holds no such run."""
    run = _shipped(data_dir, rb, mode).get(seed)
    if run is None:
        return None
    g = gaits.Gait.from_trajectory(run.trajectory())
    return _RunView(run, g.body_frame[g.period()], g.metrics, run.best_record, run.history["best"])


_config = functools.lru_cache(maxsize=2)(load_config)


def _seeds(data_dir: Path, rb: float, mode: str) -> list[int]:
    """The seeds shipped for (R_b, mode)."""
    return sorted(_shipped(data_dir, rb, mode))


def run_browser(data_dir: Path = results.DATA, rb: float = 5.0, mode: str = "S") -> w.VBox:
    """Pick R_b, scheme and seed of a shipped run: its network, training curve and gait, animated.

    Starts at the best run of (rb, mode) if shipped. The `frame` control (with a play
    button) steps through one stroke period; the seed box spans the shipped seeds.
    """
    data_dir = Path(data_dir)
    present = results.available(data_dir)
    if not present:
        return w.VBox([w.Label(f"{data_dir} holds no trained runs: run `make sweep`")])
    rb, mode = (rb, mode) if (rb, mode) in present else present[0]
    seeds = _seeds(data_dir, rb, mode)
    for r, m in present:  # every (R_b, mode)'s runs loaded and checked now (kept), the starting R_b's simulated
        seeds_here = _seeds(data_dir, r, m)
        if r == rb:
            for seed in seeds_here:
                _run_view(data_dir, rb, m, seed)

    def best_seed(m: str) -> int:
        """The seed of `results.best_run(rb, m)`, from the views just made (its files are not read again)."""
        return max(_seeds(data_dir, rb, m), key=lambda s: _run_view(data_dir, rb, m, s).record["fitness"])
    index = results.index(data_dir)
    best_fitness = max(float(r["best_fitness"]) for r in index)
    label = {"style": {"description_width": "initial"}}
    controls = {
        "R_b": w.Dropdown(options=[(f"{r:g}", r) for r in sorted({r for r, _ in present})], value=rb,
                          description="R_b [R_f]", **label),
        "mode": w.ToggleButtons(options=["S", "N"], value=mode, description="mode",
                                tooltips=["symmetric: one force for both body-flagellum arms",
                                          "non-symmetric: each arm its own force"]),
        "seed": w.BoundedIntText(best_seed(mode), min=min(seeds), max=max(seeds),
                                 description="seed", **label),
        "frame": w.IntSlider(0, min=0, max=_FRAMES, description=f"frame [T/{_FRAMES}]", **label),
    }
    play = w.Play(0, min=0, max=_FRAMES, interval=100, repeat=True, description="play")
    w.jslink((play, "value"), (controls["frame"], "value"))
    fig = Figure(figsize=(14, 4.2), facecolor="white", dpi=DPI)
    fig.subplots_adjust(left=0.01, right=0.98, bottom=0.14, top=0.82, wspace=0.25)
    canvas = _Canvas(fig)
    net, curve_ax, gait_ax = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.5, 1, 1]})
    net.axis("off")
    curve = curve_ax.plot([], [])[0]
    curve_ax.set_xlabel("generation")
    curve_ax.set_ylabel("best fitness [$R_f/\\tau$]")
    curve_ax.set_title("training", fontsize=10)
    curve_ax.set_ylim(0, 1.05 * best_fitness)  # every shipped run fits: no rescaling per run
    paths = [gait_ax.plot([], [], color="tab:orange", lw=0.8)[0] for _ in (1, 2)]
    beads = [gait_ax.add_patch(Circle((0, 0), 1, fc="gold", ec="k")) for _ in range(3)]
    gait_ax.set_aspect("equal")
    gait_ax.set_xlabel("$x - x_1$ [$R_f$]")
    gait_ax.set_ylabel("$y - y_1$ [$R_f$]")
    title, gait_title = fig.text(0.5, 0.93, "", ha="center", fontsize=12), gait_ax.set_title("", fontsize=10)
    curve_ax.set_xlim(0, int(index[0]["generations"]))
    moving = [title, gait_title, curve, *paths, *beads]  # beads last: they alone move with the frame
    for r in controls["R_b"].options:  # draw every body size's background now, so that no move waits for one
        _body_frame_limits(gait_ax, Params(R_b=r[1]))
        canvas.render(r[1], moving)
    shown: dict = {}

    def update(panel: _Panel) -> tuple[str, bytes]:
        rb, mode = controls["R_b"].value, controls["mode"].value
        available = _seeds(data_dir, rb, mode)
        if available:
            with panel.quiet():
                controls["seed"].min, controls["seed"].max = min(available), max(available)
        seed, frame = controls["seed"].value, controls["frame"].value
        view = _run_view(data_dir, rb, mode, seed)
        if view is None:
            shown.clear()
            for artist in (*net.patches, *net.texts):
                artist.remove()
            net.set_title("")
            for artist in (curve, *paths, *beads):
                artist.set_visible(False)
            title.set_text(f"no shipped run R_b = {rb:g}, {mode}, seed {seed} in {data_dir}")
            return f"<b>no run</b> R_b = {rb:g}, {mode}, seed {seed}", canvas.render(rb, [], moving, (mode, seed))
        run, orbit, metrics, record, best = view
        for artist in (curve, *paths, *beads):
            artist.set_visible(True)
        if shown.get("run") != run.folder:
            shown["run"] = run.folder
            if not canvas.has_still(rb, run.folder):  # else the kept layer already shows this network
                for artist in (*net.patches, *net.texts):
                    artist.remove()
                plotting.draw_network(net, genome_from_dict(record), _config(mode), mode)
            curve.set_data(np.arange(len(best)), best)
            curve.set_color(plotting.MODE_COLOURS[mode])
            for k, line in zip((1, 2), paths):
                line.set_data(*orbit[:, k].T)
            for bead, r in zip(beads, run.spec.params.radii):
                bead.set_radius(r)
            _body_frame_limits(gait_ax, run.spec.params)
            gait_title.set_text(f"gait: v = {Units().um_per_s(metrics['speed']):.1f} µm/s")
            title.set_text(f"run {run.folder.name}: best fitness {record['fitness']:.5f} "
                           f"(generation {record['generation']})")
        for bead, xy in zip(beads, orbit[frame * (len(orbit) - 1) // _FRAMES]):
            bead.set_center(xy)
        return (f"showing <b>{run.folder.name}</b> (seeds {min(available)}-{max(available)} shipped); "
                + _metrics_html(metrics), canvas.render(rb, beads, [*net.patches, *net.texts, net.title, *moving[:-3]],
                                                  run.folder))

    panel = _Panel([[controls["R_b"], controls["mode"], controls["seed"]], [controls["frame"], play]], update, fig)

    def show_best(m: str) -> None:
        with panel.quiet():
            controls["mode"].value, controls["seed"].value = m, best_seed(m)
        panel.redraw()

    other = "N" if mode == "S" else "S"
    if (rb, other) in present:  # draw the other scheme once now: its labels' mathtext is parsed on a first draw
        show_best(other)
        show_best(mode)
    return panel.box


#: Frames of the flow viewer per stroke period, all drawn when the viewer is made.
FLOW_FRAMES = 40

#: Flow arrows longer than this many times the key arrow are shortened to it (the flow
#: near a flagellum bead is a hundred times the far flow and would hide everything else).
ARROW_CAP = 2.5


def flow_viewer(traj: Trajectory, half_width: float = 25.0, n: int = 24, frames: int = FLOW_FRAMES) -> w.VBox:
    """Play through one stroke: the instantaneous flow (arrows on an n x n grid, speed in colour) and bead forces.

    Every frame is drawn at creation, so moving or playing only swaps pictures. Keep n
    even: the grid then misses the body's centre, where the flow is singular.
    """
    period = gaits.Gait.from_trajectory(traj)
    times = period.time[period.period()]
    phases = np.arange(frames) / frames
    steps = np.searchsorted(traj.time, times[0] + phases * (times[-1] - times[0]))
    grid = flows.body_grid(half_width, n)
    fine = flows.body_grid(half_width, 4 * n)
    u = Units()

    def flow(step: int, points: np.ndarray) -> np.ndarray:
        return u.um_per_s(flows.flow_field(points + traj.positions[step, 0], traj.positions[step],
                                           traj.forces[step], traj.params.radii, traj.params.eta))

    speeds = [np.linalg.norm(flow(s, fine), axis=-1) for s in steps]
    low, high = np.percentile(speeds, [2, 99.5])
    typical = float(f"{np.median(speeds):.1g}")  # the key arrow's speed, one significant digit
    fig = Figure(figsize=(6.4, 5.4), facecolor="white", dpi=DPI)
    fig.subplots_adjust(left=0.12, right=0.86, bottom=0.1, top=0.88)
    canvas = _Canvas(fig)
    ax = fig.subplots()
    background = ax.imshow(speeds[0], origin="lower", extent=(-half_width, half_width, -half_width, half_width),
                           cmap="viridis", norm=LogNorm(max(low, 1e-3 * high), high))
    fig.colorbar(background, ax=ax, label="flow speed $|u|$ [µm/s]")
    zeros = np.zeros(grid.shape[:2])
    arrows = ax.quiver(grid[..., 0], grid[..., 1], zeros, zeros, color="white", angles="xy", scale_units="xy",
                       scale=typical / 1.5)
    ax.quiverkey(arrows, 0.6, 1.04, typical, f"{typical:g} µm/s (flow)", labelpos="E",
                 coordinates="axes", color="k", fontproperties={"size": 8})
    beads = [ax.add_patch(Circle((0, 0), r, fc="gold", ec="k", zorder=3)) for r in traj.params.radii]
    forces = ax.quiver(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), color="tab:red", zorder=4,
                       angles="xy", scale_units="xy", scale=1.0)
    ax.quiverkey(forces, 0.05, 1.04, traj.params.f_max, "$f_{max}$ (bead force)", labelpos="E",
                 coordinates="axes", fontproperties={"size": 8})
    ax.set_xlim(-half_width, half_width)
    ax.set_ylim(-half_width, half_width)
    ax.set_xlabel(f"$x - x_1$ [$R_f$] (arrows capped at {ARROW_CAP * typical:g} µm/s)")
    ax.set_ylabel("$y - y_1$ [$R_f$]")
    title = fig.text(0.49, 0.95, "", ha="center", fontsize=10)
    pictures = []
    for phase, step, speed in zip(phases, steps, speeds):
        rel = traj.positions[step] - traj.positions[step, 0]
        v = flow(step, grid)
        v *= np.minimum(1, ARROW_CAP * typical / np.maximum(np.linalg.norm(v, axis=-1), 1e-300))[..., None]
        background.set_data(speed)
        arrows.set_UVC(v[..., 0], v[..., 1])
        for bead, xy in zip(beads, rel):
            bead.set_center(xy)
        forces.set_offsets(rel)
        forces.set_UVC(*traj.forces[step].T)
        title.set_text(f"phase $t/T = {phase:.3f}$ of the stroke")
        pictures.append(canvas.render(None, [background, arrows, *beads, forces, title]))
    frame = w.IntSlider(0, min=0, max=frames - 1, description=f"frame [T/{frames}]",
                        style={"description_width": "initial"})
    play = w.Play(0, min=0, max=frames - 1, interval=70, repeat=True, description="play")
    w.jslink((play, "value"), (frame, "value"))

    def update(_panel: _Panel) -> tuple[str, bytes]:
        return f"phase t/T = {phases[frame.value]:.3f} of the stroke", pictures[frame.value]

    return _Panel([[frame, play]], update, fig).box


#: Steps of the noise explorer's record: about 40 strokes at R_b = 5 (the study's records are five times longer),
#: simulated and analysed within a move.
NOISE_STEPS = 20_000


class _NoisyRecord(NamedTuple):
    """One record of the noise explorer, simulated and analysed once."""

    traj: Trajectory
    sync: synchrony.Synchrony
    period: int  # the noise-free stroke's period, in steps
    slips: np.ndarray  # the step by which each slip is counted (a stroke's end)
    flips: np.ndarray  # the same for each mirror flip
    D: float  # the record's diffusion coefficient of the phase difference (NaN if too short)
    fitness: float  # over the training window


def _counted_by(count: Callable[[int], int], length: int, period: int, total: int) -> np.ndarray:
    """For a count of events over the first k samples (`total` over all), the stroke ends (multiples of `period`,
    and `length`) by which each event has been counted, an end repeated for each event it adds: where `synchrony`
    counts a slip or a flip, to the stroke, with its own counts (which need a new level to hold a stroke before
    they count it)."""
    if not total:
        return np.zeros(0, dtype=int)
    ends = np.unique(np.append(np.arange(period, length, period), length))
    counts = np.array([count(int(k)) for k in ends])
    return np.repeat(ends, np.diff(counts, prepend=0).clip(min=0))


@functools.lru_cache(maxsize=64)
def _noisy_record(data_dir: Path, rb: float, mode: str, level: int, r: int, steps: int = NOISE_STEPS
                  ) -> _NoisyRecord:
    """Realization r of the noise study's level `level` (an index of `noise.KT_LEVELS`; -1: noise-free): the best
    noise-free run of (R_b, mode) from its training start under that level's kicks, as `noise_levels.record` swims
    it, over `steps` steps."""
    kT = noise.KT_LEVELS[level] if level >= 0 else 0.0
    traj, period = noise_levels.swim(rb, mode, kT, level, r, steps, data_dir)
    s = synchrony.synchrony(traj, period, TRANSIENT)
    offset = TRANSIENT + period  # the phases start a stroke after the transient (`synchrony.protophase`)
    slips = _counted_by(lambda k: synchrony.slips(s.difference[:k], period)[0], len(s.difference), period, s.slips)
    flips = _counted_by(lambda k: synchrony.mirror_flips(traj.positions[TRANSIENT:TRANSIENT + k], period),
                        traj.steps + 1 - TRANSIENT, period, s.flips)
    try:
        D = synchrony.record_diffusion(s.difference, traj.params.dt, period)
    except ValueError:
        D = math.nan
    return _NoisyRecord(traj, s, period, slips + offset - 1, flips + TRANSIENT - 1, D,  # a prefix of k: its last sample
                        metrics.fitness(traj, TRAINING_STEPS))


def noise_explorer(data_dir: Path = results.DATA, rb: float = 5.0, mode: str = "S",
                   realizations: int = noise_levels.REALIZATIONS) -> w.VBox:
    """Pick a noise level kT (the study's, log-spaced from room temperature), R_b, scheme and realization: the best
    noise-free run of (R_b, mode) swims NOISE_STEPS steps under those kicks (`_noisy_record`).

    Shows the body's path, l12 and l13 against time, and the arms' phase difference (`synchrony`) in turns, with the
    stroke ends by which each slip (red) and mirror flip (purple, dashed) is counted; the status line gives the
    locking, the slip and flip rates, D and the fitness beside the noise-free record's.
    """
    data_dir = Path(data_dir)
    present = results.available(data_dir)
    if not present:
        return w.VBox([w.Label(f"{data_dir} holds no trained runs: run `make sweep`")])
    rb, mode = (rb, mode) if (rb, mode) in present else present[0]
    quiet = {key: _noisy_record(data_dir, *key, -1, 0) for key in present}  # every swimmer made now, and its reach
    label = {"style": {"description_width": "initial"}}
    controls = {
        "kT": w.SelectionSlider(options=[(f"{kT:.3g}", k) for k, kT in enumerate(noise.KT_LEVELS)], value=0,
                                description="kT [f_max R_f]", **label),
        "R_b": w.Dropdown(options=[(f"{r:g}", r) for r in sorted({r for r, _ in present})], value=rb,
                          description="R_b [R_f]", **label),
        "mode": w.ToggleButtons(options=["S", "N"], value=mode, description="mode",
                                tooltips=["symmetric: one force for both body-flagellum arms",
                                          "non-symmetric: each arm its own force"]),
        "realization": w.BoundedIntText(0, min=0, max=realizations - 1, description="realization", **label),
    }
    fig = Figure(figsize=(13, 5), facecolor="white", dpi=DPI)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.1, top=0.88, wspace=0.25, hspace=0.35)
    canvas = _Canvas(fig)
    grid = fig.add_gridspec(2, 2, width_ratios=[1, 2])
    path_ax, arms_ax, phase_ax = fig.add_subplot(grid[:, 0]), fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])
    quiet_path = path_ax.plot([], [], color="0.7", lw=1.5, label="noise-free")[0]
    path = path_ax.plot([], [], color="k", lw=0.8, label="this record")[0]
    path_ax.legend(loc="upper left", fontsize=8)
    path_ax.plot(0, 0, "o", color="tab:green", ms=4)
    path_ax.set_aspect("equal")
    path_ax.set_xlabel("$x_1 - x_1(0)$ [$R_f$]")
    path_ax.set_ylabel("$y_1 - y_1(0)$ [$R_f$]")
    path_ax.set_title("the body's path", fontsize=10)
    arms = [arms_ax.plot([], [], lw=0.6, color=c, label=f"$l_{{1{k}}}$")[0] for k, c in ((2, "tab:blue"),
                                                                                          (3, "tab:orange"))]
    arms_ax.set_ylabel("arm length [$R_f$]")
    arms_ax.legend(loc="upper right", fontsize=8, ncol=2)
    difference = phase_ax.plot([], [], color="k", lw=0.8)[0]
    marks = {name: phase_ax.vlines([], 0, 1, transform=phase_ax.get_xaxis_transform(), colors=c, linestyles=ls,
                                   lw=1.2, label=name)
             for name, c, ls in (("slip", "tab:red", "solid"), ("mirror flip", "tab:purple", "dashed"))}
    phase_ax.set_xlabel("time [$\\tau$]")
    phase_ax.set_ylabel("$(\\phi_2 - \\phi_3) / 2\\pi$ [turns]")
    phase_ax.legend(loc="upper left", fontsize=8, ncol=2)
    phase_ax.set_title("the arms' phase difference; a mark: the stroke's end by which a slip or flip is counted",
                       fontsize=9)
    title = fig.text(0.5, 0.95, "", ha="center", fontsize=11)
    u = Units()

    def update(_panel: _Panel) -> tuple[str, bytes]:
        rb, mode = controls["R_b"].value, controls["mode"].value
        level, r = controls["kT"].value, controls["realization"].value
        if (rb, mode) not in present:
            title.set_text(f"no shipped run R_b = {rb:g}, {mode} in {data_dir}")
            for line in (quiet_path, path, *arms, difference):
                line.set_data([], [])
            return f"<b>no run</b> R_b = {rb:g}, {mode}", canvas.draw()
        rec, still = _noisy_record(data_dir, rb, mode, level, r), quiet[(rb, mode)]
        traj, s, kT = rec.traj, rec.sync, noise.KT_LEVELS[level]
        body = traj.positions[:, 0] - traj.positions[0, 0]
        path.set_data(*body.T)
        quiet_path.set_data(*(still.traj.positions[:, 0] - still.traj.positions[0, 0]).T)
        reach = 1.1 * np.abs(still.traj.positions[:, 0] - still.traj.positions[0, 0]).max() + traj.params.R_b
        path_ax.set_xlim(-reach, reach)
        path_ax.set_ylim(-reach, reach)
        for k, line in enumerate(arms):
            line.set_data(traj.time, traj.arm_lengths[:, k])
        arms_ax.set_xlim(0, traj.time[-1])
        arms_ax.set_ylim(traj.arm_lengths[:, :2].min() - 0.5, traj.arm_lengths[:, :2].max() + 0.5)
        phase_time = traj.time[TRANSIENT + rec.period:][:len(s.difference)]
        turns = s.difference / (2 * np.pi)
        difference.set_data(phase_time, turns)
        phase_ax.set_xlim(0, traj.time[-1])
        phase_ax.set_ylim(min(np.floor(turns.min()), -1) - 0.5, max(np.ceil(turns.max()), 1) + 0.5)
        for name, steps in (("slip", rec.slips), ("mirror flip", rec.flips)):
            marks[name].set_segments([[(t, 0), (t, 1)] for t in traj.time[steps]])
        title.set_text(f"R_b = {rb:g}, {mode}: kT = {kT:.3g} f_max R_f ({u.kelvin(kT):.3g} K), realization {r}")
        status = (f"{s.strokes:.1f} strokes; locking <b>{s.locking:.3f}</b>; slips {s.slips} (net {s.net_slips:+d}), "
                  f"<b>{s.slips_per_stroke:.3g}</b> per stroke; mirror flips {s.flips}, "
                  f"<b>{s.flips_per_stroke:.3g}</b> per stroke; D = {rec.D:.3g} rad²/τ; fitness "
                  f"{rec.fitness:.5f} R_f/τ (noise-free {still.fitness:.5f})")
        return status, canvas.draw()

    return _Panel([[controls["kT"], controls["realization"]], [controls["R_b"], controls["mode"]]], update,
                  fig).box


class _RewardStroke(NamedTuple):
    """What the rewards explorer shows of a run's stroke, simulated once: its last period."""

    label: str
    orbit: np.ndarray  # (l12, l13, l23) over the period
    phase: np.ndarray  # t / T of each step in it
    power: np.ndarray  # P(t) / P0 at those steps
    dipole: np.ndarray  # p(t)
    metrics: dict[str, float]


def _reward_stroke(run: results.Run, label: str) -> _RewardStroke | None:
    """The last stroke period of a run's best genome (None if it has no stroke): its arm orbit, and its power and
    force dipole at every step of it (`rewards.step_power`, `metrics.force_dipole`)."""
    traj = run.trajectory()
    try:
        g = gaits.Gait.from_trajectory(traj)
    except metrics.NoStroke:
        return None
    t0, t1 = g.time[g.period()][[0, -1]]
    steps = np.flatnonzero((traj.time[:-1] >= t0) & (traj.time[:-1] <= t1))
    power = rewards.step_power(rewards.by_coordinate(traj.forces), rewards.by_coordinate(traj.velocities))
    return _RewardStroke(label, g.arm_orbit, (traj.time[steps] - t0) / (t1 - t0), power[steps] / traj.params.P0,
                         metrics.force_dipole(traj)[steps], g.metrics)


def _variant(mode: str, args: Mapping[str, float]) -> str:
    """A group of runs of one reward at one R_b, named by its mode and its dipole bound (if it has one)."""
    return f"{mode}, X = {args['dipole_max']:g}" if "dipole_max" in args else mode


#: The rewards the rewards explorer shows, by the name of its control's button.
REWARDS = {"efficiency": other_rewards.EFFICIENCY_REWARD, "dipole": other_rewards.DIPOLE_REWARD}


def rewards_explorer(data_dir: Path = results.DATA, rb: float = 5.0) -> w.VBox:
    """Pick a reward (stroke efficiency, or speed under a bound X on the strokes' dipole), R_b and the group of runs
    (mode, bound) trained for it in data/rewards: the best run's stroke beside the speed-trained best's of the same
    R_b and mode. Shows the arm orbit (l12, l23) over a period, the power P / P0 and the force dipole p over it
    (t / T), and both strokes' metrics. Every stroke is simulated and every picture drawn when the explorer is made.
    """
    data_dir = Path(data_dir)
    rewards_data = data_dir / "rewards"
    groups = {name: {(rb_, _variant(mode, args)): (rb_, mode, args)  # S first, the loosest bound first
                     for rb_, mode, args in sorted(other_rewards.trained(rewards_data, reward),
                                                   key=lambda g: (g[1] != "S", -g[2].get("dipole_max", 0)))}
              for name, reward in REWARDS.items()}
    groups = {name: found for name, found in groups.items() if found}
    if not groups:
        return w.VBox([w.Label(f"{rewards_data} holds no runs trained for {' or '.join(REWARDS.values())}: "
                               "run `make sweep-rewards`")])
    speed = {key: _reward_stroke(results.best_run(*key, data=data_dir), "trained for speed")
             for key in {(r, m) for found in groups.values() for r, m, _ in found.values()}
             if key in results.available(data_dir)}
    strokes = {(name, key): _reward_stroke(results.best_run(r, m, rewards_data, reward=REWARDS[name],
                                                            reward_args=args), f"trained for {REWARDS[name]}")
               for name, found in groups.items() for key, (r, m, args) in found.items()}
    reward = next(iter(groups))
    rbs = sorted({r for r, _ in groups[reward]})
    rb = min(rbs, key=lambda r: abs(r - rb))
    label = {"style": {"description_width": "initial"}}
    controls = {
        "reward": w.ToggleButtons(options=list(groups), value=reward, description="reward",
                                  tooltips=[REWARDS[name] for name in groups]),
        "R_b": w.Dropdown(options=[(f"{r:g}", r) for r in rbs], value=rb, description="R_b [R_f]", **label),
        "variant": w.Dropdown(options=[v for r, v in groups[reward] if r == rb], description="variant (mode, bound)",
                              **label),
    }
    fig = Figure(figsize=(13, 4.2), facecolor="white", dpi=DPI)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.14, top=0.8, wspace=0.3)
    canvas = _Canvas(fig)
    orbit_ax, power_ax, dipole_ax = fig.subplots(1, 3)
    colours = ("tab:green", "0.4")
    lines = {ax: [ax.plot([], [], color=c, lw=1.5)[0] for c in colours] for ax in (orbit_ax, power_ax, dipole_ax)}
    means = [dipole_ax.axhline(0, color=c, ls="--", lw=0.8) for c in colours]
    bound = dipole_ax.axhline(0, color="tab:red", ls=":", lw=1)
    dipole_ax.axhline(0, color="k", lw=0.5)
    for ax, x, y, name in ((orbit_ax, "$l_{12}$ [$R_f$]", "$l_{23}$ [$R_f$]", "the stroke: arm orbit over a period"),
                           (power_ax, "$t / T$", "$P / P_0$", "power"),
                           (dipole_ax, "$t / T$", "$p$ [$f_{max} R_f$]", "force dipole (> 0: pusher)")):
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title(name, fontsize=10)
    title = fig.text(0.5, 0.93, "", ha="center", fontsize=11)
    u = Units()

    def describe(stroke: _RewardStroke | None, name: str) -> str:
        if stroke is None:
            return f"{name}: <b>no stroke</b>"
        m = stroke.metrics
        return (f"{name}: v = <b>{u.um_per_s(m['speed']):.1f} µm/s</b>, efficiency <b>{100 * m['efficiency']:.3f} %"
                f"</b>, P/P0 = {m['power_ratio']:.2f}, mean dipole {m['dipole_mean']:+.2f}")

    def draw(reward: str, key: tuple[float, str]) -> tuple[str, bytes]:
        r, mode, args = groups[reward][key]
        shown = (strokes[(reward, key)], speed.get((r, mode)))
        for k, stroke in enumerate(shown):
            for ax, (x, y) in zip(lines, (stroke and (stroke.orbit[:, 0], stroke.orbit[:, 2]),
                                          stroke and (stroke.phase, stroke.power),
                                          stroke and (stroke.phase, stroke.dipole))):
                lines[ax][k].set_data(*(x, y) if stroke else ([], []))
                lines[ax][k].set_label(stroke.label if stroke else "")
            means[k].set_ydata([stroke.metrics["dipole_mean"]] * 2 if stroke else [np.nan] * 2)
            means[k].set_label(f"mean {stroke.metrics['dipole_mean']:+.2f}" if stroke else "")
        bound.set_ydata([args.get("dipole_max", np.nan)] * 2)
        bound.set_label(f"bound X = {args['dipole_max']:g}" if "dipole_max" in args else "")
        for ax in lines:
            ax.relim()
            ax.autoscale_view()
        orbit_ax.legend(handles=[line for line in lines[orbit_ax] if line.get_label()], fontsize=8)
        dipole_ax.legend(handles=[line for line in (*means, bound) if line.get_label()], fontsize=8)
        title.set_text(f"R_b = {r:g}, {_variant(mode, args)}: the best run trained for {REWARDS[reward]}, "
                       "beside the best trained for speed")
        return (describe(shown[0], f"trained for {REWARDS[reward]}") + "<br>" + describe(shown[1], "trained for speed"),
                canvas.draw())

    pictures = {(name, key): draw(name, key) for name, found in groups.items() for key in found}

    def update(panel: _Panel) -> tuple[str, bytes]:
        reward = controls["reward"].value
        rbs = sorted({r for r, _ in groups[reward]})
        with panel.quiet():
            shown = controls["R_b"].value
            if [r for _, r in controls["R_b"].options] != rbs:  # new options reset the value: set it back
                controls["R_b"].options = [(f"{r:g}", r) for r in rbs]
                controls["R_b"].value = min(rbs, key=lambda r: abs(r - shown))
            variants = [v for r, v in groups[reward] if r == controls["R_b"].value]
            if list(controls["variant"].options) != variants:
                controls["variant"].options = variants
        return pictures[(reward, (controls["R_b"].value, controls["variant"].value))]

    return _Panel([list(controls.values())], update, fig).box
