import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import wait_until
from dask.distributed import Client, LocalCluster, as_completed

from biflag.analysis.convergence import summary_table
from biflag.cli import main
from biflag.training.runfiles import RunSpec, run_summary
from biflag.training.sweep import SweepError, run_sweep, submit, sweep_specs
from biflag.training.trainer import train

RUN = dict(generations=25, population=30, steps=3000)


@pytest.fixture
def client():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        with Client(cluster) as c:
            yield c


def test_sweep_survives_a_killed_worker_and_matches_serial_runs(tmp_path, client):
    specs = sweep_specs([4.0, 6.0], ["S", "N"], 2, **RUN)
    futures = submit(client, specs, tmp_path / "dask")
    done = as_completed(futures)
    next(done)  # one run finished; the others are queued or mid-run
    pids = client.run(os.getpid)
    victim = next(iter(pids.values()))
    os.kill(victim, signal.SIGKILL)
    rows = {(r["rb"], r["mode"], r["seed"]): r for r in client.gather(futures)}
    assert len(rows) == 8
    for spec in specs:
        serial = run_summary(train(spec, tmp_path / "serial", progress=False))
        parallel = rows[(spec.rb, spec.mode, spec.seed)]
        assert {k: v for k, v in parallel.items() if k != "wall_time_s"} == {
            k: v for k, v in serial.items() if k != "wall_time_s"
        }
        history = (tmp_path / "serial" / spec.name / "history.csv").read_text()
        assert history == (tmp_path / "dask" / spec.name / "history.csv").read_text()


def test_runs_that_would_share_a_folder_are_refused_before_anything_trains():
    with pytest.raises(ValueError, match=r"--rb 5.0 and 5.0000001 would share the run folder rb5_S_seed0"):
        sweep_specs([5.0, 5.0000001], ["S", "N"], 2, **RUN)
    assert len({s.name for s in sweep_specs([5.0, 5.00001], ["S"], 2, **RUN)}) == 4  # 6 digits apart: two folders


def test_finished_runs_are_skipped_and_summarised(tmp_path, client):
    specs = sweep_specs([5.0], ["S"], 2, **{**RUN, "generations": 3, "steps": 300})
    first = run_sweep(specs, tmp_path, client, progress=False)
    stamp = (tmp_path / specs[0].name / "history.csv").stat().st_mtime_ns
    second = run_sweep(specs, tmp_path, client, progress=False)
    assert first == second
    assert (tmp_path / specs[0].name / "history.csv").stat().st_mtime_ns == stamp
    table = summary_table(first)
    assert "5" in table.splitlines()[1] and f"{max(r['final_best'] for r in first):.6f}" in table


def test_sweep_records_its_timing_and_refuses_to_time_a_started_sweep(tmp_path, client, capsys):
    args = ["sweep", "--rb", "5", "--mode", "S", "--seeds", "2", "--generations", "3", "--population", "30",
            "--steps", "300", "--out", str(tmp_path / "runs"), "--scheduler", client.scheduler_info()["address"]]
    record = tmp_path / "timing.json"
    assert main([*args, "--record", str(record)]) == 0
    timing = json.loads(record.read_text())
    assert timing["workers"] == 2 and timing["elapsed_s"] > 0 and len(timing["runs"]) == 2
    assert [r["seed"] for r in timing["runs"]] == [0, 1] and all(r["generations"] == 3 for r in timing["runs"])
    capsys.readouterr()
    assert main([*args, "--record", str(tmp_path / "again.json")]) == 2
    assert "already holds rb5_S_seed0" in capsys.readouterr().err
    assert not (tmp_path / "again.json").exists()


def test_the_sweep_names_the_runs_that_ended_early(tmp_path, client, capsys):
    specs = sweep_specs([5.0], ["S"], 2, **{**RUN, "generations": 3, "steps": 300})
    run_sweep(specs, tmp_path, client, progress=False)
    args = ["sweep", "--rb", "5", "--mode", "S", "--seeds", "2", "--generations", "3", "--population", "30",
            "--steps", "300", "--out", str(tmp_path), "--scheduler", client.scheduler_info()["address"]]
    assert main(args) == 0 and "Ended early" not in capsys.readouterr().out
    meta = tmp_path / specs[1].name / "metadata.json"
    meta.write_text(json.dumps({**json.loads(meta.read_text()), "ended_early": "neat-python could not breed"}))
    assert main(args) == 0
    assert capsys.readouterr().out.splitlines()[-1].endswith("(their metadata.json says why): rb5_S_seed1")


def test_a_run_that_fails_is_reported_once_not_retried(tmp_path, client):
    specs = sweep_specs([5.0], ["S"], 2, **{**RUN, "generations": 3, "steps": 300})
    train(RunSpec(**{**specs[0].to_dict(), "steps": 400}), tmp_path, progress=False)  # same folder, other run
    futures = submit(client, specs, tmp_path)
    client.gather(futures)
    assert [f.status for f in futures] == ["finished", "finished"]  # no exception: Dask neither retries nor logs
    with pytest.raises(SweepError, match="1 of 2 runs failed: rb5_S_seed0: .* holds a run with different parameters"):
        run_sweep(specs, tmp_path, client, progress=False)
    assert (tmp_path / specs[1].name / "metadata.json").exists()  # the other run was trained


def test_a_run_whose_metadata_only_claims_it_finished_is_not_skipped(tmp_path, client):
    """Issue 34.12: a metadata.json of the wrong shape ({"finished": true} in a run that stopped early) is a
    failure the sweep names, not a finished run it skips and summarises."""
    specs = sweep_specs([5.0], ["S"], 1, **{**RUN, "generations": 3, "steps": 300})
    folder = tmp_path / specs[0].name
    train(specs[0], tmp_path, progress=False)
    (folder / "metadata.json").write_text(json.dumps({"finished": True}))
    with pytest.raises(SweepError, match=f"1 of 1 runs failed: {specs[0].name}: .*metadata"):
        run_sweep(specs, tmp_path, client, progress=False)


def test_a_worker_need_not_know_the_runs_reward(tmp_path, monkeypatch):
    """A long-lived worker may have imported an older biflag: the run's own process trains and summarises it."""
    from biflag.model import rewards
    from biflag.training.sweep import run_task

    spec = RunSpec(rb=5.0, mode="S", seed=0, reward="efficiency", **{**RUN, "generations": 2, "steps": 300})
    task = spec.to_dict(), str(tmp_path), spec.name  # made by the client, which knows the reward
    monkeypatch.delitem(rewards.REWARDS, "efficiency")  # this process, the worker, no longer knows it
    row = run_task(*task)
    monkeypatch.undo()
    assert "error" not in row and row == run_summary(tmp_path / spec.name)
    assert row["reward"] == "efficiency" and row["generations"] == 2


def test_a_killed_scheduler_ends_the_sweep_with_one_line(tmp_path):
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    scheduler = subprocess.Popen([*dask, "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                                  str(tmp_path / "scheduler.json")], stderr=subprocess.DEVNULL)
    worker = None
    try:
        wait_until((tmp_path / "scheduler.json").exists, "the Dask scheduler writing its address")
        address = json.loads((tmp_path / "scheduler.json").read_text())["address"]
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                   "--no-dashboard"], stderr=subprocess.DEVNULL)
        sweep = subprocess.Popen([sys.executable, "-m", "biflag.cli", "sweep", "--rb", "5", "--mode", "S", "--seeds",
                                  "2", "--generations", "300", "--population", "30", "--steps", "3000", "--out",
                                  str(tmp_path / "runs"), "--scheduler", address], stderr=subprocess.PIPE, text=True)
        wait_until((tmp_path / "runs" / "rb5_S_seed0" / "spec.json").exists, "the sweep starting its first run")
        scheduler.kill()
        err = sweep.communicate(timeout=600)[1]  # against a hang only: the loss is reported about 10 s later
    finally:
        for proc in (scheduler, worker):
            if proc is not None:
                proc.kill()
                proc.wait()
    assert sweep.returncode == 2
    assert err.startswith("biflag: error: lost the Dask cluster mid-sweep") and err.count("\n") == 1
