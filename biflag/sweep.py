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

import hashlib
import json
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

from dask.distributed import Client, Future, LocalCluster, as_completed
from tqdm.auto import tqdm

import biflag
from biflag.runfiles import RunSpec, run_summary
from biflag.storage import write_json
from biflag.training import train


def run_task(spec: dict[str, Any], out: str) -> dict[str, Any]:
    """Worker side: train (or finish, or skip) one run in a child process; return its summary."""
    proc = subprocess.run([sys.executable, "-m", "biflag.sweep", json.dumps(spec), out], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"run {spec} failed: {proc.stderr.strip().splitlines()[-1:]}")
    return run_summary(Path(out) / RunSpec.from_dict(spec).name)


def sweep_specs(rbs: list[float], modes: list[str], seeds: int, **run: Any) -> list[RunSpec]:
    """The runs of a sweep: seeds 0..seeds-1 for every (R_b, mode); run holds RunSpec's other fields."""
    return [RunSpec(rb=rb, mode=m, seed=s, **run) for rb in rbs for m in modes for s in range(seeds)]


def task_key(spec: RunSpec, out: str) -> str:
    """The Dask key of a run: its name and a hash of everything that determines its files and where they go.

    Dask merges tasks with equal keys, so two sweeps on one scheduler share a task only
    if they would write the same files into the same folder.
    """
    digest = hashlib.sha256(json.dumps([spec.to_dict(), out], sort_keys=True).encode()).hexdigest()[:16]
    return f"biflag-{spec.name}-{digest}"


def submit(client: Client, specs: list[RunSpec], out: Path, retries: int = 3) -> list[Future]:
    """Submit one task per run; each is retried if its worker dies."""
    out = str(Path(out).resolve())
    return [
        client.submit(run_task, s.to_dict(), out, key=task_key(s, out), retries=retries, pure=False)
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


if __name__ == "__main__":  # the child process of run_task: one run, one numba thread
    train(RunSpec.from_dict(json.loads(sys.argv[1])), Path(sys.argv[2]), resume=True, threads=1, progress=False)
