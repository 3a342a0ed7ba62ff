"""`tlkit sweep --cluster` on a real Dask cluster: a scheduler and two worker processes started here.

The cluster's results must equal a local run's, also when a worker is killed (SIGKILL) mid-sweep.
"""

from __future__ import annotations

import csv
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import distributed
import numpy as np
import pytest

from learners.runs.sweep import expand, load_sweep
from tests.test_sweep_local import ROOT, assert_only_complete_cells, rows, sweep_file, tables, tlkit

_TIMING = ("train_seconds",)


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _dask(*args: str, log: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "dask", *args], stdout=subprocess.DEVNULL,
                            stderr=open(log, "w"), env=env, start_new_session=True)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cluster")
    address = f"tcp://127.0.0.1:{_free_port()}"
    processes = [_dask("scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard",
                       log=folder / "scheduler.log")]
    client = None
    try:
        for name in ("w1", "w2"):
            processes.append(_dask("worker", address, "--nworkers", "1", "--nthreads", "1", "--no-nanny",
                                   "--no-dashboard", "--name", name, "--local-directory", str(folder / name),
                                   log=folder / f"{name}.log"))
        client = distributed.Client(address, timeout=60, set_as_default=False)
        client.wait_for_workers(2, timeout=120)
        yield address, client, {name: processes[k + 1] for k, name in enumerate(("w1", "w2"))}
    finally:
        if client is not None:
            client.close()
        for process in processes:
            if process.poll() is None:
                process.kill()
            process.wait()


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    folder = tmp_path_factory.mktemp("local")
    path = sweep_file(folder, algos=["semi"], modes=["sparse", "dense"], episodes=200, extra="seeds_per_task = 1")
    path.write_text(path.read_text() + '"learning.alpha" = [0.1, 0.5]\n')
    done = tlkit("sweep", str(path), "-o", str(folder / "out"), "--workers", "2")
    assert done.returncode == 0, done.stderr
    return path, folder / "out"


def _same_results(ours: Path, theirs: Path, path: Path) -> None:
    for cell in expand(load_sweep(path)):
        np.testing.assert_array_equal(tables(ours, cell.id), tables(theirs, cell.id))
    mine = [{k: v for k, v in r.items() if k not in _TIMING} for r in rows(ours)]
    assert mine == [{k: v for k, v in r.items() if k not in _TIMING} for r in rows(theirs)]
    assert_only_complete_cells(ours)


def test_the_cluster_gives_the_results_of_a_local_run(cluster, local, tmp_path):
    address, _, _ = cluster
    path, reference = local
    done = tlkit("sweep", str(path), "-o", str(tmp_path / "out"), "--cluster", address)
    assert done.returncode == 0, done.stderr
    assert f"4/4 cells complete (0 already there, 4 run on {address})" in done.stdout
    _same_results(tmp_path / "out", reference, path)
    assert {line.rsplit(" on ", 1)[1].split(":")[0] for line in done.stdout.splitlines() if line.startswith("[")}
    again = tlkit("sweep", str(path), "-o", str(tmp_path / "out"), "--cluster", address)
    assert "4/4 cells complete (4 already there, 0 run" in again.stdout


def test_a_search_runs_its_trials_on_the_cluster_as_it_does_locally(cluster, tmp_path):
    import optuna

    from learners.runs.sweep.search import STUDY_FILE, STUDY_NAME

    address, _, _ = cluster
    layouts = tmp_path / "layouts"
    layouts.mkdir()
    for name in ("layout-0004", "layout-0006"):
        (layouts / f"{name}.toml").write_text((ROOT / "learners" / "layouts" / "train" / f"{name}.toml").read_text())
    path = tmp_path / "search.toml"
    path.write_text(f'[sweep]\nscenarios = ["{layouts}"]\nalgos = ["semi", "centralized"]\nseeds = 1\n'
                    f'episodes = 40\n[search]\ntrials = 2\nobjective = "optimal_share"\nstartup_trials = 1\n'
                    f'[search.space]\n"learning.alpha" = {{ low = 0.2, high = 1.0 }}\n')
    outputs = {}
    for where, args in (("local", ["--workers", "1"]), ("dask", ["--cluster", address])):
        done = tlkit("sweep", str(path), "-o", str(tmp_path / where), *args)
        assert done.returncode == 0, done.stderr
        study = optuna.load_study(study_name=STUDY_NAME, storage=f"sqlite:///{tmp_path / where / STUDY_FILE}")
        outputs[where] = [(t.state.name, t.params, t.value) for t in study.get_trials()]
    assert outputs["dask"] == outputs["local"] and len(outputs["local"]) == 2
    for cell in {p.name for p in (tmp_path / "local" / "runs").iterdir()}:
        np.testing.assert_array_equal(tables(tmp_path / "dask", cell), tables(tmp_path / "local", cell))


def test_a_worker_killed_mid_sweep_loses_nothing(cluster, local, tmp_path):
    address, client, workers = cluster
    path, reference = local
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "tlkit", "sweep", str(path), "-o", str(out), "--cluster",
                                address], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "PYTHONPATH": str(ROOT)})
    by_name = {info["name"]: where for where, info in client.scheduler_info()["workers"].items()}
    victim = by_name["w1"]
    deadline = time.monotonic() + 120
    while not client.processing(workers=[victim]).get(victim) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert client.processing(workers=[victim]).get(victim), "the sweep never reached worker w1"
    os.kill(workers["w1"].pid, signal.SIGKILL)  # a lost node: the process is gone mid-task
    stdout, stderr = process.communicate(timeout=600)
    assert process.returncode == 0, stderr
    assert workers["w1"].wait(timeout=10) == -signal.SIGKILL
    assert "4/4 cells complete (0 already there, 4 run" in stdout
    assert "w1" not in {info["name"] for info in client.scheduler_info()["workers"].values()}
    _same_results(out, reference, path)
    with open(out / "results.csv", newline="") as handle:
        assert len(list(csv.DictReader(handle))) == 4  # one row per cell: nothing duplicated


def test_sigterm_to_a_sweep_ends_its_tasks_on_the_cluster_and_leaves_no_partial_cell(cluster, tmp_path):
    from tests.test_signals import _sweep

    address, client, _ = cluster
    path = _sweep(tmp_path, 100_000, 100_000)  # 10^10 steps per cell: hours on a worker
    process = subprocess.Popen([sys.executable, "-m", "tlkit", "sweep", str(path), "-o", str(tmp_path / "study"),
                                "--cluster", address], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    deadline = time.monotonic() + 120
    while sum(len(keys) for keys in client.processing().values()) < 2 and time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()[1]
        time.sleep(0.05)
    time.sleep(2)  # both workers are training
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=90)
    assert process.returncode == 143, err
    assert "Traceback" not in err and "tlkit sweep: terminated; run the same command to continue" in err
    assert assert_only_complete_cells(tmp_path / "study") == []

    def held() -> dict:
        return client.run(lambda dask_worker: {str(k): t.state for k, t in dask_worker.state.tasks.items()})

    deadline = time.monotonic() + 30  # each task ends at its next training chunk, not hours later
    while any(held().values()) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(held().values()), held()
