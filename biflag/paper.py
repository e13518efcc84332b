"""`make paper`: regenerate the figures and numbers that the repository can make today.

Until the notebooks of the paper companion land, this draws the analytic policy's
stroke at R_b = 5 (arm lengths and body trajectory, cf. paper figs. A and 3) and
writes its stroke metrics next to the numbers the paper states. It never trains.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from biflag.metrics import stroke_metrics  # noqa: E402
from biflag.model import simulate  # noqa: E402
from biflag.params import Params, Units  # noqa: E402
from biflag.policies import sign_policy  # noqa: E402
from biflag.storage import write_atomic  # noqa: E402

#: The analytic policy the paper's Sec. 4.4 describes, with thresholds that swim at R_b = 5.
ANALYTIC = dict(l_a=-5.0, l_b=8.0, c_a=1.5)


def analytic_stroke_figure(out: Path, rb: float = 5.0, steps: int = 13000) -> dict[str, float]:
    """Arm lengths and body x over the last strokes of the analytic policy; returns its metrics."""
    traj = simulate(sign_policy(**ANALYTIC), Params(R_b=rb), steps)
    m = stroke_metrics(traj)
    window = slice(steps - int(4 * m["period"] / m["dt"]), None)
    t = traj.time[window]
    fig, (ax_l, ax_x) = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
    for a, name in enumerate(("l_{12}", "l_{13}", "l_{23}")):
        ax_l.plot(t, traj.arm_lengths[window, a], label=f"${name}$", ls="--" if a == 1 else "-")
    ax_l.set_ylabel("arm length / $R_f$")
    ax_l.legend(loc="upper right")
    ax_x.plot(t, traj.positions[window, 0, 0], color="k")
    ax_x.set_xlabel(r"time / $\eta R_f^2 F^{-1}$")
    ax_x.set_ylabel("body $x_1$ / $R_f$")
    ax_l.set_title(f"analytic policy, $R_b = {rb:g} R_f$: v = {Units().um_per_s(m['speed']):.1f} µm/s")
    fig.tight_layout()
    for ext in ("png", "pdf"):
        fig.savefig(out / f"analytic_stroke_rb{rb:g}.{ext}", dpi=150)
    plt.close(fig)
    return m


def numbers_table(m: dict[str, float]) -> str:
    u = Units()
    rows = [
        ("stroke frequency at R_b = 5", "~21 1/s", f"{u.hertz(m['frequency']):.1f} 1/s"),
        ("swimming speed at R_b = 5", "~11 um/s", f"{u.um_per_s(m['speed']):.1f} um/s"),
        ("efficiency", "up to ~0.3 %", f"{100 * m['efficiency']:.2f} %"),
        ("stroke-averaged dipole", "p > 0 (pusher)", f"{m['dipole_mean']:+.2f}"),
    ]
    lines = ["| quantity | paper (trained networks) | analytic policy, this repo |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines) + "\n"


def main(out: str = "figures") -> int:
    folder = Path(out)
    folder.mkdir(exist_ok=True)
    m = analytic_stroke_figure(folder)
    write_atomic(folder / "numbers.md", numbers_table(m))
    print(f"wrote {folder}/analytic_stroke_rb5.png, .pdf and numbers.md")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
