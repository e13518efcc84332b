"""Shipping runs into a data folder, loading them back, and the generated reports."""

import json
import math
import shutil
import subprocess
import sys

import pytest

from biflag import reproduction, results, storage
from biflag.analysis import report
from biflag.runfiles import RunSpec
from biflag.storage import MANIFEST, read_csv, read_manifest
from biflag.training import train


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    runs, data = tmp_path_factory.mktemp("runs"), tmp_path_factory.mktemp("data")
    for seed in (0, 1):
        train(RunSpec(rb=5.0, mode="S", seed=seed, generations=40, population=60, steps=3000), runs, progress=False)
    train(RunSpec(rb=5.0, mode="N", seed=0, generations=2, population=20, steps=300), runs, progress=False,
          checkpoint_every=1)
    (runs / "rb5_N_seed0" / "metadata.json").unlink()  # an unfinished run is not shipped
    results.ship(runs, data)
    return data


def test_ship_copies_finished_runs_without_checkpoints(shipped):
    names = sorted(p.name for p in (shipped / "runs").iterdir())
    assert names == ["rb5_S_seed0", "rb5_S_seed1"]
    assert not list(shipped.rglob("*.pkl"))
    assert [r["seed"] for r in read_csv(shipped / "index.csv")] == ["0", "1"]
    assert results.available(shipped) == [(5.0, "S")]


def test_best_run_is_the_one_whose_analysed_genome_scored_highest(shipped):
    best = results.best_run(5.0, "S", shipped)
    assert best.best_record["fitness"] == max(r.best_record["fitness"] for r in results.runs(5.0, "S", shipped))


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


def test_reproduction_report_is_generated_from_the_data(shipped, tmp_path):
    text = reproduction.render(shipped)
    assert "| 5 | S | " in text and "## The paper's statements next to ours" in text
    target = tmp_path / "R.md"
    reproduction.main(target, shipped)
    assert target.read_text() == text


def test_cost_gives_each_version_and_scales_the_timed_sweep():
    index = [{"wall_time_s": "300", "biflag": "0.10.0"}] * 3 + [{"wall_time_s": "120", "biflag": "0.9.0"}] * 2
    text = reproduction.cost(index, None)
    assert text.index("2 with biflag 0.9.0: median 120 s") < text.index("3 with biflag 0.10.0: median 300 s")
    assert "`make sweep-timing`" in text
    paper = {"generations": 2000, "population": 100, "steps": 10_000}
    runs = [{"rb": float(rb), "mode": m, "seed": s, "wall_time_s": 100.0} for rb in range(3, 9) for m in "SN"
            for s in (0, 1)]
    timing = {"biflag": "0.11.0", "elapsed_s": 1800.0, "workers": 2, "threads": 2, "spec": paper, "runs": runs}
    text = reproduction.cost(index, timing, same=23)
    assert "seeds 0, 1 of 12 (R_b, scheme) pairs, 24 runs" in text and "30.0 min" in text
    assert "23 of its 24 runs end with exactly" in text
    assert "at this pace 5.00 h" in text  # 1800 s x 240 / 24 runs
    short = reproduction.cost(index, {**timing, "spec": {**paper, "steps": 3000}}, same=0)
    unstratified = reproduction.cost(index, {**timing, "runs": runs[:-1]}, same=0)
    assert "at this pace" not in short and "at this pace" not in unstratified  # not the paper's sweep: no 240


def test_rewards_section_averages_each_bounds_window_dipoles(tmp_path):
    rows = [{"rb": 8.0, "mode": "S", "reward": "speed-dipole", "dipole_max": -2.0, "seed": s, "window_dipole": w,
             "tapered_dipole": t, "stroke_dipole": p} for s, w, t, p in ((0, -2.1, 1.7, 1.62), (1, -2.3, -2.5, None),
                                                                       (2, -2.5, 1.3, 1.3))]
    storage.write_csv(tmp_path / "rewards_dipole_windows.csv", rows, list(rows[0]))
    text = reproduction.rewards_study(tmp_path)
    assert "| 8 | -2 | 3 | -2.30 | +0.17 | +1.46 | 2 of 2 |" in text  # no stroke in run 1: not in p_bar's mean
    assert "speed-stroke-dipole" not in text and "(`speed-dipole`: the plain mean" in text  # no front table yet
    efficiency = [{"rb": rb, "reward": "efficiency", "window_efficiency": w, "tapered_efficiency": t,
                   "stroke_efficiency": e}
                  for rb, w, t, e in ((4.0, 0.0031, 0.0019, 0.0018), (4.0, 0.0033, 0.0021, 0.0020),
                                      (3.0, 0.002, 0.001, ""))]
    storage.write_csv(tmp_path / "rewards_efficiency_windows.csv", efficiency, list(efficiency[0]))
    text = reproduction.rewards_study(tmp_path)
    assert "| 3 | 1 | 0.200 % | 0.100 % | no stroke |" in text and "| 4 | 2 | 0.320 % | 0.200 % | 0.190 % |" in text
    assert text.index("| 3 | 1 |") < text.index("| 4 | 2 |") < text.index("| 8 | -2 | 3 |")


def _robust_row(kT, fitness, overlapping, locking=0.99, slips=0.0, slips_se=0.0):
    return {"rb": 5.0, "mode": "S", "kT": kT, "realizations": 32, "fitness": fitness, "fitness_se": 1e-4,
            "frequency": 0.03, "frequency_se": 1e-4, "overlapping": overlapping, "overlap_fraction": overlapping / 320,
            "deepest_overlap": overlapping / 100, "locking": locking, "slips_per_stroke": slips,
            "slips_per_stroke_se": slips_se}


def test_noise_section_tables_the_levels_the_paired_gain_and_the_fitted_analytic_policies(tmp_path):
    robust = [_robust_row(0.0, 0.0130, 0), _robust_row(4.14e-4, 0.0128, 0), _robust_row(0.00737, 0.006, 3),
              _robust_row(0.0131, 0.004, 12, 0.3, 0.05, 0.01), _robust_row(0.0233, 0.003, 32, 0.1, 0.2, 0.05)]
    storage.write_csv(tmp_path / "noise_robustness.csv", robust, list(robust[0]))
    text = reproduction.noise_study(tmp_path)
    assert "being retrained on the generalized mobility" in text
    # 300 K: 0.0128 / 0.013; slips from 0.0131 (0.05 > 2 * 0.01); lost there (locking 0.3); halves at 0.00737;
    # gone at 0.0233 (0.003 < 0.25 * 0.013); 0.0131 f_max R_f / k_B = 9488 K
    assert ("| 5 | S | 0.985 +- 0.008 | 0.0131 (9488 K) | 0.0131 (9488 K) | 0.00737 (5338 K) | 0.0233 (16876 K) |"
            " 0.00 / 0.32 |") in text
    # the stop rule's table (data/noise_stop_rule): R_b 5 S touched first at 0.00414, stopped everywhere at 0.0131
    assert "| 5 | S | 0.00414 (2999 K) | 0.0131 (9488 K) | 0.31 | 0.0233 (16876 K) |" in text
    fits = {f"{prefix}_{key}": value for prefix, values in (("fit", (-2.17, 8.4, 1.13, 0.92, 0.81, 0.97)),
                                                            ("quiet_fit", (-5.11, 8.03, 1.43, 0.95, 0.94, 0.99)))
            for key, value in zip(("l_a", "l_b", "c_a", "agreement_f12", "agreement_f13", "agreement_f23"), values)}
    fits |= {"fit_l23_at_l_b": -2.17 + 1.13 * 8.4, "quiet_fit_l23_at_l_b": -5.11 + 1.43 * 8.03}
    trained = [{"rb": 8.0, "mode": "N", "kT": 0.003, "seed": 4, "quiet_seed": 7, "runs": 10, "realizations": 32,
                "trained": 0.0109, "trained_se": 1.2e-4, "quiet": 0.0083, "quiet_se": 5.4e-4, "gain": 0.0026,
                "gain_se": 5.6e-4, "seeds_gain": 0.0019, "seeds_gain_se": 3e-4, "seeds_faster": 7, "seeds_slower": 1,
                "trained_overlapped": 1, "quiet_overlapped": 20, **fits}]
    storage.write_csv(tmp_path / "noise_training.csv", trained, list(trained[0]))
    text = reproduction.noise_study(tmp_path)
    assert ("| 8 | N | 0.003 | 10 | 0.01090 +- 0.00012 (4) | 0.00830 +- 0.00054 (7) | +0.00260 +- 0.00056 | +0.00190"
            " +- 0.00030 | 7 / 1 | 1 / 20 of 32 |") in text
    assert ("| 8 | N | 0.003 | -2.17 (-5.11) | +8.40 (+8.03) | +1.13 (+1.43) | +7.32 (+6.37) | 0.92 (0.95) / 0.81"
            " (0.94) / 0.97 (0.99) |") in text  # -2.17 + 1.13 * 8.4 = 7.322, -5.11 + 1.43 * 8.03 = 6.373
    assert "Yes at R_b = 8 N at kT = 0.003: a typical noise-trained run is faster than its noise-free twin" in text
    one_run = {"runs": 1, "seeds_gain": 0.0026, "seeds_gain_se": float("nan"), "seeds_faster": 1, "seeds_slower": 0}
    trained = [{**trained[0], "kT": 0.01},
               {**trained[0], "seeds_gain": -0.0004, "seeds_gain_se": 0.0003, "gain": 0.0015, "trained": 0.0084,
                "quiet_overlapped": 0},
               {**trained[0], "rb": 5.0, "quiet": -0.001, "gain_se": float("nan"), **one_run},
               {**trained[0], "rb": 5.0, "mode": "S", "seeds_gain": -0.001, "gain": -0.002}]
    storage.write_csv(tmp_path / "noise_training.csv", trained, list(trained[0]))
    text = reproduction.noise_study(tmp_path)
    assert "is faster than the best noise-free twin (+0.00150 +- 0.00056, 1.01 times its fitness)" in text
    assert "A typical noise-trained run is no different (within 2 s.e.) from its twin (-0.00040" in text
    assert "Not measurably at R_b = 8 N at kT = 0.003" in text and "No at R_b = 5 S at kT = 0.003" in text
    assert "Too few runs to tell at R_b = 5 N at kT = 0.003" in text
    assert ("| 5 | N | 0.003 | 1 | 0.01090 +- 0.00012 (4) | -0.00100 +- 0.00054 (7) | +0.00260 +- nan | - | 1 / 0 |"
            in text)
    assert reproduction.noise_answers([]) == []
    old = [{k: v for k, v in trained[1].items() if k != "trained_overlapped"}]
    storage.write_csv(tmp_path / "noise_training.csv", old, list(old[0]))
    assert "has no trained_overlapped; run `make paper`" in reproduction.noise_study(tmp_path)  # an older notebook's


def test_rewards_section_answers_both_questions_in_words(tmp_path):
    efficiency = [{"rb": rb, "mode": "S", "reward": "stroke-efficiency", "runs": 10, "efficiency": e,
                   "speed_trained_efficiency": 0.0024, "analytic_efficiency": a, "speed": 0.0117,
                   "speed_trained_speed": 0.0130, "frequency": 0.0183, "speed_trained_frequency": 0.0200,
                   "power_ratio": 0.57, "dipole_mean": 4.9}
                  for rb, e, a in ((4.0, 0.0021, 0.0022), (5.0, 0.0028, 0.0026))]
    storage.write_csv(tmp_path / "rewards_efficiency.csv", efficiency, list(efficiency[0]))
    front = [{"rb": 5.0, "reward": "speed-stroke-dipole", "dipole_max": x, "dipole_mean": p, "speed": v,
              "analytic_dipole_mean": "", "analytic_speed": "", "pusher_speed": 0.013, "pusher_dipole_mean": 5.16}
             for x, p, v in ((3.0, 2.9, 0.0127), (-1.0, -1.01, 0.0104), (-2.0, -2.0, 0.0096))]
    storage.write_csv(tmp_path / "rewards_dipole_front.csv", front, list(front[0]))
    text = reproduction.rewards_study(tmp_path)
    assert "| 4 | S | 10 | 0.210 % | 0.240 % | 0.220 % | 0.01170 | 0.01300 | 0.0183 | 0.0200 | 0.570 | +4.90 |" in text
    assert "- R_b = 4: the network trained for efficiency reaches 0.210 %, below the analytic optimum's 0.220 %" in text
    assert "- R_b = 5: the network trained for efficiency reaches 0.280 %, above the analytic optimum's 0.260 %" in text
    assert "The most efficient stroke: 0.280 % (R_b = 5, S)" in text
    assert ("- R_b = 5: the model swims forward as a puller; the fastest, p_bar = -1.01 (bound X = -1), at 0.01040,"
            " 0.80 of the speed-trained pusher's 0.01300 (p_bar +5.16); under the tightest bound, X = -2: p_bar ="
            " -2.00 at 0.00960 (0.74).") in text
    assert "| 5 | -1 | -1.01 | 0.01040 | no stroke | no stroke |" in text
    efficiency += [{**efficiency[1], "mode": "N", "analytic_efficiency": ""},  # not optimised for N: "-"
                   {**efficiency[1], "rb": 6.0, "analytic_efficiency": float("nan")}]  # optimised, no stroke
    storage.write_csv(tmp_path / "rewards_efficiency.csv", efficiency, list(efficiency[0]))
    for row in front:
        del row["pusher_speed"]
    storage.write_csv(tmp_path / "rewards_dipole_front.csv", front, list(front[0]))
    text = reproduction.rewards_study(tmp_path)
    assert "| 5 | N | 10 | 0.280 % | 0.240 % | - |" in text and "| 6 | S | 10 | 0.280 % | 0.240 % | no stroke |" in text
    assert ("- R_b = 5: the model swims forward as a puller; the fastest, p_bar = -1.01 (bound X = -1), at 0.01040;"
            in text)
    assert "nan" not in text


def test_publish_copies_the_figures_the_notebooks_drew_and_removes_nothing(tmp_path):
    source, target = tmp_path / "figures", tmp_path / "published"
    source.mkdir()
    target.mkdir()
    (source / "fig_rewards_windows.png").write_bytes(b"new")
    (target / "fig1_model.png").write_bytes(b"committed")  # not drawn this time (make paper not run): kept
    assert reproduction.publish(source, target) == ["fig_rewards_windows"]
    assert (target / "fig_rewards_windows.png").read_bytes() == b"new"
    assert (target / "fig1_model.png").read_bytes() == b"committed"


def test_reproduced_counts_runs_that_end_exactly_as_shipped(shipped):
    rows = [{"rb": 5.0, "mode": "S", "seed": run.spec.seed, "best_fitness": run.best_record["fitness"],
             "final_best": run.final_record["fitness"]} for run in results.runs(5.0, "S", shipped)]
    assert reproduction.reproduced(rows, shipped) == 2
    rows[1]["final_best"] = math.nextafter(rows[1]["final_best"], 1.0)  # one ulp off
    assert reproduction.reproduced(rows, shipped) == 1


def test_importing_results_does_not_load_dask_or_training():
    code = "import sys, biflag.results; print(sorted(m for m in ('dask', 'distributed', 'biflag.training', " \
           "'biflag.sweep') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.fixture
def copy(shipped, tmp_path):
    """A copy of the shipped data folder to tamper with."""
    return shutil.copytree(shipped, tmp_path / "data")


def test_ship_writes_a_manifest_of_every_file(shipped):
    listed = read_manifest(shipped)
    assert sorted(listed) == sorted(p.relative_to(shipped).as_posix() for p in shipped.rglob("*")
                                    if p.is_file() and p.name != MANIFEST)
    results.verify(shipped)


@pytest.mark.parametrize("damage", ["weight", "cut history", "config", "spec"])
def test_a_changed_shipped_file_is_refused_naming_it(copy, damage):
    folder = copy / "runs" / "rb5_S_seed1"
    if damage == "weight":
        path = folder / "best_genome.json"
        record = json.loads(path.read_text())
        record["connections"][0]["weight"] += 0.01
        path.write_text(json.dumps(record))
    elif damage == "cut history":
        path = folder / "history.csv"
        path.write_text("".join(path.read_text().splitlines(keepends=True)[:20]))
    else:
        path = folder / f"{damage}.ini" if damage == "config" else folder / "spec.json"
        path.write_text(path.read_text() + "\n")
    with pytest.raises(results.TamperedData, match=f"{path}: changed since it was shipped"):
        for run in results.runs(5.0, "S", copy):
            run.best_record, run.history, run.policy()
    with pytest.raises(results.TamperedData, match=str(path)):
        results.verify(copy)


def test_the_index_is_checked_against_the_run_folders(copy):
    shutil.rmtree(copy / "runs" / "rb5_S_seed0")
    with pytest.raises(results.TamperedData, match="rb5_S_seed0/.*shipped, but missing"):
        results.available(copy)
    shutil.copytree(copy / "runs" / "rb5_S_seed1", copy / "runs" / "rb5_S_seed0")
    results.index(copy)
    shutil.copytree(copy / "runs" / "rb5_S_seed1", copy / "runs" / "rb5_S_seed7")
    with pytest.raises(results.TamperedData, match="rb5_S_seed7: not shipped"):
        results.runs(5.0, "S", copy)


def test_a_deliberate_reship_rewrites_the_manifest(copy):
    (copy / MANIFEST).unlink()
    with pytest.raises(results.TamperedData, match="MANIFEST.sha256: missing"):
        results.runs(5.0, "S", copy)
    storage.write_manifest(copy)
    assert len(results.runs(5.0, "S", copy)) == 2


def test_a_garbled_manifest_is_named(copy):
    (copy / MANIFEST).write_text("not a checksum line\n")
    with pytest.raises(ValueError, match="MANIFEST.sha256, line 1: not a sha256sum line"):
        results.available(copy)


def test_runs_of_several_reward_arguments_share_seeds_and_come_sorted_by_seed():
    study = results.DATA / "rewards"
    found = results.runs(5.0, "S", study, reward="speed-dipole")
    seeds = [r.spec.seed for r in found]
    assert len(seeds) > len(set(seeds)) and seeds == sorted(seeds)  # several bounds X per seed
