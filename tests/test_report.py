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
    from biflag.analysis import answers

    rows = [{"rb": 5.0, "mode": "S", "frequency": 0.021, "speed": 0.011, "efficiency": 0.002, "dipole_mean": 2.0}]
    table = report.paper_comparison(rows)
    unchecked = [r["claim"] for r in table if r["agrees"] is None]
    assert unchecked == ["stroke frequency at R_b = 5 (N)", "swimming speed at R_b = 5 (N)"]
    assert "| no data | no data |" in report.markdown(table)
    claims = answers.Claims.of(table)
    assert (claims.agree, claims.total, claims.differ, claims.verdict) == (4, 4, (), "all agree")
    assert answers.Claims.of(report.paper_comparison([])).verdict == "no data"
