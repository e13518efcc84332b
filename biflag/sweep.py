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
import platform
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from dask.distributed import Client, Future, LocalCluster, as_completed
from tqdm.auto import tqdm

import biflag
from biflag.storage import read_csv, read_json, write_json
from biflag.training import RunSpec, train

INDEX_COLUMNS = ["rb", "mode", "seed", "generations", "best_fitness", "final_best", "wall_time_s", "biflag"]

#: The version of runs whose metadata names none: they were trained (at least in part) before 0.2.
UNVERSIONED = "0.1.0"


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
        "wall_time_s": meta["wall_time_s"], "biflag": meta["versions"].get("biflag", UNVERSIONED),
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


def record_timing(path: Path, specs: list[RunSpec], rows: list[dict[str, Any]], elapsed_s: float,
                  client: Client) -> None:
    """Write a timed sweep (data/sweep_timing.json): its wall time from start to end, run parameters, cluster, runs."""
    nthreads = client.nthreads()
    write_json(path, {
        "biflag": biflag.__version__, "elapsed_s": elapsed_s, "workers": len(nthreads),
        "threads": sum(nthreads.values()), "machine": platform.machine(), "cpus": os.cpu_count(),
        "spec": {k: getattr(specs[0], k) for k in ("generations", "population", "steps")}, "runs": rows,
    })


def convergence(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (R_b, mode): runs, best and median final fitness (best of the last generation),
    and how many runs end within 5 % of the best S run of that R_b (of the mode's own best
    when there is no S run); the paper: S converges more reliably than N.
    """
    def finals(rb: float, mode: str) -> np.ndarray:
        return np.array([float(r["final_best"]) for r in rows if float(r["rb"]) == rb and r["mode"] == mode])

    out = []
    for rb, mode in sorted({(float(r["rb"]), r["mode"]) for r in rows}):
        final, s = finals(rb, mode), finals(rb, "S")
        reference = (s if s.size else final).max()
        out.append({"rb": rb, "mode": mode, "runs": len(final), "best_final": float(final.max()),
                    "median_final": float(np.median(final)), "within_5pc": int((final >= 0.95 * reference).sum())})
    return out


def summary_table(rows: list[dict[str, Any]]) -> str:
    """The sweep's `convergence`, as a text table."""
    lines = [f"{'R_b':>5} {'mode':>4} {'runs':>4} {'best final':>11} {'median':>10} {'within 5% of best S':>20}"]
    lines += [f"{c['rb']:>5g} {c['mode']:>4} {c['runs']:>4} {c['best_final']:>11.6f} {c['median_final']:>10.6f} "
              f"{c['within_5pc']:>20}" for c in convergence(rows)]
    return "\n".join(lines)



if __name__ == "__main__":  # the child process of run_task: one run, one numba thread
    train(RunSpec(**json.loads(sys.argv[1])), Path(sys.argv[2]), resume=True, threads=1, progress=False)
