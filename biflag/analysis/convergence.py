"""How reliably training converges: per (R_b, mode), the final fitness of its runs (the sweep's tables).

The paper: S converges more reliably than N. Read from index rows (`runfiles.INDEX_COLUMNS`,
as `results.index` or a sweep returns them); `report.paper_comparison` turns `per_pair`
into its claim, and `biflag sweep` prints `summary_table` when it ends.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def per_pair(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (R_b, mode): runs, best and median final fitness (best of the last generation),
    and how many runs end within 5 % of the best S run of that R_b (of the mode's own best
    when there is no S run).
    """
    def finals(rb: float, mode: str) -> np.ndarray:
        return np.array([float(r["final_best"]) for r in rows if float(r["rb"]) == rb and r["mode"] == mode])

    out = []
    for rb, mode in sorted({(float(r["rb"]), r["mode"]) for r in rows}):
        final, s = finals(rb, mode), finals(rb, "S")
        reference = (s if s.size else final).max()
        out.append({"rb": rb, "mode": mode, "runs": len(final), "best_final": float(final.max()),
                    "median_final": float(np.median(final)), "within_5pc": int((final >= 0.95 * reference).sum())})
    return out


def summary_table(rows: list[dict[str, Any]]) -> str:
    """`per_pair`, as a text table."""
    lines = [f"{'R_b':>5} {'mode':>4} {'runs':>4} {'best final':>11} {'median':>10} {'within 5% of best S':>20}"]
    lines += [f"{c['rb']:>5g} {c['mode']:>4} {c['runs']:>4} {c['best_final']:>11.6f} {c['median_final']:>10.6f} "
              f"{c['within_5pc']:>20}" for c in per_pair(rows)]
    return "\n".join(lines)
