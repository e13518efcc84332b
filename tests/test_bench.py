"""The benchmark's plumbing: which figures it reports, how they are derived, and its command line (not timings)."""

import cProfile
import json

import numpy as np
import pytest

from biflag import bench
from biflag.model.kernel import population_integrals
from biflag.model.params import Params
from biflag.model.policies import sign_policy


def test_run_bench_reports_every_figure():
    report = bench.run_bench(kernel_steps=200, reference_steps=5, repeats=1)
    for key in ("kernel_ns_per_step", "thermal_ns_per_step", "reference_ns_per_step", "generation_seconds",
                "policy_map_seconds", "random_network_ns_per_step", "sign_policy_ns_per_step", "sensed_ns_per_step"):
        assert report[key] > 0, key
    assert report["ratio"] == report["reference_ns_per_step"] / report["kernel_ns_per_step"]
    assert report["thermal_ratio"] == report["thermal_ns_per_step"] / report["kernel_ns_per_step"]
    assert report["sensed_ratio"] == report["sensed_ns_per_step"] / report["kernel_ns_per_step"]
    assert report["kernel_networks"] == "trained (data/)"
    text = bench.format_report(report)
    assert f"{report['kernel_ns_per_step']:8.1f} ns per swimmer-step" in text
    assert f"{report['thermal_ratio']:8.2f} (goal: at most 2.5" in text
    assert f"{report['sensed_ratio']:8.2f} (goal: at most 1.3" in text


def test_the_sensed_networks_are_the_same_networks_reading_the_sensor(evolved, rng):
    """Their forces at sensed inputs (0, 0) are the unsensed network's; at others most differ."""
    from biflag.model.policies import compile_genome, forces_at

    genomes, config = evolved["N"]
    seen = []
    for genome in genomes[:10]:
        plain, sensed = compile_genome(genome, config, "N"), bench.sensed_policy(genome, "N")
        lengths = rng.uniform(4, 20, size=(5, 3))
        unseen = forces_at(sensed, 10.0, np.hstack([lengths, np.zeros((5, 2))]))
        np.testing.assert_allclose(unseen, forces_at(plain, 10.0, lengths), rtol=0, atol=1e-12)
        seen.append(np.any(forces_at(sensed, 10.0, np.hstack([lengths, np.ones((5, 2))])) != unseen))
    assert sum(seen) >= 5  # (an output saturated at every sample stays put)


@pytest.mark.parametrize("ratio, verdict", [(2.49, ", met)"), (2.51, ", NOT met)")])
def test_the_noise_ratio_goal_is_reported_not_asserted(ratio, verdict):
    report = {**_report(), "thermal_ns_per_step": 30.0 * ratio, "thermal_ratio": ratio}
    assert f"noisy / noise-free      :     {ratio:.2f} (goal: at most 2.5{verdict}" in bench.format_report(report)


@pytest.mark.parametrize("ratio, verdict", [(1.29, ", met)"), (1.31, ", NOT met)")])
def test_the_sensing_ratio_goal_is_reported_not_asserted(ratio, verdict):
    report = {**_report(), "sensed_ns_per_step": 30.0 * ratio, "sensed_ratio": ratio}
    assert f"sensed / unsensed       :     {ratio:.2f} (goal: at most 1.3{verdict}" in bench.format_report(report)


def _report() -> dict:
    """A report of made-up figures, to format."""
    return {"kernel_ns_per_step": 30.0, "kernel_networks": "trained (data/)", "thermal_ns_per_step": 60.0,
            "thermal_ratio": 2.0, "thermal_ratio_goal": bench.THERMAL_RATIO_GOAL, "sensed_ns_per_step": 33.0,
            "sensed_ratio": 1.1, "sensed_ratio_goal": bench.SENSED_RATIO_GOAL,
              "random_network_ns_per_step": 40.0, "mean_hidden_nodes_random": 1.5, "sign_policy_ns_per_step": 20.0,
              "reference_ns_per_step": 1e5, "ratio": 1e5 / 30, "generation_threads": 2, "generation_seconds": 0.02,
              "policy_map_seconds": 0.01}


def test_the_evaluation_is_read_from_the_profile():
    params = Params(R_b=5.0)
    profile = cProfile.Profile()
    profile.runcall(population_integrals, [sign_policy(-5.0, 8.0, 1.5)] * 2, params, params.initial_positions(), 50)
    assert bench._evaluation_seconds(profile) > 0
    idle = cProfile.Profile()
    idle.runcall(sum, [1, 2])
    with pytest.raises(LookupError, match="never called model.population_integrals"):
        bench._evaluation_seconds(idle)


def test_training_costs_from_the_command_line(capsys):
    assert bench.main(["--training", "--generations", "3", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["training_generations"] == 3
    assert report["fast_equals_stock"] is True
    for run in ("fast", "stock", "thermal"):
        assert report[f"{run}_run_seconds"] > 0
        assert report[f"{run}_evaluation_ms"] > 0
        evaluation = report[f"{run}_evaluation_ms"] * 3 / 1e3
        assert report[f"{run}_outside_ms"] == pytest.approx((report[f"{run}_run_seconds"] - evaluation) / 3 * 1e3)
        assert report[f"{run}_evaluation_ns_per_step"] == pytest.approx(evaluation / (3 * 100 * 10_000) * 1e9)
    assert report["stock_evaluation_ms"] == report["fast_evaluation_ms"]  # the same populations, the same calls
    assert "same run: True" in bench.format_training(report)


@pytest.mark.parametrize("argv", [["--generations", "5"], ["--training", "--generations", "1"]])
def test_the_command_line_refuses_what_it_cannot_do(argv):
    with pytest.raises(SystemExit) as exit_:
        bench.main(argv)
    assert exit_.value.code == 2
