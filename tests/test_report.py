"""The paper's stated numbers checked against ours (`analysis.report`)."""

from biflag.analysis import report


def test_paper_comparison_flags_agreement():
    rows = [{"rb": rb, "mode": "S", "frequency": 0.021, "speed": s, "efficiency": 0.002, "dipole_mean": d}
            for rb, s, d in ((4.0, 0.010, 1.0), (5.0, 0.011, 2.0), (6.0, 0.009, -0.5))]
    table = {r["claim"]: r["agrees"] for r in report.paper_comparison(rows, {5.0: 0.02})}
    assert table["stroke frequency at R_b = 5 (S)"] and table["swimming speed at R_b = 5 (S)"]
    assert not table["stroke-averaged dipole p_bar > 0 (pusher) for all R_b"]
    assert table["speed peaks at intermediate R_b (S)"]
    assert not table["RL (S) faster than the circular stroke for all R_b"]
    assert "no data" in report.markdown(report.paper_comparison(rows[:1]))


def test_symmetry_and_convergence_claims_can_fail():
    rows = [{"rb": 5.0, "mode": "N", "frequency": 0.02, "speed": 0.011, "efficiency": 0.002, "dipole_mean": 1.0,
             "asymmetry": a} for a in (0.05, 0.1)]
    runs = [{"rb": 5.0, "mode": m, "runs": 10, "within_5pc": k} for m, k in (("S", 9), ("N", 6))]
    table = {r["claim"]: r["agrees"] for r in report.paper_comparison(rows, None, runs)}
    assert table["N swimmers beat quasi-symmetrically"] and table["S converges more reliably than N"]
    rows[1]["asymmetry"] = 0.4
    runs[1]["within_5pc"] = 10
    table = {r["claim"]: r["agrees"] for r in report.paper_comparison(rows, None, runs)}
    assert not table["N swimmers beat quasi-symmetrically"] and not table["S converges more reliably than N"]


def test_a_claim_without_data_is_counted_neither_agreeing_nor_differing():
    """With only S runs, the N claims at R_b = 5 have no data: the answer counts the checked claims only."""
    rows = [{"rb": 5.0, "mode": "S", "frequency": 0.021, "speed": 0.011, "efficiency": 0.002, "dipole_mean": 2.0}]
    table = report.paper_comparison(rows)
    unchecked = [r["claim"] for r in table if r["agrees"] is None]
    assert unchecked == ["stroke frequency at R_b = 5 (N)", "swimming speed at R_b = 5 (N)"]
    assert "| no data | no data |" in report.markdown(table)
    claims = report.tally(table)
    assert (claims.agree, claims.total, claims.differ, claims.verdict) == (4, 4, (), report.Verdict.ALL_AGREE)
    assert report.tally(report.paper_comparison([])).verdict.value == "no data"


def test_a_claim_agrees_strictly_inside_its_band_and_a_comparison_row_reads_it():
    speed = report.CLAIMS["speed"]
    assert speed.agrees(11.0) and not speed.agrees(speed.high) and not speed.agrees(speed.low - 1)
    assert speed.row("8.5 um/s", 8.5, mode="N") == {"claim": "swimming speed at R_b = 5 (N)", "paper": "~11 um/s",
                                                     "ours": "8.5 um/s", "agrees": True}
    assert speed.row("no data", None, mode="N")["agrees"] is None


def test_the_comparison_moves_with_the_table(monkeypatch):
    """Every threshold of the comparison is the table's: narrow a band and the same numbers stop agreeing."""
    rows = [{"rb": 5.0, "mode": m, "frequency": 0.021, "speed": 0.011, "efficiency": 0.002, "dipole_mean": 2.0}
            for m in ("S", "N")]
    before = {r["claim"]: r["agrees"] for r in report.paper_comparison(rows)}
    assert before["swimming speed at R_b = 5 (S)"] and before["efficiency, largest over R_b and modes"]
    monkeypatch.setitem(report.CLAIMS, "speed", report.Claim("swimming speed at R_b = 5 ({mode})", "~11 um/s", 12, 14))
    monkeypatch.setitem(report.CLAIMS, "efficiency", report.Claim("efficiency, largest over R_b and modes", "~",
                                                                  0.25, 0.45))
    after = {r["claim"]: r["agrees"] for r in report.paper_comparison(rows)}
    assert not after["swimming speed at R_b = 5 (S)"] and not after["efficiency, largest over R_b and modes"]


def test_no_notebook_types_a_claim_or_its_threshold():
    """Every finding a notebook prints names a claim of the table (`report.CLAIMS[...]`), never its words."""
    import json
    import re
    from pathlib import Path

    for path in sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb")):
        for cell in json.loads(path.read_text())["cells"]:
            source = "".join(cell["source"])
            if cell["cell_type"] == "code":
                assert not re.search(r"report\.finding\(\s*f?[\"']", source), f"{path.name} types a claim's words"
                assert not re.search(r"\d\s*<=?\s*\w+\s*<=?\s*\d", source), f"{path.name} types a band"
