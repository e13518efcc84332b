"""The sweep's convergence table: per (R_b, mode), against the best S run of that R_b."""

import pytest

from biflag.analysis.convergence import per_pair, summary_table


def _rows(rb, mode, finals):
    return [{"rb": str(rb), "mode": mode, "final_best": str(f)} for f in finals]  # as index.csv reads back


def test_each_mode_is_measured_against_the_best_s_run_of_its_rb():
    rows = _rows(5, "N", [0.0100, 0.0096, 0.0095]) + _rows(5, "S", [0.0101, 0.0095, 0.0080, 0.0097])
    rows += _rows(6.5, "N", [0.02, 0.0189, 0.0191])  # no S run at 6.5: N's own best
    table = {(c["rb"], c["mode"]): c for c in per_pair(rows)}
    assert list(table) == [(5.0, "N"), (5.0, "S"), (6.5, "N")]
    s, n, alone = table[5.0, "S"], table[5.0, "N"], table[6.5, "N"]
    assert (s["runs"], s["best_final"], s["median_final"]) == (4, 0.0101, pytest.approx(0.0096))
    assert s["within_5pc"] == 2 and n["within_5pc"] == 2  # 0.95 * 0.0101 = 0.009595 (N's own best: 3 within)
    assert (n["runs"], n["best_final"], n["median_final"]) == (3, 0.01, 0.0096)
    assert alone["within_5pc"] == 2  # 0.95 * 0.02 = 0.019


def test_the_text_table_has_a_line_per_rb_and_mode():
    lines = summary_table(_rows(5, "S", [0.0101, 0.0095]) + _rows(3, "N", [0.004])).splitlines()
    assert len(lines) == 3 and "within 5% of best S" in lines[0]
    assert lines[1].split() == ["3", "N", "1", "0.004000", "0.004000", "1"]
    assert lines[2].split() == ["5", "S", "2", "0.010100", "0.009800", "1"]
