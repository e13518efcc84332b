"""Representatives of noise-trained runs: the choice sees none of the comparison's realizations, the representative
is the best-scoring candidate, the gains are paired, and the bootstrap intervals cover at their stated level."""

import numpy as np
import pytest

from biflag.analysis import noise, representatives
from biflag.analysis.representatives import CHOOSE_FIRST, COMPARE_FIRST, Group, Interval, compare
from biflag.data import results

GROUP = Group(5.0, "S", 0.01, 1)


def _fake_head_to_head(calls: list):
    """A head_to_head that records the realizations it is asked for and scores each contender by a fixed rule:
    seed / 1000, plus 0.5 for a last-generation best, plus the realization's index / 10^6."""

    def head_to_head(contenders, params, realizations, steps=None, first=0, pos0=None):
        calls.append((first, realizations, list(contenders)))
        r = np.arange(first, first + realizations) / 1e6
        return {k: noise.Contest(k[1] / 1000 + 0.5 * (k[-1] == "final" if len(k) == 3 else 0) + r,
                                 np.zeros(realizations, bool)) for k in contenders}

    return head_to_head


def test_the_choice_uses_no_realization_of_the_comparison_nor_of_the_other_studies(monkeypatch):
    calls = []
    monkeypatch.setattr(noise, "head_to_head", _fake_head_to_head(calls))
    samples = representatives.measure(GROUP, results.DATA / "noise", choose=64, compare=256)
    (choose_first, choose_n, offered), (compare_first, compare_n, compared) = calls
    chosen = set(range(choose_first, choose_first + choose_n))
    compared_realizations = set(range(compare_first, compare_first + compare_n))
    assert (choose_first, compare_first) == (CHOOSE_FIRST, COMPARE_FIRST) and len(chosen) == 64
    assert not chosen & compared_realizations
    others = set(range(2 * 32)) | set(range(noise.SELECTION_REALIZATIONS, noise.SELECTION_REALIZATIONS + 64))
    assert not (chosen | compared_realizations) & others
    # every run offers its best and its final genome; each run's representative is the better-scoring one (final,
    # by the fake's rule) and only the representatives are compared
    assert {k[2] for k in offered} == {"best", "final"} and len(offered) == 2 * 2 * len(samples["trained"])
    assert all(v["representative"] == "final" for side in ("trained", "quiet") for v in samples[side].values())
    assert sorted(compared) == sorted({k[:2] for k in offered})


def _samples(trained: dict[int, np.ndarray], quiet: dict[int, np.ndarray], choice: dict | None = None) -> dict:
    choice = choice or {}
    def side(fits, name):
        return {str(s): {"choice": {"best": choice.get((name, s), f.mean())}, "representative": "best",
                         "fitness": list(f)} for s, f in fits.items()}
    return {"rb": 5.0, "mode": "S", "kT": 0.01, "realizations": 1, "choose": 64, "compare": len(trained[0]),
            "trained": side(trained, "trained"), "quiet": side(quiet, "quiet")}


def test_the_typical_gain_is_the_mean_over_seeds_of_the_paired_gains_and_its_sign_needs_the_whole_interval():
    rng = np.random.default_rng(1)
    common = {s: rng.normal(0.01, 0.002, 256) for s in range(10)}  # each seed's realizations, shared by the pair
    faster = compare(_samples({s: f + 1e-3 for s, f in common.items()}, common))
    assert faster.typical.mean == pytest.approx(1e-3, abs=1e-12) and faster.typical.sign == 1
    same = compare(_samples({s: f + rng.normal(0, 1e-3) for s, f in common.items()}, common))
    assert same.typical.low < same.typical.mean < same.typical.high
    slower = compare(_samples({s: f - 1e-3 for s, f in common.items()}, common))
    assert slower.typical.sign == -1 and slower.worst[0] == pytest.approx(min(common[slower.best_seeds[0]]) - 1e-3)


def test_the_best_is_picked_by_the_choosing_mean_and_ranked_by_the_comparing_one():
    fits = {s: np.full(8, 0.01 + s * 1e-4) for s in range(5)}  # seed 4 truly best
    lucky = {("quiet", 1): 1.0, ("trained", 2): 1.0}  # seeds whose choosing mean was a lucky draw
    c = compare(_samples(fits, fits, lucky))
    assert c.best_seeds == (2, 1) and c.best_rank == 4
    assert c.best.mean == pytest.approx(1e-4)


def test_a_bootstrap_interval_covers_the_true_mean_at_its_confidence_level():
    """200 samples of 50 normal values: the number of 95 % intervals that cover the mean is binomial(200, p); the
    percentile bootstrap at n = 50 covers about 0.94 (it under-covers by about 1/n). Three binomial standard errors
    (3 x sqrt(0.95 x 0.05 / 200) = 0.046) either side of 0.95 bound it."""
    rng = np.random.default_rng(7)
    covered = sum(i.low <= 0 <= i.high for i in (Interval.of(rng.normal(0, 1, 50)) for _ in range(200)))
    assert 0.95 - 0.046 <= covered / 200 <= 0.95 + 0.046


def test_a_run_that_ships_its_last_bests_offers_each_of_their_genomes_once(tmp_path):
    """A run trained since the last bests are kept offers them beside its best and its final genome, each distinct
    genome once (consecutive generations often share their best); an older run offers its best and final only."""
    from biflag.data.results import LAST_BESTS
    from biflag.storage import genome_from_dict
    from biflag.training.runfiles import RunSpec
    from biflag.training.trainer import train

    spec = RunSpec(rb=5.0, mode="S", seed=1, population=20, steps=200, generations=LAST_BESTS + 5)
    train(spec, tmp_path / "runs", progress=False)
    results.ship(tmp_path / "runs", tmp_path / "data")
    run = results.Run(tmp_path / "data" / "runs" / spec.name)
    offered = representatives.candidates(run)
    def genome(record: dict) -> str:
        g = genome_from_dict(record)
        return str(sorted((k, c.weight, c.enabled) for k, c in g.connections.items())) + str(sorted(
            (k, n.bias, n.response) for k, n in g.nodes.items()))

    kept = {genome(run.best_record), genome(run.final_record)}
    extra = {genome(r) for r in run.last_bests()} - kept
    assert {"best", "final"} <= set(offered) and len(offered) == 2 + len(extra) > 2
    assert all(name[3:].isdigit() and int(name[3:]) >= spec.generations - LAST_BESTS
               for name in set(offered) - {"best", "final"})
    assert set(representatives.candidates(run, last_bests=False)) == {"best", "final"}  # a group with an older run
    old = next(iter(results.runs(5.0, "S", results.DATA / "noise", kT=0.01)))
    assert old.last_bests() is None and set(representatives.candidates(old)) == {"best", "final"}
