"""Figures of the paper, drawn with matplotlib from library results (no physics here).

Every function returns a Figure; `save` writes it as PNG and PDF named after the
paper's figure. Colours: S swimmers orange, N swimmers blue, circular stroke black.
The PNG does not depend on the data's last bits, which another CPU may compute
differently: autoscaled limits are fixed at rounded values (`fix_limits`), and what
magnifies the last bits (streamplot, self-retracing paths) is drawn `quantized`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import neat
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, FancyArrowPatch
from matplotlib.streamplot import StreamplotSet

from biflag.analysis.gaits import Gait
from biflag.model.params import Params
from biflag.model.trajectory import Trajectory

MODE_COLOURS = {"S": "tab:orange", "N": "tab:blue"}
ARM_LABELS = ("$l_{12}$", "$l_{13}$", "$l_{23}$")
FORCE_LABELS = ("$f^a_{12}$", "$f^a_{13}$", "$f^a_{23}$")


#: File metadata that would change on every run (matplotlib's version tag, the PDF's dates).
_NO_STAMPS = {"png": {"Software": None}, "pdf": {"Creator": None, "Producer": None, "CreationDate": None}}


def save(fig: Figure, folder: Path, name: str, formats: Sequence[str] = ("png", "pdf")) -> list[Path]:
    """Write fig as folder/name.png and folder/name.pdf (or the given formats); return the paths.

    Without time stamps and version tags, so an unchanged figure is written byte for byte again.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / f"{name}.{ext}" for ext in formats]
    for path in paths:
        fig.savefig(path, dpi=150, bbox_inches="tight", metadata=_NO_STAMPS[path.suffix[1:]])
    return paths


def rounded(lo: float, hi: float) -> tuple[float, float]:
    """lo and hi rounded to the nearest thousandth of the decade of hi - lo (a limit 0.40537 of a span 0.33: 0.4054).

    Values that differ in their last bits round to the same float, unless one lies within 1e-12 of halfway
    between two roundings.
    """
    digits = 3 - math.floor(math.log10(abs(hi - lo)))
    return round(float(lo), digits), round(float(hi), digits)


def fix_limits(fig: Figure) -> None:
    """Set every autoscaled axis of fig to its limits `rounded` (a log axis's: to 3 significant digits).

    Autoscaled limits come from the data. An axis box's edge is drawn at the data's limit, and where the layout
    puts it on a pixel boundary, the limit's last bits chose the pixel (another CPU moved a box's top edge by a
    row). Call it once every artist is drawn, before the layout.
    """
    for ax in fig.axes:
        for name in ("x", "y", "z") if hasattr(ax, "get_zlim") else ("x", "y"):
            if not getattr(ax, f"get_autoscale{name}_on")():
                continue  # set by hand, or a shared axis already fixed
            lo, hi = getattr(ax, f"get_{name}lim")()
            if getattr(ax, f"get_{name}scale")() == "log":
                limits = float(f"{lo:.3g}"), float(f"{hi:.3g}")
            else:
                limits = rounded(lo, hi)
            getattr(ax, f"set_{name}lim")(*limits)


def quantized(a: np.ndarray) -> np.ndarray:
    """a with each mantissa rounded to 12 bits (3.6 digits), the same on any CPU: rint is the only rounding.

    For drawings that magnify the data's last bits to a pixel's shade: streamplot's adaptive steps, and a path
    that retraces itself (the l12 = l13 projection of an S stroke), whose joins turn on a cross product of ~0.
    """
    mantissa, exponent = np.frexp(a)
    return np.ldexp(np.round(mantissa * 2.0**12) / 2.0**12, exponent)


def streamlines(ax, grid: np.ndarray, flow: np.ndarray, **style) -> StreamplotSet:
    """ax.streamplot of flow (n, n, 2) on an evenly spaced grid (n, n, 2; `analysis.flows.body_grid`), drawn from
    the grid's ends `rounded` and the flow `quantized`."""
    x, y = (np.linspace(*rounded(ends[0], ends[-1]), len(ends)) for ends in (grid[0, :, 0], grid[:, 0, 1]))
    u = quantized(flow)
    return ax.streamplot(x, y, u[..., 0], u[..., 1], **style)


def _first_periods(g: Gait, n: int) -> slice:
    """Index range of the first n whole periods of a gait (for time series)."""
    return slice(g.bounds[0], g.bounds[min(n, g.periods)] + 1)


# -- fig. 1 -------------------------------------------------------------------

def fig_model_sketch(params: Params) -> Figure:
    """The three beads at the paper's initial shape, the arms l_ij and the arm forces."""
    pos = params.initial_positions()
    pos[1:, 1] *= 2.5  # open the flagella for legibility
    fig, ax = plt.subplots(figsize=(5, 4))
    for (x, y), r, name in zip(pos, params.radii, ("body $R_b$", "$R_f$", "$R_f$")):
        ax.add_patch(Circle((x, y), r, fc="gold", ec="k"))
        ax.annotate(name, (x, y), ha="center", va="center", fontsize=9)
    for (i, j), label in zip(((0, 1), (0, 2), (1, 2)), ARM_LABELS):
        ax.plot(*pos[[i, j]].T, "k--", lw=0.8)
        mid = pos[[i, j]].mean(axis=0)
        ax.annotate(label, mid, xytext=(6, 6), textcoords="offset points")
    for b in (1, 2):
        d = (pos[b] - pos[0]) / np.linalg.norm(pos[b] - pos[0])
        ax.add_patch(FancyArrowPatch(pos[b], pos[b] + 3 * d, arrowstyle="-|>", mutation_scale=12, color="tab:red"))
        ax.add_patch(FancyArrowPatch(pos[0], pos[0] - 1.5 * d, arrowstyle="-|>", mutation_scale=12, color="tab:red"))
    ax.annotate("$\\mathbf{f}_{1j}$ (extension > 0)", pos[1] + [1, 1.5], color="tab:red", fontsize=9)
    ax.annotate("swimming direction $+x$", (0.5, 0.04), xycoords="axes fraction", ha="center", fontsize=9)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("$x / R_f$")
    ax.set_ylabel("$y / R_f$")
    ax.set_title(f"three-bead biflagellate model, $R_b = {params.R_b:g} R_f$")
    fix_limits(fig)
    return fig


# -- fig. B -------------------------------------------------------------------

def fig_training_curves(curves: Mapping[tuple[float, str], Sequence[np.ndarray]]) -> Figure:
    """Best fitness per generation of every run, one panel per (R_b, mode) (fig. B a-d).

    The dashed line in each panel is the best final fitness among the S runs of that R_b.
    """
    keys = sorted(curves)
    fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 3), sharey=True, squeeze=False)
    for ax, (rb, mode) in zip(axes[0], keys):
        for best in curves[(rb, mode)]:
            ax.plot(best, lw=0.6, color=MODE_COLOURS[mode], alpha=0.7)
        if (rb, "S") in curves:
            ax.axhline(max(b[-1] for b in curves[(rb, "S")]), color="k", ls="--", lw=1)
        ax.set_title(f"$R_b = {rb:g} R_f$, {mode}")
        ax.set_xlabel("generation")
    axes[0, 0].set_ylabel("best fitness $(x_1(T_T) - x_1^0)/T_T$")
    fix_limits(fig)
    fig.tight_layout()
    return fig


def _layers(config: neat.Config, genome: neat.DefaultGenome) -> dict[int, int]:
    """Depth of every node of the expressed network: inputs 0, outputs last."""
    net = neat.nn.FeedForwardNetwork.create(genome, config)
    depth = {k: 0 for k in net.input_nodes}
    for node, *_rest, links in net.node_evals:
        depth[node] = 1 + max((depth[i] for i, _ in links), default=0)
    last = max(depth.values()) if net.node_evals else 1
    for k in net.output_nodes:
        depth[k] = max(last, 1)
    return depth


def draw_network(ax, genome: neat.DefaultGenome, config: neat.Config, mode: str) -> None:
    """The expressed network on ax: inputs left, outputs right, edge colour by sign, width by |weight|.

    The axes fit the tallest column, so every node stays a readable circle.
    """
    depth = _layers(config, genome)
    names = {-1: "$l_{12}$", -2: "$l_{13}$", -3: "$l_{23}$"}
    outputs = ("$f^a_{12}$", "$f^a_{13}$", "$f^a_{23}$") if mode == "N" else ("$f^a_{bf}$", "$f^a_{23}$")
    names.update(enumerate(outputs))
    columns: dict[int, list[int]] = {}
    for node in sorted(depth):
        columns.setdefault(depth[node], []).append(node)
    xy = {n: (d, i - (len(ns) - 1) / 2) for d, ns in columns.items() for i, n in enumerate(sorted(ns, key=abs))}
    weights = [abs(c.weight) for c in genome.connections.values() if c.enabled] or [1.0]
    for (i, o), c in genome.connections.items():
        if c.enabled and i in xy and o in xy:
            ax.annotate("", xy[o], xy[i], arrowprops=dict(
                arrowstyle="-|>", color="tab:green" if c.weight > 0 else "tab:blue",
                lw=0.5 + 3 * abs(c.weight) / max(weights), shrinkA=12, shrinkB=12))
    for node, (x, y) in xy.items():
        colour = "lightgrey" if node < 0 else ("gold" if node in names else "white")
        ax.add_patch(Circle((x, y), 0.22, fc=colour, ec="k", zorder=3))
        ax.annotate(names.get(node, ""), (x, y), ha="center", va="center", fontsize=9, zorder=4)
    tallest = max(len(ns) for ns in columns.values())
    ax.set_xlim(-0.5, max(depth.values()) + 0.5)
    ax.set_ylim(-tallest / 2, tallest / 2)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"network: {len(xy) - len(names)} hidden nodes; inputs grey, outputs yellow;"
                 " edges green > 0, blue < 0", fontsize=9)


def fig_network(genome: neat.DefaultGenome, config: neat.Config, mode: str) -> Figure:
    """The expressed network (`draw_network`) in a figure of its own (fig. B e)."""
    fig, ax = plt.subplots(figsize=(5, 3.5))
    draw_network(ax, genome, config, mode)
    return fig


# -- fig. 2 -------------------------------------------------------------------

def fig_performance(rows: Sequence[Mapping[str, float]], circular: Mapping[float, float] | None = None) -> Figure:
    """Frequency, speed, P/P0 and efficiency against R_b for S and N (fig. 2).

    rows: one per (R_b, mode) with keys rb, mode, frequency, speed, power_ratio, efficiency.
    circular: R_b -> speed of the equivalent circular stroke (black dots in panel b).
    """
    fig, axes = plt.subplots(2, 2, figsize=(7, 5.5), sharex=True)
    panels = (("frequency", "stroke frequency $f$"), ("speed", "speed $v$"), ("power_ratio", "$P/P_0$"),
              ("efficiency", "efficiency $\\epsilon$ (%)"))
    for ax, (key, label) in zip(axes.flat, panels):
        scale = 100 if key == "efficiency" else 1
        for mode, marker in (("N", "o"), ("S", "s")):
            sel = sorted((r["rb"], r[key] * scale) for r in rows if r["mode"] == mode)
            if sel:
                ax.plot(*zip(*sel), marker=marker, color=MODE_COLOURS[mode], label=mode, mfc="none")
        ax.set_ylabel(label)
    if circular:
        axes[0, 1].plot(*zip(*sorted(circular.items())), "ko", label="circular")
    axes[0, 1].legend()
    for ax in axes[1]:
        ax.set_xlabel("$R_b / R_f$")
    fix_limits(fig)
    fig.tight_layout()
    return fig


# -- figs. A, 3, 4 ------------------------------------------------------------

def fig_trajectories(traj: Trajectory, n_periods: int = 3) -> Figure:
    """(a) body trajectory in the plane; (b) flagella coordinates over time (fig. A)."""
    g = Gait.from_trajectory(traj)
    w = _first_periods(g, n_periods)
    t, p = g.time[w], g.positions[w]
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.2))
    a.plot(p[:, 0, 0], p[:, 0, 1], "k")
    a.set_xlabel("$x_1 / R_f$")
    a.set_ylabel("$y_1 / R_f$")
    a.set_title("body")
    b.plot(t, p[:, 1, 0], label="$x_2$")
    b.plot(t, p[:, 2, 0], "--", label="$x_3$")
    b.plot(t, p[:, 1, 1], label="$y_2$")
    b.plot(t, -p[:, 2, 1], "--", label="$-y_3$")
    b.set_xlabel("time")
    b.set_ylabel("flagella / $R_f$")
    b.legend(ncol=2, fontsize=8)
    fix_limits(fig)
    fig.tight_layout()
    return fig


def _orbit(ax, xyz: np.ndarray, labels: Sequence[str]) -> None:
    """A closed 3D curve (blue) with its three 2D projections on the box walls (drawn `quantized`)."""
    xyz = quantized(xyz)
    ax.plot(*xyz.T, color="tab:blue")
    lo = xyz.min(axis=0)
    for k, colour in zip(range(3), ("tab:red", "tab:orange", "tab:green")):
        proj = xyz.copy()
        proj[:, k] = lo[k]
        ax.plot(*proj.T, color=colour, lw=0.8)
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_zlabel(labels[2])


def fig_arm_lengths(trajs: Mapping[str, Trajectory]) -> Figure:
    """(a) l_ij(t) of the first swimmer; orbits in arm-length space with projections per mode (fig. 3)."""
    gaits = {mode: Gait.from_trajectory(traj) for mode, traj in trajs.items()}
    fig = plt.figure(figsize=(4 + 3.5 * len(gaits), 3.5))
    first = next(iter(gaits.values()))
    ax = fig.add_subplot(1, 1 + len(gaits), 1)
    w = _first_periods(first, 3)
    for a, label in enumerate(ARM_LABELS):
        ax.plot(first.time[w], first.arm_lengths[w, a], "--" if a == 1 else "-", label=label)
    ax.set_xlabel("time")
    ax.set_ylabel("arm length / $R_f$")
    ax.set_title(next(iter(gaits)))
    ax.legend()
    for k, (mode, g) in enumerate(gaits.items()):
        ax3 = fig.add_subplot(1, 1 + len(gaits), k + 2, projection="3d")
        _orbit(ax3, g.arm_orbit, ARM_LABELS)
        ax3.set_title(mode)
    fix_limits(fig)
    fig.tight_layout()
    return fig


def fig_active_forces(trajs: Mapping[str, Trajectory]) -> Figure:
    """(a) f12^a/f_max and f23^a/f_max over time per mode; (b) orbits in force space (fig. 4)."""
    gaits = {mode: Gait.from_trajectory(traj) for mode, traj in trajs.items()}
    fig = plt.figure(figsize=(4 + 3.5 * len(gaits), 3.5))
    ax = fig.add_subplot(1, 1 + len(gaits), 1)
    for mode, g in gaits.items():
        w = _first_periods(g, 3)
        f = g.active[w] / trajs[mode].params.f_max
        t = g.time[w] - g.time[w][0]
        ax.plot(t, f[:, 0], color=MODE_COLOURS.get(mode, "k"), label=f"{FORCE_LABELS[0]} {mode}")
        ax.plot(t, f[:, 2], "--", color=MODE_COLOURS.get(mode, "k"), label=f"{FORCE_LABELS[2]} {mode}")
    ax.set_xlabel("time")
    ax.set_ylabel("$f^a / f_{max}$")
    ax.legend(fontsize=7)
    for k, (mode, g) in enumerate(gaits.items()):
        ax3 = fig.add_subplot(1, 1 + len(gaits), k + 2, projection="3d")
        _orbit(ax3, g.force_orbit / trajs[mode].params.f_max, FORCE_LABELS)
        ax3.set_title(mode)
    fix_limits(fig)
    fig.tight_layout()
    return fig


# -- fig. 5 -------------------------------------------------------------------

def _beads(ax, positions: np.ndarray, radii: np.ndarray, forces: np.ndarray | None = None) -> None:
    for (x, y), r in zip(positions, radii):
        ax.add_patch(Circle((x, y), r, fc="gold", ec="k", zorder=3))
    if forces is not None:
        ax.quiver(*positions.T, *forces.T, color="k", zorder=4, angles="xy", scale_units="xy", scale=1.0)


def fig_flows(
    snapshots: Sequence, grid: np.ndarray, averaged: np.ndarray, averaged_grid: np.ndarray, dipole, radii: np.ndarray
) -> Figure:
    """(a) six flow snapshots with bead forces, (b) stroke-averaged flow, (c) p(t) (fig. 5).

    snapshots: `analysis.flows.flow_snapshots` on grid, the body-frame points (n, n, 2);
    averaged: `analysis.flows.averaged_flow` on averaged_grid; dipole: `analysis.flows.dipole_cycle`.
    """
    fig = plt.figure(figsize=(12, 7.5))
    sub = fig.subfigures(1, 2, width_ratios=[3, 1.3])
    axes = sub[0].subplots(2, 3, sharex=True, sharey=True)
    for k, (ax, snap) in enumerate(zip(axes.flat, snapshots)):
        speed = np.linalg.norm(snap.flow, axis=-1)
        streamlines(ax, grid, snap.flow, color=np.log10(speed + 1e-12), cmap="viridis", density=0.9, linewidth=0.6,
                    arrowsize=0.6)
        _beads(ax, snap.positions, radii, snap.forces)
        ax.set_title(f"$t_{k + 1} = {k + 1}T/6$", fontsize=9)
        ax.set_aspect("equal")
    for ax in axes[1]:
        ax.set_xlabel("$x / R_f$ (body frame)")
    for ax in axes[:, 0]:
        ax.set_ylabel("$y / R_f$")
    right = sub[1].subplots(2, 1)
    streamlines(right[0], averaged_grid, averaged, color="k", density=0.9, linewidth=0.6, arrowsize=0.6)
    _beads(right[0], np.zeros((1, 2)), radii[:1])
    right[0].set_aspect("equal")
    right[0].set_title("stroke-averaged flow")
    right[0].set_xlabel("$x / R_f$")
    right[0].set_ylabel("$y / R_f$")
    right[1].plot(dipole.time, dipole.p, "k")
    right[1].plot(dipole.mark_time, dipole.mark_p, "x", color="tab:orange", ms=8, mew=2)
    right[1].axhline(dipole.mean, color="tab:red", ls="--", label=f"$\\bar p = {dipole.mean:+.2f}$")
    right[1].axhline(0, color="grey", lw=0.5)
    right[1].set_xlabel("time in the stroke")
    right[1].set_ylabel("force dipole $p(t)$")
    right[1].legend(fontsize=8)
    fix_limits(fig)
    return fig


# -- fig. cmp -----------------------------------------------------------------

def fig_circular(comparisons: Mapping[float, Mapping], shown: float) -> Figure:
    """(a) RL vs circular flagella paths at R_b = shown, (b) their d_power, d_recov, (c) against R_b.

    comparisons: R_b -> `analysis.circular.compare` of that body size's stroke.
    """
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(12, 3.8))
    cmp = comparisons[shown]
    for k in (0, 1):
        a.plot(*cmp["rl_path"][:, k].T, color="tab:orange", label="RL" if k == 0 else None)
        a.plot(*cmp["circle_path"][:, k].T, color="k", label="circular" if k == 0 else None)
    a.add_patch(Circle((0, 0), shown, fill=False, ls="--", ec="k"))
    a.set_aspect("equal")
    a.set_xlabel("$x - x_1$")
    a.set_ylabel("$y - y_1$")
    a.set_title(f"$R_b = {shown:g} R_f$")
    a.legend(fontsize=8)
    bars = [cmp["rl"]["d_power"], cmp["circular"]["d_power"], cmp["rl"]["d_recov"], cmp["circular"]["d_recov"]]
    b.bar(range(4), bars, color=["tab:orange", "k", "tab:orange", "k"])
    b.set_xticks(range(4), ["$d_{power}$ RL", "circ.", "$d_{recov}$ RL", "circ."])
    b.set_xlabel("stroke")
    b.set_ylabel("body distance per stroke / $R_f$")
    rbs = sorted(comparisons)
    for key, ls in (("d_power", "-"), ("d_recov", "--")):
        c.plot(rbs, [comparisons[r]["rl"][key] for r in rbs], ls, marker="o", color="tab:orange", label=f"{key} RL")
        c.plot(rbs, [comparisons[r]["circular"][key] for r in rbs], ls, marker="s", color="k", label=f"{key} circ.")
    c.set_xlabel("$R_b / R_f$")
    c.set_ylabel("distance / $R_f$")
    c.legend(fontsize=7)
    fix_limits(fig)
    fig.tight_layout()
    return fig


# -- fig. policy --------------------------------------------------------------

def fig_policy(maps: Mapping[tuple[float, str], object], orbits: Mapping[tuple[float, str], np.ndarray],
               f_max: float) -> Figure:
    """Each active force over (l12, l23) with l13 = l12, one row per (R_b, mode), orbits dashed (fig. policy).

    maps: (R_b, mode) -> `analysis.policy_maps.PolicyMap`; orbits: (R_b, mode) -> the
    stroke's (l12, l13, l23) over a period (drawn as its (l12, l23) projection).
    """
    keys = list(maps)
    fig, axes = plt.subplots(len(keys), 3, figsize=(11, 3.3 * len(keys)), squeeze=False, layout="constrained")
    for row, key in zip(axes, keys):
        m = maps[key]
        for k, ax in enumerate(row):
            mesh = ax.pcolormesh(m.l12, m.l23, m.forces[k] / f_max, cmap="RdBu_r", vmin=-1, vmax=1, shading="auto")
            if key in orbits:
                ax.plot(orbits[key][:, 0], orbits[key][:, 2], "k--", lw=1.2)
            ax.set_title(f"{FORCE_LABELS[k]}, $R_b = {key[0]:g} R_f$, {key[1]}", fontsize=9)
            ax.set_xlabel("$l_{12} = l_{13}$")
            ax.set_ylabel("$l_{23}$")
    fix_limits(fig)
    fig.colorbar(mesh, ax=axes, shrink=0.6, label="$f^a / f_{max}$ (red: extension)")
    return fig
