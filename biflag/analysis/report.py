"""The numbers the paper states in its text, next to ours, as a table (CSV and Markdown)."""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from biflag.analysis.text import table as markdown_table
from biflag.model.params import Units
from biflag.storage import write_atomic, write_csv

COLUMNS = ["claim", "paper", "ours", "agrees"]

@dataclass(frozen=True)
class Claim:
    """A statement of the paper that our numbers check: its words ({mode} filled in where it names one), the
    paper's own, the paper's number where it gives one, and the open band (low, high) that a number of ours
    must lie in to agree. The one place where a claim's threshold is typed: the report, the notebooks and the
    answers read it here."""

    text: str
    paper: str
    low: float = -math.inf
    high: float = math.inf
    value: float | None = None

    def agrees(self, x: float) -> bool:
        return self.low < x < self.high

    def row(self, ours: str, x: float | bool | None, **names: object) -> dict:
        """A row of the comparison table: agrees None where there is no number of ours (no data); x a bool where
        the claim's verdict comes from other claims' bands (`CLAIMS["analytic_swims"]`)."""
        agrees = None if x is None else x if isinstance(x, bool) else self.agrees(x)
        return {"claim": self.text.format(**names), "paper": self.paper, "ours": ours, "agrees": agrees}


#: The paper calls its N strokes quasi-symmetric without a number. Ours: the largest
#: mirror deviation of a stroke (`gaits.Gait.symmetry`, relative to the stroke's own
#: amplitude) stays below a quarter.
QUASI_SYMMETRIC = 0.25

#: The paper's checkable statements. Its numbers are read off its fig. 2 ("~", "up to approximately"), so a band
#: of about +-30 % (efficiency +-50 %) around each counts as agreement.
CLAIMS = {
    "frequency": Claim("stroke frequency at R_b = 5 ({mode})", "~21 1/s", 15, 27, value=21.0),
    "speed": Claim("swimming speed at R_b = 5 ({mode})", "~11 um/s", 8, 14, value=11.0),
    "efficiency": Claim("efficiency, largest over R_b and modes", "up to ~0.3 %", 0.15, 0.45, value=0.3),
    "pusher": Claim("stroke-averaged dipole p_bar > 0 (pusher) for all R_b", "p_bar > 0", low=0.0),
    # the peak's place between the smallest and the largest R_b studied, 0 to 1
    "speed_peak": Claim("speed peaks at intermediate R_b ({mode})", "local maximum", 0.0, 1.0),
    "faster_than_circular": Claim("RL (S) faster than the circular stroke for all R_b", "yes", low=1.0),
    "quasi_symmetric": Claim("N swimmers beat quasi-symmetrically", "quasi-symmetric", high=QUASI_SYMMETRIC),
    # the share of S runs ending within 5 % of the best S run, less N's
    "s_converges": Claim("S converges more reliably than N", "yes", low=0.0),
    # notebook 01: the largest distance of a held-open arm's length from l_max + f_max / k, R_f
    "held_open": Claim("a held-open arm settles f_max/k = 1 beyond l_max",
                       "implied by its text (its eqs. 1-2 have the opposite sign)", high=0.1),
    # notebook 01: agrees where both the speed's and the frequency's claims do
    "analytic_swims": Claim("the approximate analytic policy swims at R_b = {rb:g} like the learned ones",
                            "~11 um/s at ~21 1/s"),
    # notebook 06: the fitted analytic policy's speed over the network's, the smallest
    "analytic_fit": Claim("the analytic policy f12 = f13 = -f_max sign(l23 - c_a l12 - l_a), f23 = f_max sign(l12 - "
                          "l_b) approximates the learned policies", "approximately", low=0.9),
    # notebook 07: RL's backward motion in the recovery stroke over the circular stroke's, the smallest
    "recovery": Claim("in RL strokes the body moves back further in the recovery stroke than in circular ones",
                      "yes, for all R_b", low=1.0),
}

#: A number of the literature the paper sets beside its own: the efficiency of Tam & Hosoi's optimised stroke of a
#: three-sphere swimmer, percent.
TAM_HOSOI_EFFICIENCY = 0.8


def _at(rows: Sequence[Mapping], rb: float, mode: str) -> Mapping | None:
    return next((r for r in rows if r["rb"] == rb and r["mode"] == mode), None)


def paper_comparison(
    rows: Sequence[Mapping], circular: Mapping[float, float] | None = None,
    convergence: Sequence[Mapping] | None = None,
) -> list[dict]:
    """Claims of the paper's text checked against per-(R_b, mode) stroke metrics.

    rows: dicts with rb, mode and the keys of metrics.stroke_metrics (and, for the
    symmetry claim, asymmetry: the largest of `gaits.Gait.symmetry`); circular:
    R_b -> speed of the equivalent circular stroke; convergence: `analysis.convergence.per_pair`
    of all runs. Claims whose data is absent are reported as such rather than dropped: "agrees" None.
    """
    u = Units()
    table = []
    for mode in ("S", "N"):
        r = _at(rows, 5.0, mode)
        f = u.hertz(r["frequency"]) if r else None
        v = u.um_per_s(r["speed"]) if r else None
        table.append(CLAIMS["frequency"].row(f"{f:.1f} 1/s" if r else "no data", f, mode=mode))
        table.append(CLAIMS["speed"].row(f"{v:.1f} um/s" if r else "no data", v, mode=mode))
    if rows:
        eff = 100 * max(r["efficiency"] for r in rows)
        table.append(CLAIMS["efficiency"].row(f"{eff:.2f} %", eff))
        dip = min(rows, key=lambda r: r["dipole_mean"])
        table.append(CLAIMS["pusher"].row(f"smallest p_bar {dip['dipole_mean']:+.3g} (R_b = {dip['rb']:g}, "
                                          f"{dip['mode']})", dip["dipole_mean"]))
        for mode in ("S", "N"):
            by_rb = sorted((r["rb"], r["speed"]) for r in rows if r["mode"] == mode)
            if len(by_rb) >= 3:
                peak = max(by_rb, key=lambda x: x[1])[0]
                place = (peak - by_rb[0][0]) / (by_rb[-1][0] - by_rb[0][0])
                table.append(CLAIMS["speed_peak"].row(f"peak at R_b = {peak:g}", place, mode=mode))
    if circular:
        s_rows = {r["rb"]: r["speed"] for r in rows if r["mode"] == "S"}
        ratios = {rb: s_rows[rb] / v for rb, v in circular.items() if rb in s_rows}
        table.append(CLAIMS["faster_than_circular"].row(
            ", ".join(f"R_b={rb:g}: {ratios[rb]:.2f}x" for rb in sorted(ratios)), min(ratios.values(), default=0.0)))
    n_rows = [r for r in rows if r["mode"] == "N" and "asymmetry" in r]
    if n_rows:
        worst = max(n_rows, key=lambda r: r["asymmetry"])
        table.append(CLAIMS["quasi_symmetric"].row(f"largest asymmetry {worst['asymmetry']:.2f} (R_b = "
                                                   f"{worst['rb']:g}); quasi-symmetric below {QUASI_SYMMETRIC}",
                                                   worst["asymmetry"]))
    if convergence:
        with_s = {c["rb"] for c in convergence if c["mode"] == "S"}  # N is measured against the best S run
        near = {m: sum(c["within_5pc"] for c in convergence if c["mode"] == m and c["rb"] in with_s) for m in "SN"}
        runs = {m: sum(c["runs"] for c in convergence if c["mode"] == m and c["rb"] in with_s) for m in "SN"}
        if runs["S"] and runs["N"]:
            table.append(CLAIMS["s_converges"].row(
                f"runs ending within 5 % of the best S run: S {near['S']} / {runs['S']}, N {near['N']} / {runs['N']}",
                near["S"] / runs["S"] - near["N"] / runs["N"]))
    return table


def _agrees(agrees: bool | None) -> str:
    return "no data" if agrees is None else "yes" if agrees else "no"


def markdown(table: Sequence[Mapping]) -> str:
    """A `paper_comparison` table in Markdown."""
    return markdown_table(COLUMNS, [[r["claim"], r["paper"], r["ours"], _agrees(r["agrees"])] for r in table])


class Verdict(enum.Enum):
    """The claims' verdict, in the words the report prints."""

    NO_DATA = "no data"
    ALL_AGREE = "all agree"
    SOME_DIFFER = "some differ"


@dataclass(frozen=True)
class Claims:
    """The paper's statements checked against ours (`paper_comparison`): how many agree, of those with data."""

    agree: int
    total: int  # the claims checked (a claim without data is not counted)
    differ: tuple[str, ...]  # the claims that do not agree

    @property
    def verdict(self) -> Verdict:
        return Verdict.NO_DATA if not self.total else Verdict.ALL_AGREE if self.agree == self.total \
            else Verdict.SOME_DIFFER


def tally(table: Sequence[Mapping]) -> Claims:
    """The `Claims` of a `paper_comparison` table."""
    checked = [c for c in table if c["agrees"] is not None]
    return Claims(sum(bool(c["agrees"]) for c in checked), len(checked),
                  tuple(c["claim"] for c in checked if not c["agrees"]))


def write_table(table: Sequence[Mapping], folder: Path, name: str) -> None:
    """folder/name.csv and folder/name.md."""
    folder = Path(folder)
    write_csv(folder / f"{name}.csv", list(table), COLUMNS)
    write_atomic(folder / f"{name}.md", markdown(table))


def finding(claim: Claim, ours: str, x: float | bool | None, why: str = "", **names: object) -> dict:
    """One statement of the paper checked against our number x, printed as a notebook's conclusion; `why` if it
    differs."""
    row = claim.row(ours, x, **names)
    _say(row, why)
    return row


def findings(table: Sequence[Mapping], *words: str, why: str = "") -> None:
    """Print the claims of a `paper_comparison` table that mention any of `words`, with `why` where they differ."""
    for row in table:
        if any(word in row["claim"] for word in words):
            _say(row, why)


def _say(row: Mapping, why: str) -> None:
    verdict = "no data." if row["agrees"] is None else "agrees." if row["agrees"] else f"differs. {why}".strip()
    print(f"{row['claim']}: paper {row['paper']}; ours {row['ours']}: {verdict}")
