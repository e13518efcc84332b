"""The paper's sweep over body sizes, schemes and seeds, as Dask tasks.

One task per (R_b, mode, seed) runs `training.train` with resume on: a finished run
is skipped, a partial one continues from its checkpoint, and a task whose worker dies
is retried (and resumes). Each task trains in a child process (`python -m
biflag.sweep`): neat-python draws from the global `random` generator, which a Dask
worker's own threads also use (retry jitter, heartbeats), so only a process of its
own keeps a run bit-reproducible. A child orphaned by a killed worker finishes its
run; the retried task waits on the run's lock (see `training.train`) and then finds
it finished. Default cluster: an embedded LocalCluster with one worker
process per core and one numba thread per worker; `scheduler` (or the environment
variable DASK_SCHEDULER_ADDRESS) sends the same tasks to an existing cluster.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from dask.distributed import Client, Future, LocalCluster, as_completed
from tqdm.auto import tqdm

from biflag.storage import read_csv, read_json
from biflag.training import RunSpec, train

INDEX_COLUMNS = ["rb", "mode", "seed", "generations", "best_fitness", "final_best", "wall_time_s"]


def run_task(spec: dict[str, Any], out: str) -> dict[str, Any]:
    """Worker side: train (or finish, or skip) one run in a child process; return its summary."""
    proc = subprocess.run([sys.executable, "-m", "biflag.sweep", json.dumps(spec), out], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"run {spec} failed: {proc.stderr.strip().splitlines()[-1:]}")
    return run_summary(Path(out) / RunSpec(**spec).name)


def run_summary(folder: Path) -> dict[str, Any]:
    """One row of the sweep index from a run folder's files."""
    meta = read_json(folder / "metadata.json")
    history = read_csv(folder / "history.csv")
    spec = meta["spec"]
    return {
        "rb": spec["rb"], "mode": spec["mode"], "seed": spec["seed"], "generations": meta["generations_done"],
        "best_fitness": max(float(r["best"]) for r in history), "final_best": float(history[-1]["best"]),
        "wall_time_s": meta["wall_time_s"],
    }


def sweep_specs(rbs: list[float], modes: list[str], seeds: int, **run: Any) -> list[RunSpec]:
    """The runs of a sweep: seeds 0..seeds-1 for every (R_b, mode); run holds RunSpec's other fields."""
    return [RunSpec(rb=rb, mode=m, seed=s, **run) for rb in rbs for m in modes for s in range(seeds)]


def submit(client: Client, specs: list[RunSpec], out: Path, retries: int = 3) -> list[Future]:
    """Submit one task per run; each is retried if its worker dies."""
    out = str(Path(out).resolve())
    return [
        client.submit(run_task, asdict(s), out, key=f"biflag-{s.name}-{s.generations}", retries=retries, pure=False)
        for s in specs
    ]


def connect(scheduler: str | None = None) -> Client:
    """A client for the given scheduler, DASK_SCHEDULER_ADDRESS, or an embedded LocalCluster."""
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if address:
        return Client(address)
    cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1, processes=True, dashboard_address=":0")
    return Client(cluster)


def run_sweep(specs: list[RunSpec], out: Path, client: Client, progress: bool | None = None) -> list[dict[str, Any]]:
    """Run every spec on the client's cluster; return the summaries sorted by (R_b, mode, seed)."""
    futures = submit(client, specs, out)
    rows = []
    bar = tqdm(total=len(futures), desc="runs", unit="run", disable=None if progress is None else not progress)
    for future in as_completed(futures):
        rows.append(future.result())
        bar.update(1)
    bar.close()
    return sorted(rows, key=lambda r: (r["rb"], r["mode"], r["seed"]))


def summary_table(rows: list[dict[str, Any]]) -> str:
    """Best fitness per R_b and mode, and how many runs reached within 5 % of it."""
    lines = [f"{'R_b':>5} {'mode':>4} {'runs':>4} {'best fitness':>13} {'median':>10} {'within 5%':>9}"]
    for key in sorted({(r["rb"], r["mode"]) for r in rows}):
        best = sorted((r["final_best"] for r in rows if (r["rb"], r["mode"]) == key), reverse=True)
        top = max(best)
        near = sum(b >= 0.95 * top for b in best)
        lines.append(f"{key[0]:>5g} {key[1]:>4} {len(best):>4} {top:>13.6f} {best[len(best) // 2]:>10.6f} {near:>9}")
    return "\n".join(lines)



if __name__ == "__main__":  # the child process of run_task: one run, one numba thread
    train(RunSpec(**json.loads(sys.argv[1])), Path(sys.argv[2]), resume=True, threads=1, progress=False)
