"""Figures of the studies beyond the paper (notebooks 08 and 09), from analysis results (no physics here).

Same conventions as `plotting`: every function returns a Figure, S swimmers orange, N blue.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from biflag.analysis import report
from biflag.analysis.noise import FIT_KEYS, Level, NoiseTraining
from biflag.analysis.other_rewards import DipoleBound, Efficiency, Puller, Window
from biflag.figures.plotting import MODE_COLOURS, fix_limits, rounded, streamlines
from biflag.model.params import ROOM_KT

Rows = Sequence[Mapping[str, float]]


def _room(ax) -> None:
    ax.axvline(ROOM_KT, color="0.5", ls=":", lw=1)
    ax.annotate("300 K", (ROOM_KT, 1), xycoords=("data", "axes fraction"), xytext=(3, -12),
                textcoords="offset points", fontsize=8, color="0.4")


def _noisy(rows: Sequence[Level]) -> list[Level]:
    return [r for r in rows if r.kT > 0]


def fig_noise_speed(robust: Mapping[tuple[float, str], Sequence[Level]]) -> Figure:
    """Against kT, one column per mode, relative to the noise-free values: the training fitness, the
    stroke-averaged speed and the stroke frequency (mean and standard error over the realizations), and the
    fraction of steps that began with two beads overlapping (open markers: every realization overlapped)."""
    modes = sorted({m for _, m in robust}, reverse=True)
    fig, axes = plt.subplots(4, len(modes), figsize=(5 * len(modes), 10), sharex=True, sharey="row", squeeze=False,
                             gridspec_kw={"height_ratios": [3, 2, 2, 1]})
    cmap = plt.get_cmap("viridis")
    rbs = sorted({rb for rb, _ in robust})
    for col, mode in enumerate(modes):
        for i, rb in enumerate(rbs):
            if (rb, mode) not in robust:
                continue
            rows = robust[(rb, mode)]
            quiet = next(r for r in rows if r.kT == 0)
            noisy = _noisy(rows)
            colour = cmap(i / max(len(rbs) - 1, 1))
            kT = [r.kT for r in noisy]
            axes[0, col].errorbar(kT, [r.fitness / quiet.fitness for r in noisy],
                                  [r.fitness_se / quiet.fitness for r in noisy], marker="o", ms=3, capsize=2,
                                  color=colour, label=f"$R_b = {rb:g}$")
            for ax, key in ((axes[1, col], "speed"), (axes[2, col], "frequency")):
                ax.errorbar(kT, [getattr(r, key) / getattr(quiet, key) for r in noisy],
                            [getattr(r, f"{key}_se") / getattr(quiet, key) for r in noisy],
                            marker="o", ms=3, capsize=2, color=colour, lw=1)
            axes[3, col].plot(kT, [r.overlap_fraction for r in noisy], color=colour, lw=1)
            for everywhere in (False, True):
                part = [r for r in noisy if (r.overlapping == r.realizations) == everywhere]
                axes[3, col].plot([r.kT for r in part], [r.overlap_fraction for r in part], ls="none",
                                  marker="o", ms=3.5, color=colour, mfc="white" if everywhere else colour)
        for ax in axes[:3, col]:
            ax.axhline(1, color="k", lw=0.6)
            _room(ax)
        axes[0, col].set_xscale("log")
        axes[0, col].set_title(f"best {mode} policy (trained without noise)")
        axes[3, col].set_xlabel("$k_BT / (f_{max} R_f)$")
    for ax, label in zip(axes[:, 0], ("fitness / noise-free", "stroke-averaged speed\n/ noise-free",
                                      "stroke frequency\n/ noise-free", "steps with beads\noverlapping")):
        ax.set_ylabel(label)
    axes[3, -1].annotate("open: overlapping in every realization", (0.02, 0.7), xycoords="axes fraction",
                         fontsize=7, color="0.4")
    axes[0, -1].legend(fontsize=8)
    fix_limits(fig)
    fig.tight_layout()
    return fig


def fig_synchrony(robust: Mapping[tuple[float, str], Sequence[Level]], rb: float, shown: Sequence[float]) -> Figure:
    """Phase locking and slips per stroke against kT (all R_b), and the phase difference's distribution at rb."""
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(15, 3.8))
    for (r_b, mode), rows in sorted(robust.items()):
        noisy = _noisy(rows)
        kT = [r.kT for r in noisy]
        style = dict(color=MODE_COLOURS[mode], alpha=0.35 + 0.65 * (r_b == rb), lw=1.5 if r_b == rb else 0.8,
                     marker="o", ms=2.5, label=f"{mode}, $R_b = {r_b:g}$" if r_b == rb else None)
        a.plot(kT, [r.locking for r in noisy], **style)
        b.plot(kT, [max(r.slips_per_stroke, 1e-4) for r in noisy], **style)
    for ax, label in ((a, "phase locking $|\\langle e^{i\\Delta\\phi}\\rangle|$"), (b, "phase slips per stroke")):
        ax.set_xscale("log")
        ax.set_xlabel("$k_BT / (f_{max} R_f)$")
        ax.set_ylabel(label)
        _room(ax)
    b.set_yscale("log")
    b.annotate("(none: plotted at $10^{-4}$)", (0.02, 0.02), xycoords="axes fraction", fontsize=7, color="0.4")
    a.legend(fontsize=8)
    bins = np.linspace(-np.pi, np.pi, 49)
    for mode, ls in (("N", "-"), ("S", "--")):
        for kT, shade in zip(shown, np.linspace(0.35, 1.0, len(shown))):
            row = next((r for r in robust.get((rb, mode), []) if r.kT == kT), None)
            if row is not None and len(row.differences):
                c.hist(row.differences, bins, density=True, histtype="step", ls=ls,
                       color=plt.get_cmap("magma")(1 - shade), label=f"{mode}, kT = {kT:.3g}")
    c.set_xlabel("$\\Delta\\phi = \\phi_2 - \\phi_3$ (mirrored)")
    c.set_ylabel("probability density")
    c.set_title(f"$R_b = {rb:g}$")
    c.legend(fontsize=7)
    fix_limits(fig)
    fig.tight_layout()
    return fig


def fig_selection_noise(rows: Sequence) -> Figure:
    """Selection under noise (`noise.SelectionNoise` rows): (a) one policy's spread of fitness over realizations
    and the policies' spread in one realization, against kT; (b) their ratio squared, the realizations per
    generation whose mean has the policies' spread as its noise, beside the most the protocol allows (8)."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for (rb, mode) in sorted({(r.rb, r.mode) for r in rows}):
        mine = sorted((r for r in rows if (r.rb, r.mode) == (rb, mode)), key=lambda r: r.kT)
        kT, style = [r.kT for r in mine], dict(color=MODE_COLOURS[mode], marker="o" if rb == min(r.rb for r in rows)
                                               else "s", ms=4)
        a.plot(kT, [r.between_realizations for r in mine], ls="-", label=f"$R_b = {rb:g}$, {mode}", **style)
        a.plot(kT, [r.between_policies for r in mine], ls=":", mfc="none", **style)
        b.plot(kT, [r.draws_needed for r in mine], ls="-", label=f"$R_b = {rb:g}$, {mode}", **style)
    a.set_ylabel("spread of the training fitness")
    a.set_title("solid: one policy over realizations; dotted: the runs' best policies in one realization",
                fontsize=8, color="0.3")  # above the axes: no data under it
    b.axhline(1, color="k", lw=0.8)
    b.axhline(8, color="tab:red", lw=0.8, ls="--")
    b.annotate("K = 8, the most per generation", (0.5, 8), xycoords=("axes fraction", "data"), va="bottom",
               ha="center", fontsize=7, color="tab:red")  # clear of the room-temperature mark at the left
    b.set_ylabel("realizations needed (spread ratio squared)")
    for ax in (a, b):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("$k_BT / (f_{max} R_f)$")
        _room(ax)
    b.legend(fontsize=7)
    fix_limits(fig)
    fig.tight_layout()
    return fig


def fig_noise_training(comparisons: Sequence[NoiseTraining]) -> Figure:
    """The noise-trained against the noise-free policies under noise (same realizations), against the kT they
    were trained at, one column per (R_b, mode): the fitness of each side's best; the paired gains (of the best,
    and the typical seed-paired one), which the spread of the fitness over realizations hides; the paper's
    analytic policy fitted to each best: its thresholds where the stroke meets them (l_b, and the f12
    boundary's l23 at l12 = l_b) and its slope c_a."""
    keys = sorted({(r.rb, r.mode) for r in comparisons})
    fig, axes = plt.subplots(4, len(keys), figsize=(4 * len(keys), 11), squeeze=False, sharex="col")
    for col, (rb, mode) in enumerate(keys):
        rows = sorted((r for r in comparisons if (r.rb, r.mode) == (rb, mode)), key=lambda r: r.kT)
        kT, colour = [r.kT for r in rows], MODE_COLOURS[mode]
        fitness, gains, thresholds, slope = axes[:, col]
        for key, label, ls in (("trained", "best trained under noise", "-"), ("quiet", "best noise-free twin", "--")):
            fitness.errorbar(kT, [getattr(r, key) for r in rows], [getattr(r, f"{key}_se") for r in rows], ls=ls,
                             marker="o", ms=3, capsize=2, color=colour, label=label)
        fitness.set_title(f"$R_b = {rb:g}$, {mode}")
        for key, label, marker in (("gain", "of the bests", "o"), ("seeds_gain", "typical (seed-paired)", "s")):
            gains.errorbar(kT, [getattr(r, key) for r in rows], [getattr(r, f"{key}_se") for r in rows],
                           marker=marker, ms=3, capsize=2, color=colour, ls="-" if key == "gain" else ":",
                           label=label)
        gains.axhline(0, color="k", lw=0.8)
        for ax, key, label, marker in ((thresholds, "l_b", "$l_b$", "o"),
                                       (thresholds, "l23_at_l_b", "$l_{23}$ of the $f_{12}$ boundary at $l_b$", "s"),
                                       (slope, "c_a", "$c_a$", "^")):
            i = FIT_KEYS.index(key)
            ax.plot(kT, [r.fit[i] for r in rows], marker=marker, color=colour, label=f"{label} (noise-trained)")
            ax.plot(kT, [r.quiet_fit[i] for r in rows], marker=marker, ls="none", mfc="none", color="k",
                    label=f"{label} (noise-free twin)")
        for ax in axes[:, col]:
            ax.set_xscale("log")
            _room(ax)
        slope.set_xlabel("$k_BT / (f_{max} R_f)$ of training and evaluation")
    for ax, label in zip(axes[:, 0], ("fitness under noise", "gain in fitness", "fitted threshold [$R_f$]",
                                      "fitted slope $c_a$")):
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    fix_limits(fig)
    fig.tight_layout()
    return fig




def fig_efficiency(rows: Sequence[Efficiency], analytic: Rows) -> Figure:
    """Efficiency, speed, P/P0 and frequency against R_b: efficiency-trained S networks (and N, where trained),
    the speed-trained ones, and the analytic policy optimised for efficiency (`other_rewards.reward_optima`)."""
    keys = (("efficiency", "efficiency"), ("speed", "speed $v$"), ("power_ratio", "$P/P_0$"),
            ("frequency", "stroke frequency"))
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6))
    s_rows = sorted((r for r in rows if r.mode == "S"), key=lambda r: r.rb)
    n_rows = sorted((r for r in rows if r.mode == "N"), key=lambda r: r.rb)
    for ax, (key, label) in zip(axes, keys):
        scale = 100 if key == "efficiency" else 1
        ax.plot([r.rb for r in s_rows], [scale * getattr(r, key) for r in s_rows], "o-", color=MODE_COLOURS["S"],
                label="trained for efficiency")
        ax.plot([r.rb for r in s_rows], [scale * getattr(r, f"speed_trained_{key}") for r in s_rows], "o--",
                color="0.4", label="trained for speed (the paper's)")
        if n_rows:
            ax.plot([r.rb for r in n_rows], [scale * getattr(r, key) for r in n_rows], "D", color=MODE_COLOURS["N"],
                    label="N, trained for efficiency")
            ax.plot([r.rb for r in n_rows], [scale * getattr(r, f"speed_trained_{key}") for r in n_rows], "D",
                    mfc="none", color=MODE_COLOURS["N"], label="N, trained for speed")
        ok = sorted((r for r in analytic if key in r), key=lambda r: r["rb"])
        ax.plot([r["rb"] for r in ok], [scale * r[key] for r in ok], "s:", color="k", mfc="none",
                label="analytic policy, CMA-ES for efficiency")
        ax.set_xlabel("$R_b / R_f$")
        ax.set_ylabel(label + (" (%)" if key == "efficiency" else ""))
    paper, tam_hosoi = report.CLAIMS["efficiency"], report.TAM_HOSOI_EFFICIENCY
    for level, text in ((paper.value, f"paper, {paper.paper}"), (tam_hosoi, f"Tam & Hosoi, {tam_hosoi:g} %")):
        axes[0].axhline(level, color="tab:red", lw=0.8, ls="-." if level == tam_hosoi else ":")
        axes[0].annotate(text, (0.02, level), xycoords=("axes fraction", "data"), fontsize=7, color="tab:red",
                         va="bottom")
    axes[0].legend(fontsize=7, loc="center right")
    fix_limits(fig)
    fig.tight_layout()
    return fig


def fig_window_means(series: Mapping[str, object], dipoles: Sequence[Window], efficiencies: Sequence[Window]
                     ) -> Figure:
    """How the first rewards were won by the window, not the strokes: (a) one run's running means of p(t) over its
    training window, plain and tapered (p itself swings far wider, see the title), which end at its window means,
    beside the bound and the strokes' p_bar; (b) per speed-dipole run, the plain window mean and the strokes'
    p_bar against the bound X; (c) per efficiency run, the plain and the tapered window efficiency against the
    strokes'."""
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(16, 4))
    t, p, w = series["time"], series["p"], series["weights"]
    n = np.arange(1, len(p) + 1)
    a.plot(t, np.cumsum(p) / n, color="tab:blue", lw=1, label="plain running mean")
    a.plot(t, np.cumsum(w * p) / np.maximum(np.cumsum(w), 1e-300), color="tab:green", lw=1,
           label="tapered running mean")
    levels = [(series[key], colour, style, label) for key, colour, style, label in (
        ("dipole_max", "k", "-", "bound X"), ("window_mean", "tab:blue", "--", "plain window mean"),
        ("tapered_mean", "tab:green", "--", "tapered window mean"),
        ("stroke_mean", "tab:red", ":", "strokes' $\\bar p$")) if series[key] is not None]
    for value, colour, style, label in levels:
        a.axhline(value, color=colour, ls=style, lw=1.2, label=f"{label}: {value:+.2f}")
    a.set_ylim(*rounded(min(v for v, *_ in levels) - 4, max(v for v, *_ in levels) + 4))
    a.set_title(f"p(t) itself spans {p.min():+.0f} to {p.max():+.0f}", fontsize=9)
    a.set_xlabel("time in the training window")
    a.set_ylabel("mean force dipole so far")
    a.legend(fontsize=7, loc="upper right")
    xs = [r.dipole_max for r in dipoles]
    b.plot(xs, [r.window_dipole for r in dipoles], "o", mfc="none", color="tab:blue", label="plain window mean")
    shown = [r for r in dipoles if r.stroke_dipole is not None]
    b.plot([r.dipole_max for r in shown], [r.stroke_dipole for r in shown], "o", color="tab:red",
           label="strokes' $\\bar p$")
    if xs:
        b.plot([min(xs), max(xs)], [min(xs), max(xs)], "k-", lw=0.8, label="= X")
    b.set_xlabel("bound X (speed-dipole)")
    b.set_ylabel("mean force dipole")
    b.legend(fontsize=7)
    shown = [r for r in efficiencies if r.stroke_efficiency is not None]
    strokes = [100 * r.stroke_efficiency for r in shown]
    c.plot(strokes, [100 * r.window_efficiency for r in shown], "o", mfc="none", color="tab:blue",
           label="plain window (the fitness)")
    c.plot(strokes, [100 * r.tapered_efficiency for r in shown], "x", color="tab:green", label="tapered window")
    if strokes:
        c.plot([min(strokes), max(strokes)], [min(strokes), max(strokes)], "k-", lw=0.8, label="= strokes'")
    c.set_xlabel("strokes' efficiency (%)")
    c.set_ylabel("window efficiency (%)")
    c.legend(fontsize=7)
    fix_limits(fig)
    fig.tight_layout()
    return fig


def fig_orbits(gaits: Mapping[str, object]) -> Figure:
    """The (l12, l23) arm orbit and the (f12, f23) force orbit of one period, for each labelled gait."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    for (label, g), colour in zip(gaits.items(), ("tab:orange", "0.3", "tab:green", "tab:purple")):
        a.plot(g.arm_orbit[:, 0], g.arm_orbit[:, 2], color=colour, label=label)
        b.plot(g.force_orbit[:, 0], g.force_orbit[:, 2], color=colour, label=label)
    a.set_xlabel("$l_{12}$")
    a.set_ylabel("$l_{23}$")
    b.set_xlabel("$f^a_{12}$")
    b.set_ylabel("$f^a_{23}$")
    a.set_title("arm orbit (one period)")
    b.set_title("force orbit")
    a.legend(fontsize=8)
    fix_limits(fig)
    fig.tight_layout()
    return fig


def fig_dipole_front(bounds: Sequence[DipoleBound], pullers: Sequence[Puller]) -> Figure:
    """Speed against the mean force dipole p_bar, one panel per R_b: the strokes trained under each bound (labelled
    with it), the analytic family's optimum under the same bound, and the unconstrained pusher (`Puller`)."""
    pushers = {p.rb: p for p in pullers}
    rbs = sorted({b.rb for b in bounds})
    fig, axes = plt.subplots(1, len(rbs), figsize=(5.5 * len(rbs), 4), squeeze=False)
    for ax, rb in zip(axes[0], rbs):
        rows = [b for b in bounds if b.rb == rb]
        ok = [r for r in rows if r.speed is not None]
        ax.plot([r.dipole_mean for r in ok], [r.speed for r in ok], "o-", color=MODE_COLOURS["S"],
                label="networks, trained with $\\bar p \\leq X$")
        for r in ok:
            ax.annotate(f"X={r.dipole_max:g}", (r.dipole_mean, r.speed), fontsize=7, xytext=(3, 3),
                        textcoords="offset points", in_layout=False)  # placed by the data: not by the layout
        an = [r for r in rows if r.analytic_speed is not None]
        ax.plot([r.analytic_dipole_mean for r in an], [r.analytic_speed for r in an], "s:", color="k",
                mfc="none", label="analytic policy, CMA-ES, same bound")
        if rb in pushers:
            ax.plot(pushers[rb].pusher_dipole_mean, pushers[rb].pusher_speed, "*", ms=12, color="tab:red",
                    label="trained for speed (pusher)")
        ax.axvline(0, color="0.5", lw=0.8)
        ax.axhline(0, color="0.5", lw=0.8)
        ax.annotate("puller", (0.03, 0.95), xycoords="axes fraction", fontsize=8, color="0.4")
        ax.annotate("pusher", (0.85, 0.95), xycoords="axes fraction", fontsize=8, color="0.4")
        ax.set_xlabel("stroke-averaged force dipole $\\bar p$")
        ax.set_ylabel("speed $v$")
        ax.set_title(f"$R_b = {rb:g}$, S")
    axes[0, 0].legend(fontsize=7)
    fix_limits(fig)
    fig.tight_layout()
    return fig


def fig_averaged_flows(flows: Mapping[str, tuple[np.ndarray, np.ndarray, np.ndarray]]) -> Figure:
    """Stroke-averaged flow (fig. 5b style) of each labelled stroke: (grid (n, n, 2), flow (n, n, 2), radii)."""
    fig, axes = plt.subplots(1, len(flows), figsize=(5 * len(flows), 4.6), squeeze=False)
    for ax, (label, (grid, u, radii)) in zip(axes[0], flows.items()):
        log_speed = np.log10(np.linalg.norm(u, axis=-1) + 1e-12)
        mesh = ax.pcolormesh(grid[0, :, 0], grid[:, 0, 1], log_speed, cmap="Greys", shading="auto",
                             norm=Normalize(*rounded(log_speed.min(), log_speed.max())))  # the colour bar's range
        streamlines(ax, grid, u, color="tab:blue", density=1.1, linewidth=0.6)
        ax.add_patch(plt.Circle((0, 0), radii[0], fc="gold", ec="k", zorder=3))
        ax.set_aspect("equal")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("$x - x_1$")
        fig.colorbar(mesh, ax=ax, shrink=0.7, label="log$_{10}$ |u|")
    axes[0, 0].set_ylabel("$y - y_1$")
    fix_limits(fig)
    fig.tight_layout()
    return fig
