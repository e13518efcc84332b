
from biflag.bench import format_report, run_bench


def test_bench_reports_the_promised_figures():
    report = run_bench(kernel_steps=200, reference_steps=5, repeats=1, training_generations=4)
    for key in ("kernel_ns_per_step", "thermal_ns_per_step", "reference_ns_per_step", "ratio", "generation_seconds",
                "policy_map_seconds"):
        assert report[key] > 0
    assert report["ratio"] == report["reference_ns_per_step"] / report["kernel_ns_per_step"]
    assert report["reference_ns_per_step"] > 10 * report["kernel_ns_per_step"]
    assert report["fast_equals_stock"] is True
    assert "ns per swimmer-step" in format_report(report)
