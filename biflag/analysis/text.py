"""The words and numbers every table and sentence is written in: noise levels as temperatures, numbers with their
errors, Markdown tables. One place, so that the report's tables and the studies' answers read alike."""

from __future__ import annotations

import math
from collections.abc import Sequence

from biflag.model.params import Units


def temperature(kT: float) -> str:
    """A noise level as its temperature, with kT in units of f_max R_f: '300 K (kT = 4.1×10⁻⁴)'."""
    return f"{_rounded(Units().kelvin(kT))} K (kT = {scientific(kT)})"


def temperatures(low: float, high: float) -> str:
    """A range of noise levels: '300–9,500 K (kT = 4.1×10⁻⁴–1.3×10⁻²)', one level if both agree."""
    if scientific(low) == scientific(high):
        return temperature(low)
    return (f"{_rounded(Units().kelvin(low))}–{_rounded(Units().kelvin(high))} K"
            f" (kT = {scientific(low)}–{scientific(high)})")


def level(kT: float | None) -> str:
    """A level where a change first shows, "-" where it does not (None)."""
    return "-" if kT is None else temperature(kT)


def _rounded(kelvin: float) -> str:
    """Two significant figures, grouped by thousands: 9,500."""
    return f"{float(f'{kelvin:.2g}'):,.0f}"


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def scientific(x: float, digits: int = 2) -> str:
    """x with `digits` significant figures as m×10ⁿ (no exponent for 1 <= |x| < 10)."""
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    return mantissa if int(exponent) == 0 else f"{mantissa}×10{str(int(exponent)).translate(_SUPERSCRIPT)}"


def pm(x: float, se: float, fmt: str = ".5f") -> str:
    """x ± its standard error, x alone where the error is NaN (one value: no spread)."""
    return f"{x:{fmt}} ± {se:{fmt.lstrip('+')}}" if not math.isnan(se) else f"{x:{fmt}}"


def span(values: Sequence[float], fmt: str) -> str:
    """'low to high' in `fmt`, one value if both print alike."""
    low, high = format(min(values), fmt), format(max(values), fmt)
    return low if low == high else f"{low} to {high}"


def ratio(x: float) -> str:
    """A ratio to two decimals, "-" where it is undefined (NaN)."""
    return "-" if math.isnan(x) else f"{x:.2f}"


def percent(x: float | None) -> str:
    """A fraction in percent, "no stroke" where it is NaN (no stroke to measure), "-" where there is none."""
    return "-" if x is None else "no stroke" if math.isnan(x) else f"{100 * x:.3f} %"


def signed(x: float | None, fmt: str) -> str:
    """A stroke's number in `fmt`, "no stroke" where there is none (None or NaN)."""
    return "no stroke" if x is None or math.isnan(float(x)) else f"{float(x):{fmt}}"


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows]) + "\n"
