"""Noise-trained runs against their noise-free twins, each run represented by a policy that is not its luckiest
draw (issue 33.2), compared on realizations of their own.

A run's recorded best genome is the maximum over thousands of one-draw scores: under noise it is
credited with the luck of its draw (the winner's curse). So each run offers its candidates (the
genomes its folder ships: the best, the last generation's best, and the bests of its last 50
generations where every noise-trained run of its group ships them, each genome once), each
candidate swims in CHOOSE held-out realizations, and the run's representative is the candidate
with the best mean. The representatives then swim in COMPARE further realizations, common to
all of them (paired), from which the gains and their bootstrap intervals are drawn. The two
sets of realizations are disjoint from each other and from every other study's
(`noise.head_to_head`'s stream: `noise_training` uses 0 .. 63, `noise.selection_noise` 10 000
on). The samples are written once, by `make study-representatives`, into
data/noise_representatives/ (one JSON per group, and a manifest); `make paper` only reads them.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats
from tqdm.auto import tqdm

from biflag.analysis import noise
from biflag.data import results
from biflag.model.params import Params
from biflag.model.policies import Policy, compile_genome, load_config
from biflag.storage import genome_from_dict, read_json, ship_study, write_json
from biflag.training.runfiles import MAX_REALIZATIONS

#: Held-out realizations in which each run's candidates are scored, and the first of them.
CHOOSE, CHOOSE_FIRST = 64, 20_000

#: Further realizations, common to every representative, in which they are compared, and the first of them.
COMPARE, COMPARE_FIRST = 256, 30_000

#: Bootstrap resamples of each interval, its confidence level, and the bootstrap's own seed.
RESAMPLES, CONFIDENCE, BOOTSTRAP_SEED = 10_000, 0.95, 0x5EED

FOLDER = results.DATA / "noise_representatives"
WORK = results.DATA.parent / "runs" / "noise_representatives"

SIDES = ("trained", "quiet")


@dataclass(frozen=True)
class Group:
    """Runs trained at one (R_b, mode, kT) under one protocol: `realizations` draws per generation."""

    rb: float
    mode: str
    kT: float
    realizations: int

    @property
    def name(self) -> str:
        return f"rb{self.rb:g}_{self.mode}_kT{self.kT:g}_K{self.realizations}"


def groups(noise_data: Path = results.DATA / "noise") -> list[Group]:
    """Every (R_b, mode, kT, realizations) with speed-trained runs in noise_data."""
    rows = results.study_index(noise_data)
    out = []
    for rb, mode in sorted({(float(r["rb"]), r["mode"]) for r in rows}):
        for kT in noise.trained_levels(noise_data, rb, mode):
            for k in range(1, MAX_REALIZATIONS + 1):
                try:
                    results.runs(rb, mode, noise_data, kT=kT, realizations=k)
                except results.MissingResult:
                    continue
                out.append(Group(rb, mode, kT, k))
    return out


def candidates(run: results.Run, last_bests: bool = True) -> dict[str, Policy]:
    """The genomes a shipped run offers as its representative, by name: its best, its last generation's, and, in
    a run that ships them (`Run.last_bests`) if `last_bests`, the bests of its last generations ("gen<N>") that
    are neither, each genome once."""
    spec = run.spec
    config = load_config(spec.mode, spec.population, run.file("config.ini"))
    def genome(record: dict) -> str:
        return json.dumps({k: v for k, v in record.items() if k not in ("generation", "fitness")}, sort_keys=True)

    records = {"best": run.best_record, "final": run.final_record}  # both, always: the protocol of the older runs
    seen = {genome(r) for r in records.values()}
    for record in (run.last_bests() or []) if last_bests else []:
        if (key := genome(record)) not in seen:
            seen.add(key)
            records[f"gen{record['generation']}"] = record
    return {name: compile_genome(genome_from_dict(record), config, spec.mode) for name, record in records.items()}


def measure(group: Group, noise_data: Path, quiet_data: Path = results.DATA, choose: int = CHOOSE,
            compare: int = COMPARE) -> dict:
    """The group's samples: each candidate's mean in the choosing realizations, each run's representative, and
    the representatives' fitness in each comparing realization, for the noise-trained runs and their twins (the
    noise-free runs of the same seeds), all under the group's kT."""
    params = Params(R_b=group.rb, kT=group.kT)
    trained = {r.spec.seed: r for r in results.runs(group.rb, group.mode, noise_data, kT=group.kT,
                                                     realizations=group.realizations)}
    twins = {r.spec.seed: r for r in results.runs(group.rb, group.mode, quiet_data) if r.spec.seed in trained}
    if missing := sorted(set(trained) - set(twins)):
        raise results.MissingResult(f"{quiet_data}/runs has no noise-free run of R_b = {group.rb:g}, mode "
                                    f"{group.mode}, seeds {missing}: the twins of {group.name}")
    sides = {"trained": trained, "quiet": twins}
    every = all(run.last_bests() for run in trained.values())  # one protocol for a group: all its runs' or none
    offered = {(side, seed, name): policy for side, runs in sides.items()
               for seed, run in runs.items() for name, policy in candidates(run, every).items()}
    chosen = noise.head_to_head(offered, params, choose, first=CHOOSE_FIRST)
    means = {key: float(contest.fitness.mean()) for key, contest in chosen.items()}
    pick = {(side, seed): max((k for k in offered if k[:2] == (side, seed)), key=means.__getitem__)
            for side, seed, _ in offered}
    compared = noise.head_to_head({k: offered[v] for k, v in pick.items()}, params, compare, first=COMPARE_FIRST)

    def run_samples(side: str, seed: int) -> dict:
        return {"choice": {name: means[key] for key in offered if key[:2] == (side, seed) for name in key[2:]},
                "representative": pick[side, seed][2], "fitness": [float(f) for f in compared[side, seed].fitness]}

    return {"rb": group.rb, "mode": group.mode, "kT": group.kT, "realizations": group.realizations,
            "choose": choose, "compare": compare,
            **{side: {str(seed): run_samples(side, seed) for seed in sorted(runs)} for side, runs in sides.items()}}


def _file(folder: Path, group: Group) -> Path:
    return Path(folder) / f"{group.name}.json"


def run(noise_data: Path = results.DATA / "noise", work: Path = WORK) -> None:
    """Measure every group not yet in work/ (resumable: a group's file is written whole once it is done)."""
    todo = [g for g in groups(noise_data) if not _file(work, g).is_file()]
    for group in tqdm(todo, desc="representatives", unit="group"):
        write_json(_file(work, group), measure(group, noise_data))


@dataclass(frozen=True)
class Interval:
    """A mean and its bootstrap confidence interval."""

    mean: float
    low: float
    high: float

    @classmethod
    def of(cls, samples: np.ndarray) -> Interval:
        samples = np.asarray(samples, dtype=float)
        ci = stats.bootstrap((samples,), np.mean, n_resamples=RESAMPLES, confidence_level=CONFIDENCE,
                             method="percentile", rng=np.random.default_rng(BOOTSTRAP_SEED)).confidence_interval
        return cls(float(samples.mean()), float(ci.low), float(ci.high))

    @property
    def sign(self) -> int:
        """+1 (-1) where the whole interval lies above (below) zero, else 0."""
        return 1 if self.low > 0 else -1 if self.high < 0 else 0


@dataclass(frozen=True)
class Comparison:
    """A group's answer: the typical gain of a run from training under noise, and its best against the twins' best.

    typical: over seeds, each seed's paired gain (its representative minus its twin's, averaged over the comparing
    realizations); the interval resamples the seeds. best: the representative with the best choosing mean against
    the twins' one, paired over the comparing realizations (the interval resamples them). best_rank: where the
    twins' chosen best ranks among the twins in the comparing realizations (1 = truly best). worst: the lowest
    fitness of each chosen best in any comparing realization (a rare failure shows there).
    """

    group: Group
    runs: int
    typical: Interval
    best: Interval
    best_seeds: tuple[int, int]  # (trained, quiet)
    best_rank: int
    worst: tuple[float, float]  # (trained, quiet)
    final_chosen: tuple[int, int]  # how many representatives are the last generation's best, (trained, quiet)


def compare(samples: dict) -> Comparison:
    """The `Comparison` drawn from one group's samples (as `measure` writes them)."""
    fitness = {side: {int(s): np.array(v["fitness"]) for s, v in samples[side].items()} for side in SIDES}
    choice = {side: {int(s): v["choice"][v["representative"]] for s, v in samples[side].items()} for side in SIDES}
    seeds = sorted(fitness["trained"])
    best = {side: max(seeds, key=choice[side].__getitem__) for side in SIDES}
    truth = sorted(seeds, key=lambda s: -fitness["quiet"][s].mean())
    return Comparison(
        group=Group(samples["rb"], samples["mode"], samples["kT"], samples["realizations"]), runs=len(seeds),
        typical=Interval.of([fitness["trained"][s].mean() - fitness["quiet"][s].mean() for s in seeds]),
        best=Interval.of(fitness["trained"][best["trained"]] - fitness["quiet"][best["quiet"]]),
        best_seeds=(best["trained"], best["quiet"]), best_rank=truth.index(best["quiet"]) + 1,
        worst=tuple(float(fitness[side][best[side]].min()) for side in SIDES),
        final_chosen=tuple(sum(v["representative"] == "final" for v in samples[side].values()) for side in SIDES))


def comparisons(folder: Path = FOLDER, check: bool = True) -> list[Comparison]:
    """Every shipped group's `Comparison`, each file checked against the folder's manifest."""
    paths = sorted(p for p in Path(folder).glob("*.json"))
    if not paths:
        raise results.MissingResult(f"{folder}: no representatives shipped (make study-representatives)")
    return [compare(read_json(results.checked(p, folder) if check else p)) for p in paths]


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m biflag.analysis.representatives`: measure what is missing in runs/noise_representatives/, then
    ship it into data/noise_representatives/."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m biflag.analysis.representatives", description=main.__doc__)
    parser.add_argument("--work", type=Path, default=WORK)
    args = parser.parse_args(argv)
    run(work=args.work)
    ship_study(args.work, FOLDER)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
