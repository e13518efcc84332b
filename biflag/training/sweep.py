"""The paper's sweep over body sizes, schemes and seeds, as Dask tasks.

One task per (R_b, mode, seed) runs `training.train` with resume on: a finished run
is skipped, a partial one continues from its checkpoint, and a task whose worker dies
is rescheduled by Dask (and resumes). A run that fails on its own (a foreign folder, a
full disk) is not retried: its task returns the one-line error, and the sweep reports
it once the other runs are done. Each task trains in a child process (`python -m
biflag.training.sweep`): neat-python draws from the global `random` generator, which a Dask
worker's own threads also use (retry jitter, heartbeats), so only a process of its
own keeps a run bit-reproducible. A child orphaned by a killed worker finishes its
run; the retried task waits on the run's lock (see `training.train`) and then finds
it finished. Default cluster: an embedded LocalCluster with one worker
thread per core, each waiting on its run's child process (one numba thread); `scheduler`
(or the environment variable DASK_SCHEDULER_ADDRESS) sends the same tasks to an existing
cluster.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import platform
import subprocess
import sys
from concurrent.futures import CancelledError
from pathlib import Path
from typing import Any

from dask.distributed import Client, Future, LocalCluster, as_completed
from distributed.scheduler import KilledWorker
from tqdm.auto import tqdm

import biflag
from biflag.storage import describe_os_error, write_json
from biflag.training.runfiles import RunSpec, run_summary
from biflag.training.trainer import RunError, interrupts_between_compiles, train


class SweepError(RuntimeError):
    """Runs of the sweep failed, or its Dask scheduler could not be reached or was lost."""


#: Most runs in one sweep (the paper's has 240).
MAX_RUNS = 10_000


def run_task(spec: dict[str, Any], out: str, name: str) -> dict[str, Any]:
    """Worker side: train (or finish, or skip) one run in a child process; return its summary, or {"error": line}.

    The child trains and prints the run's summary; the worker only passes it on, so a
    long-lived worker that imported an older biflag (without a reward added since, say)
    still runs what the child's biflag knows. A failure is returned, not raised, so that
    Dask neither retries it nor logs it.
    """
    proc = subprocess.run([sys.executable, "-m", "biflag.training.sweep", json.dumps(spec), out], capture_output=True, text=True)
    if proc.returncode != 0:
        lines = proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"]
        return {"error": f"{name}: {lines[-1].removeprefix('biflag: error: ')}"}
    try:
        return json.loads(proc.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return {"error": f"{name}: the run's process printed no summary"}


def sweep_specs(rbs: list[float], modes: list[str], seeds: int, **run: Any) -> list[RunSpec]:
    """The runs of a sweep: seeds 0..seeds-1 for every (R_b, mode); run holds RunSpec's other fields."""
    if len(set(rbs)) != len(rbs) or len(set(modes)) != len(modes):
        raise ValueError(f"each R_b and mode once, please: got --rb {rbs} --mode {modes}")
    if not 1 <= seeds <= MAX_RUNS or len(rbs) * len(modes) * seeds > MAX_RUNS:
        raise ValueError(f"a sweep has 1 to {MAX_RUNS} runs (--seeds >= 1), got {len(rbs) * len(modes) * seeds}")
    specs = [RunSpec(rb=rb, mode=m, seed=s, **run) for rb in rbs for m in modes for s in range(seeds)]
    folders: dict[str, float] = {}
    for spec in specs:
        if folders.setdefault(spec.name, spec.rb) != spec.rb:
            raise ValueError(f"--rb {folders[spec.name]!r} and {spec.rb!r} would share the run folder {spec.name} "
                             "(its name gives R_b to 6 significant digits): give R_b values that differ there")
    return specs


def task_key(spec: RunSpec, out: str) -> str:
    """The Dask key of a run: its name and a hash of everything that determines its files and where they go.

    Dask merges tasks with equal keys, so two sweeps on one scheduler share a task only
    if they would write the same files into the same folder.
    """
    digest = hashlib.sha256(json.dumps([spec.to_dict(), out], sort_keys=True).encode()).hexdigest()[:16]
    return f"biflag-{spec.name}-{digest}"


def submit(client: Client, specs: list[RunSpec], out: Path) -> list[Future]:
    """Submit one task per run (Dask reschedules a task whose worker dies; see `run_task` for failures)."""
    out = str(Path(out).resolve())
    return [client.submit(run_task, s.to_dict(), out, s.name, key=task_key(s, out), pure=False) for s in specs]


def connect(scheduler: str | None = None, timeout: float = 10) -> Client:
    """A client for the given scheduler, DASK_SCHEDULER_ADDRESS, or an embedded LocalCluster.

    SweepError if the scheduler does not answer within `timeout` seconds. The embedded
    cluster's workers are threads, not processes: a Ctrl-C reaches only this process and the
    runs' own, and Dask's warnings as it shuts down (tasks cancelled) are not printed.
    """
    address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS")
    if address:
        try:
            return Client(address, timeout=timeout)
        except (OSError, ValueError, TypeError) as exc:
            raise SweepError(f"cannot reach the Dask scheduler at {address} ({exc}); is it running?") from exc
    cluster = LocalCluster(n_workers=os.cpu_count() or 1, threads_per_worker=1, processes=False,
                           dashboard_address=":0", silence_logs=logging.ERROR)
    return Client(cluster)


def run_sweep(specs: list[RunSpec], out: Path, client: Client, progress: bool | None = None) -> list[dict[str, Any]]:
    """Run every spec on the client's cluster; return the summaries sorted by (R_b, mode, seed).

    SweepError, once every run has ended, if any failed; at once if the scheduler is lost
    (the runs' files are safe: run the same sweep again to resume).
    """
    futures = submit(client, specs, out)
    rows, errors = [], []
    bar = tqdm(total=len(futures), desc="runs", unit="run", disable=None if progress is None else not progress)
    try:
        for future in as_completed(futures):
            row = future.result()
            (errors if "error" in row else rows).append(row.get("error", row))
            bar.update(1)
    except (OSError, CancelledError, KilledWorker) as exc:
        raise SweepError(f"lost the Dask cluster mid-sweep ({type(exc).__name__}: {exc}); the runs' files are "
                         "safe: run the same sweep again to resume") from exc
    finally:
        bar.close()
    if errors:
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise SweepError(f"{len(errors)} of {len(specs)} runs failed: {errors[0]}{more}")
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


if __name__ == "__main__":  # the child process of run_task: one run, one numba thread, its summary printed last
    try:
        spec = RunSpec.from_dict(json.loads(sys.argv[1]))
        with interrupts_between_compiles():  # Ctrl-C ends this process too, even as it compiles
            train(spec, Path(sys.argv[2]), resume=True, threads=1, progress=False)
        print(json.dumps(run_summary(Path(sys.argv[2]) / spec.name)))
    except (RunError, ValueError) as exc:
        sys.exit(f"biflag: error: {exc}")
    except OSError as exc:
        sys.exit(f"biflag: error: {describe_os_error(exc)}")
