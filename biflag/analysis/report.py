"""The numbers the paper states in its text, next to ours, as a table (CSV and Markdown)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from biflag.model.params import Units
from biflag.storage import write_atomic, write_csv

COLUMNS = ["claim", "paper", "ours", "agrees"]

#: The paper calls its N strokes quasi-symmetric without a number. Ours: the largest
#: mirror deviation of a stroke (`gaits.Gait.symmetry`, relative to the stroke's own
#: amplitude) stays below a quarter.
QUASI_SYMMETRIC = 0.25


def _at(rows: Sequence[Mapping], rb: float, mode: str) -> Mapping | None:
    return next((r for r in rows if r["rb"] == rb and r["mode"] == mode), None)


def paper_comparison(
    rows: Sequence[Mapping], circular: Mapping[float, float] | None = None,
    convergence: Sequence[Mapping] | None = None,
) -> list[dict]:
    """Claims of the paper's text checked against per-(R_b, mode) stroke metrics.

    rows: dicts with rb, mode and the keys of metrics.stroke_metrics (and, for the
    symmetry claim, asymmetry: the largest of `gaits.Gait.symmetry`); circular:
    R_b -> speed of the equivalent circular stroke; convergence: `analysis.convergence.convergence`
    of all runs. Claims whose data is absent are reported as such rather than dropped: "agrees" None.
    """
    u = Units()
    table = []
    for mode in ("S", "N"):
        r = _at(rows, 5.0, mode)
        f = u.hertz(r["frequency"]) if r else None
        v = u.um_per_s(r["speed"]) if r else None
        table.append({"claim": f"stroke frequency at R_b = 5 ({mode})", "paper": "~21 1/s",
                      "ours": f"{f:.1f} 1/s" if r else "no data", "agrees": 15 <= f <= 27 if r else None})
        table.append({"claim": f"swimming speed at R_b = 5 ({mode})", "paper": "~11 um/s",
                      "ours": f"{v:.1f} um/s" if r else "no data", "agrees": 8 <= v <= 14 if r else None})
    if rows:
        eff = max(r["efficiency"] for r in rows)
        table.append({"claim": "efficiency, largest over R_b and modes", "paper": "up to ~0.3 %",
                      "ours": f"{100 * eff:.2f} %", "agrees": 0.15 <= 100 * eff <= 0.45})
        dip = min(rows, key=lambda r: r["dipole_mean"])
        table.append({"claim": "stroke-averaged dipole p_bar > 0 (pusher) for all R_b", "paper": "p_bar > 0",
                      "ours": f"smallest p_bar {dip['dipole_mean']:+.3g} (R_b = {dip['rb']:g}, {dip['mode']})",
                      "agrees": dip["dipole_mean"] > 0})
        for mode in ("S", "N"):
            by_rb = sorted((r["rb"], r["speed"]) for r in rows if r["mode"] == mode)
            if len(by_rb) >= 3:
                peak = max(by_rb, key=lambda x: x[1])[0]
                table.append({"claim": f"speed peaks at intermediate R_b ({mode})", "paper": "local maximum",
                              "ours": f"peak at R_b = {peak:g}",
                              "agrees": by_rb[0][0] < peak < by_rb[-1][0]})
    if circular:
        s_rows = {r["rb"]: r["speed"] for r in rows if r["mode"] == "S"}
        wins = {rb: s_rows[rb] > v for rb, v in circular.items() if rb in s_rows}
        table.append({"claim": "RL (S) faster than the circular stroke for all R_b", "paper": "yes",
                      "ours": ", ".join(f"R_b={rb:g}: {s_rows[rb] / circular[rb]:.2f}x" for rb in sorted(wins)),
                      "agrees": bool(wins) and all(wins.values())})
    n_rows = [r for r in rows if r["mode"] == "N" and "asymmetry" in r]
    if n_rows:
        worst = max(n_rows, key=lambda r: r["asymmetry"])
        table.append({"claim": "N swimmers beat quasi-symmetrically", "paper": "quasi-symmetric",
                      "ours": f"largest asymmetry {worst['asymmetry']:.2f} (R_b = {worst['rb']:g}); "
                              f"quasi-symmetric below {QUASI_SYMMETRIC}",
                      "agrees": worst["asymmetry"] < QUASI_SYMMETRIC})
    if convergence:
        with_s = {c["rb"] for c in convergence if c["mode"] == "S"}  # N is measured against the best S run
        near = {m: sum(c["within_5pc"] for c in convergence if c["mode"] == m and c["rb"] in with_s) for m in "SN"}
        runs = {m: sum(c["runs"] for c in convergence if c["mode"] == m and c["rb"] in with_s) for m in "SN"}
        if runs["S"] and runs["N"]:
            table.append({"claim": "S converges more reliably than N", "paper": "yes",
                          "ours": f"runs ending within 5 % of the best S run: S {near['S']} / {runs['S']}, "
                                  f"N {near['N']} / {runs['N']}",
                          "agrees": near["S"] / runs["S"] > near["N"] / runs["N"]})
    return table


def _agrees(agrees: bool | None) -> str:
    return "no data" if agrees is None else "yes" if agrees else "no"


def markdown(table: Sequence[Mapping]) -> str:
    lines = ["| claim | paper | ours | agrees |", "|---|---|---|---|"]
    lines += [f"| {r['claim']} | {r['paper']} | {r['ours']} | {_agrees(r['agrees'])} |" for r in table]
    return "\n".join(lines) + "\n"


def write_table(table: Sequence[Mapping], folder: Path, name: str) -> None:
    """folder/name.csv and folder/name.md."""
    folder = Path(folder)
    write_csv(folder / f"{name}.csv", list(table), COLUMNS)
    write_atomic(folder / f"{name}.md", markdown(table))


def finding(claim: str, paper: str, ours: str, agrees: bool | None, why: str = "") -> dict:
    """One statement of the paper checked against ours, printed as a notebook's conclusion; `why` if it differs."""
    verdict = "no data." if agrees is None else "agrees." if agrees else f"differs. {why}".strip()
    print(f"{claim}: paper {paper}; ours {ours}: {verdict}")
    return {"claim": claim, "paper": paper, "ours": ours, "agrees": agrees}


def findings(table: Sequence[Mapping], *words: str, why: str = "") -> None:
    """Print the claims of a `paper_comparison` table that mention any of `words`, with `why` where they differ."""
    for c in table:
        if any(word in c["claim"] for word in words):
            finding(c["claim"], c["paper"], c["ours"], c["agrees"], why)
