"""REPRODUCTION.md (`biflag.figures.reproduction`): its answers first, its sections, its cache of CMA-ES optima, its
CLI."""

import math
import re
import subprocess
import sys
from types import SimpleNamespace

import pytest
from test_answers import sample_noise, sample_rewards

from biflag.analysis import answers, cache, policy_maps
from biflag.data import results
from biflag.figures import reproduction

ANSWER_WORDS = 300  # one screen (issue 24)
SENTENCE_CHARS = 200


def _fake_cma(monkeypatch: pytest.MonkeyPatch) -> list:
    """optimise_analytic replaced by one that returns its start at once; the calls it had, growing."""
    calls = []

    def optimise(params, start, evaluations, **_):
        calls.append((params.R_b, tuple(start), evaluations))
        return SimpleNamespace(l_a=start[0], l_b=start[1], c_a=start[2], speed=0.01)

    monkeypatch.setattr(policy_maps, "optimise_analytic", optimise)
    return calls


@pytest.fixture
def fake_cma(monkeypatch):
    return _fake_cma(monkeypatch)


def _tables(folder):
    """A notebooks' output folder with both studies' answers cached (noise-trained runs not yet shipped)."""
    cache.write(folder, sample_noise(trained=False))
    cache.write(folder, sample_rewards())
    return folder


@pytest.fixture
def tables(tmp_path):
    return _tables(tmp_path / "figures")


@pytest.fixture(scope="module")
def text(shipped, tmp_path_factory):
    """The report of `shipped` with the sample studies (rendered once: each render simulates every best run)."""
    with pytest.MonkeyPatch.context() as monkeypatch:
        _fake_cma(monkeypatch)
        return reproduction.render(shipped, _tables(tmp_path_factory.mktemp("figures")),
                                   tmp_path_factory.mktemp("cache"))


def _section(text: str, heading: str) -> str:
    return text.split(f"## {heading}\n", 1)[1].split("\n## ", 1)[0]


def _sentences(text: str) -> list[str]:
    """The generated prose: every line but tables, headings and pictures, split at sentence ends."""
    prose = [line for line in text.splitlines() if line.strip() and not line.startswith(("|", "#", "!["))]
    return [s for line in prose for s in re.split(r"(?<=[.!?])\s+", line)]


def test_the_report_opens_with_its_answers_in_one_screen(text):
    assert text.index("## Answers") < text.index("## The best run of each body size and scheme")
    opening = _section(text, "Answers")
    assert len(opening.split()) <= ANSWER_WORDS
    assert "[table](#the-papers-statements-next-to-ours)" in opening
    assert answers.NOT_TRAINED in opening  # the sample study has no noise-trained runs: the answer says so
    assert "300 K (kT = 4.1×10⁻⁴)" in opening and "at R_b = 5, p̄ = -1.01 at 0.80 of the pusher's speed" in opening


def test_no_generated_sentence_is_longer_than_200_characters(text):
    long = [s for s in _sentences(text) if len(s) > SENTENCE_CHARS]
    assert not long, long


def test_the_report_tables_each_run_and_the_studies(text):
    assert "| 5 | S | " in text and "## The paper's statements next to ours" in text
    noise = _section(text, "Beyond the paper: thermal noise")
    # 5 S: halves at 0.00737, slips and synchrony lost at 0.0131, gone at 0.0233 (sample_noise)
    assert ("| 5 | S | 0.985 ± 0.008 | 9,500 K (kT = 1.3×10⁻²) | 9,500 K (kT = 1.3×10⁻²) | 5,300 K (kT = 7.4×10⁻³) |"
            " 17,000 K (kT = 2.3×10⁻²) |") in noise
    # the stop rule's table (data/noise_stop_rule): R_b 5 S touched first at 0.00414, stopped everywhere at 0.0131,
    # where the sample keeps 0.004 / 0.013 = 0.31 of its fitness
    assert "| 5 | S | 3,000 K (kT = 4.1×10⁻³) | 9,500 K (kT = 1.3×10⁻²) | 0.31 | 17,000 K (kT = 2.3×10⁻²) |" in noise
    assert "### Thermal noise: trained under noise" not in noise  # no noise-trained runs: no figure
    rewards = _section(text, "Beyond the paper: other rewards")
    assert "| 8 | -2 | 3 | -2.30 | +0.17 | +1.46 | 2 of 2 | gamed |" in rewards
    assert "| 5 | S | 10 | 0.298 % | 0.243 % | 0.260 % | 0.75 | 0.77 | 0.355 | +3.85 | above |" in rewards
    assert "### Other rewards: efficiency" in rewards and "### Other rewards: pusher or puller" in rewards


def test_the_noise_training_renders_when_trained(tables, tmp_path):
    cache.write(tables, sample_noise())
    text = reproduction.noise_study(tables)
    assert ("| 8 | N | 2,200 K (kT = 3.0×10⁻³) | 10 | 0.01090 ± 0.00012 (4) | 0.00830 ± 0.00054 (7) | 1.31 |"
            " +0.00260 ± 0.00056 | +0.00190 ± 0.00030 | 7 / 1 | 1 / 20 of 32 | faster |") in text
    assert "### Thermal noise: trained under noise" in text
    # then and now (data/noise_stop_rule beside the sample): where the sample trained (8 N at 0.01: 0.0095 / 0.0029)
    # and where it did not (5 S at 0.01)
    assert "| 8 | N | 7,200 K (kT = 1.0×10⁻²) | 3.69 | faster | 3.28 | faster |" in text
    assert "| 5 | S | 7,200 K (kT = 1.0×10⁻²) | 2.12 | faster | not trained | not trained |" in text
    # the stop rule's level 0.000414 is the sample's ROOM_KT (4.1419e-4) to the levels' 3 digits: the same row
    assert "| 8 | N | 300 K (kT = 4.1×10⁻⁴) | 1.00 | slower | 1.31 | same |" in text


def test_a_stale_cache_is_named_in_its_section(tables):
    (tables / "answers_noise.json").write_text('{"biflag": "0.0.1", "study": "noise", "rows": {}}')
    text = reproduction.noise_study(tables)
    assert "written by biflag 0.0.1" in text and "make paper" in text and len(text.splitlines()) == 1


def test_main_writes_what_render_gives_and_publishes_beside_its_target(shipped, tables, tmp_path, fake_cma):
    target, cache = tmp_path / "R.md", tmp_path / "cache"
    (tables / "fig_rewards_windows.png").write_bytes(b"drawn")
    assert reproduction.main([str(target), str(shipped), "--figures", str(tables), "--cache", str(cache)]) == 0
    assert target.read_text() == reproduction.render(shipped, tables, cache)
    assert (tmp_path / "docs" / "figures" / "fig_rewards_windows.png").read_bytes() == b"drawn"
    assert (reproduction.PUBLISHED / "fig_rewards_windows.png").read_bytes() != b"drawn"  # the repository's: untouched
    assert len(fake_cma) == 1  # R_b = 5 once: the second time from the cache


def test_a_missing_data_folder_is_one_line_naming_it(tmp_path):
    missing = tmp_path / "nonexistent"
    out = subprocess.run([sys.executable, "-m", "biflag.figures.reproduction", str(tmp_path / "R.md"), str(missing)],
                         capture_output=True, text=True)
    assert out.returncode == 1 and out.stderr.count("\n") == 1
    assert str(missing) in out.stderr and "no such folder" in out.stderr and "tamper" not in out.stderr
    assert not (tmp_path / "R.md").exists()


def test_cost_gives_each_version_and_scales_the_timed_sweep():
    index = [{"wall_time_s": "300", "biflag": "0.10.0"}] * 3 + [{"wall_time_s": "120", "biflag": "0.9.0"}] * 2
    text = reproduction.cost(index, None)
    assert text.index("2 runs with biflag 0.9.0: median 120 s") < text.index("3 runs with biflag 0.10.0: median 300 s")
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


def test_publish_copies_the_figures_the_notebooks_drew_and_the_report_shows_and_removes_nothing(tmp_path):
    source, target = _tables(tmp_path / "figures"), tmp_path / "published"  # no noise-trained runs in its answers
    target.mkdir()
    (source / "fig_rewards_windows.png").write_bytes(b"new")
    (source / "fig_noise_training.png").write_bytes(b"left over")  # drawn when data/noise had runs: not shown now
    (target / "fig1_model.png").write_bytes(b"committed")  # not drawn this time (make paper not run): kept
    assert reproduction.publish(source, target) == ["fig_rewards_windows"]
    assert not (target / "fig_noise_training.png").exists()
    cache.write(source, sample_noise())  # now with noise-trained runs: shown, so published
    assert "fig_noise_training" in reproduction.publish(source, target)
    assert (target / "fig_rewards_windows.png").read_bytes() == b"new"
    assert (target / "fig1_model.png").read_bytes() == b"committed"


def test_a_figure_drawn_for_the_first_time_is_linked_on_the_first_run(tmp_path):
    name = "fig_drawn_now"  # not in the committed docs/figures: `publish` copies it there after `render`
    assert not (reproduction.PUBLISHED / f"{name}.png").exists()
    assert reproduction._picture(name, "Now", tmp_path) == f"(`{name}.png` is not drawn yet: run `make paper`)"
    (tmp_path / f"{name}.png").write_bytes(b"drawn")
    assert reproduction._picture(name, "Now", tmp_path) == f"![Now](docs/figures/{name}.png)"


def test_reproduced_counts_runs_that_end_exactly_as_shipped(shipped):
    rows = [{"rb": 5.0, "mode": "S", "seed": run.spec.seed, "best_fitness": run.best_record["fitness"],
             "final_best": run.final_record["fitness"]} for run in results.runs(5.0, "S", shipped)]
    assert reproduction.reproduced(rows, shipped) == 2
    rows[1]["final_best"] = math.nextafter(rows[1]["final_best"], 1.0)  # one ulp off
    assert reproduction.reproduced(rows, shipped) == 1
