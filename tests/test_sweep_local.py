"""`tlkit sweep` on local processes: outputs, same tables as training alone, resuming, Ctrl-C, a killed worker."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from learners.model.grid import GridGame
from learners.runs.rundir import LEARNERS
from learners.runs.sweep import expand, load_sweep

ROOT = Path(__file__).resolve().parents[1]
SMALL = """[sweep]
scenarios = ["paper"]
algos = {algos}
seeds = 2
episodes = {episodes}
{extra}
[grid]
"reward.mode" = {modes}
"""


def sweep_file(folder: Path, name: str = "s.toml", *, algos=("centralized", "semi"), episodes=30,
               modes=("sparse", "dense"), extra="") -> Path:
    path = folder / name
    path.write_text(SMALL.format(algos=json.dumps(list(algos)), episodes=episodes, modes=json.dumps(list(modes)),
                                 extra=extra))
    return path


def tlkit(*args: str, env: dict | None = None, **kwargs) -> subprocess.CompletedProcess:
    environment = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.run([sys.executable, "-m", "tlkit", *args], capture_output=True, text=True, env=environment,
                          timeout=600, **kwargs)


def start(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tlkit", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})


def rows(folder: Path) -> list[dict]:
    with open(folder / "results.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def tables(folder: Path, cell_id: str) -> np.ndarray:
    with np.load(folder / "runs" / cell_id / "policy.npz", allow_pickle=False) as data:
        return data["tables"]


def assert_only_complete_cells(folder: Path) -> list[str]:
    runs = sorted(p.name for p in (folder / "runs").iterdir())
    assert not [name for name in runs if name.startswith(".")]  # nothing half-built
    for name in runs:
        record = json.loads((folder / "runs" / name / "cell.json").read_text())
        for file, meta in record["files"].items():
            assert (folder / "runs" / name / file).stat().st_size == meta["bytes"]
    assert sorted(r["cell"] for r in rows(folder)) == runs
    return runs


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("study")
    path = sweep_file(folder)
    done = tlkit("sweep", str(path), "-o", str(folder / "out"), "--workers", "2")
    assert done.returncode == 0, done.stderr
    return path, folder / "out", done


def test_a_study_writes_a_run_per_cell_the_table_and_the_report(study):
    path, out, done = study
    cells = expand(load_sweep(path))
    lines = [line for line in done.stdout.splitlines() if line.startswith("[")]
    assert len(lines) == 4 and {line.split("]")[0] for line in lines} == {"[1/4", "[2/4", "[3/4", "[4/4"}
    assert "4/4 cells complete (0 already there, 4 run locally)" in done.stdout
    table = rows(out)
    assert [r["cell"] for r in table] == [c.id for c in cells]  # the sweep's order
    assert [(r["algo"], r["reward.mode"]) for r in table] == [
        ("centralized", "sparse"), ("centralized", "dense"), ("semi", "sparse"), ("semi", "dense")]
    for row in table:
        summary = json.loads((out / "runs" / row["cell"] / "summary.json").read_text())
        assert int(row["seeds"]) == len(summary["seeds"]) == 2 and int(row["episodes"]) == 30
        assert int(row["optimal_makespan"]) == summary["optimal_makespan"] == 9
        for key in ("episodes_to_satisfy", "steps_to_optimal"):
            assert int(row[f"{key}_reached"]) == sum(v is not None for v in summary[key])
    document = json.loads((out / "results.json").read_text())
    assert document["cells_complete"] == document["cells_total"] == 4
    keys = [r["key"] for r in document["ratios"]]
    # both convergence rules of every summary: stable to the end, and the first of K successes
    assert [k for k in ("steps_to_satisfy", "steps_to_satisfy_k", "steps_to_optimal", "steps_to_optimal_k")
            if k in keys] == ["steps_to_satisfy", "steps_to_satisfy_k", "steps_to_optimal", "steps_to_optimal_k"]
    report = (out / "report.md").read_text()
    assert "## Cells" in report and "## Ratios between learners" in report and "figures/by-reward-mode.png" in report
    assert (out / "figures" / "by-reward-mode.png").stat().st_size > 0
    assert json.loads((out / "sweep.json").read_text())["grid"] == {"reward.mode": ["sparse", "dense"]}
    assert_only_complete_cells(out)


def test_each_cell_has_the_tables_of_training_it_alone(study):
    path, out, _ = study
    for cell in expand(load_sweep(path)):
        learner = LEARNERS[cell.algo](GridGame(cell.build_scenario()))
        np.testing.assert_array_equal(tables(out, cell.id), learner.train(list(cell.seeds)).tables)


def test_rerunning_skips_complete_cells_and_touches_none(study):
    path, out, _ = study
    before = {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*")}
    again = tlkit("sweep", str(path), "-o", str(out), "--workers", "2")
    assert again.returncode == 0, again.stderr
    assert "4/4 cells complete (4 already there, 0 run locally)" in again.stdout
    assert {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*")} == before


def test_a_changed_setting_is_a_new_cell_and_results_list_the_current_sweep(study, tmp_path):
    _, original, _ = study
    out = tmp_path / "out"
    shutil.copytree(original, out)
    same = sweep_file(tmp_path, "same.toml", algos=["semi"], modes=["sparse"])
    done = tlkit("sweep", str(same), "-o", str(out), "--workers", "1")
    assert "1/1 cells complete (1 already there, 0 run locally)" in done.stdout
    assert len(rows(out)) == 1
    changed = sweep_file(tmp_path, "changed.toml", algos=["semi"], modes=["sparse"], episodes=31)
    done = tlkit("sweep", str(changed), "-o", str(out), "--workers", "1")
    assert "1/1 cells complete (0 already there, 1 run locally)" in done.stdout
    (new,) = [c.id for c in expand(load_sweep(changed))]
    assert [r["cell"] for r in rows(out)] == [new] and rows(out)[0]["episodes"] == "31"
    assert len(list((out / "runs").iterdir())) == 5  # the old cells are kept, none reused


def test_a_damaged_cell_runs_again_and_leftovers_are_removed(study, tmp_path):
    path, original, _ = study
    out = tmp_path / "out"
    shutil.copytree(original, out)
    damaged = rows(out)[2]["cell"]
    (out / "runs" / damaged / "policy.npz").write_bytes(b"cut")
    (out / "runs" / f".{damaged}.x1y2.partial").mkdir()
    done = tlkit("sweep", str(path), "-o", str(out), "--workers", "1")
    assert "4/4 cells complete (3 already there, 1 run locally)" in done.stdout
    assert f"({damaged})" in done.stdout
    np.testing.assert_array_equal(tables(out, damaged), tables(original, damaged))
    assert_only_complete_cells(out)


def test_seed_groups_give_the_same_tables_as_whole_cells(study, tmp_path):
    _, original, _ = study
    path = sweep_file(tmp_path, algos=["semi"], extra="seeds_per_task = 1")
    done = tlkit("sweep", str(path), "-o", str(tmp_path / "out"), "--workers", "2")
    assert done.returncode == 0, done.stderr
    for cell in expand(load_sweep(path)):
        np.testing.assert_array_equal(tables(tmp_path / "out", cell.id), tables(original, cell.id))
        ours = json.loads((tmp_path / "out" / "runs" / cell.id / "summary.json").read_text())
        theirs = json.loads((original / "runs" / cell.id / "summary.json").read_text())
        for key in ("seeds", "greedy_makespan", "episodes_to_satisfy", "steps_to_optimal", "env_steps"):
            assert ours[key] == theirs[key]


def test_ctrl_c_stops_and_keeps_only_complete_cells_then_the_rest_follows(tmp_path):
    path = sweep_file(tmp_path, algos=["semi"], modes=["sparse", "dense"], episodes=300)
    path.write_text(path.read_text() + '"learning.alpha" = [0.1, 0.5]\n')
    out = tmp_path / "out"
    process = start("sweep", str(path), "-o", str(out), "--workers", "1")
    first = process.stdout.readline()
    assert first.startswith("[1/4]"), first + process.stderr.read()
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "interrupted; run the same command to continue" in stderr
    complete = assert_only_complete_cells(out)
    assert 1 <= len(complete) < 4
    again = tlkit("sweep", str(path), "-o", str(out), "--workers", "1")
    assert f"4/4 cells complete ({len(complete)} already there, {4 - len(complete)} run locally)" in again.stdout
    assert len(assert_only_complete_cells(out)) == 4


def _workers(parent: int) -> list:
    import psutil

    return [p for p in psutil.Process(parent).children(recursive=True)
            if "spawn_main" in " ".join(p.cmdline())]


def test_a_killed_worker_process_loses_nothing(study, tmp_path):
    _, original, _ = study
    path = sweep_file(tmp_path, algos=["semi"], extra="seeds_per_task = 1")
    out = tmp_path / "out"
    process = start("sweep", str(path), "-o", str(out), "--workers", "2")
    deadline = time.monotonic() + 120
    while len(_workers(process.pid)) < 2 and time.monotonic() < deadline:
        time.sleep(0.1)
    victim = _workers(process.pid)[0]
    victim.send_signal(signal.SIGKILL)
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 0, stderr
    assert "2/2 cells complete (0 already there, 2 run locally)" in stdout
    for cell in expand(load_sweep(path)):
        np.testing.assert_array_equal(tables(out, cell.id), tables(original, cell.id))
    assert_only_complete_cells(out)


def test_verify_adds_the_verification_of_each_cell(tmp_path):
    path = sweep_file(tmp_path, algos=["semi"], modes=["sparse"], episodes=100,
                      extra="verify = { episodes = 300, exact = true }")
    out = tmp_path / "out"
    done = tlkit("sweep", str(path), "-o", str(out), "--workers", "1")
    assert done.returncode == 0, done.stderr
    (row,) = rows(out)
    report = json.loads((out / "runs" / row["cell"] / "verify" / "report.json").read_text())
    assert float(row["verify_probability"]) == pytest.approx(report["probability"])
    assert report["episodes"] == 2 * 300 and report["exact_probability"] is not None
    assert float(row["verify_exact"]) == pytest.approx(report["exact_probability"])
    assert (out / "runs" / row["cell"] / "verify" / "report.md").is_file()
    # --verify on a file without verify settings asks for tlkit verify's defaults: a new cell
    plain = sweep_file(tmp_path, "plain.toml", algos=["semi"], modes=["sparse"], episodes=100)
    (cell,) = expand(load_sweep(plain))
    assert cell.id != row["cell"]


@pytest.mark.parametrize(("args", "message"), [
    (["--workers", "2", "--cluster", "tcp://127.0.0.1:1"], "--workers is for local processes"),
    (["--workers", "0"], "argument --workers"),
])
def test_bad_options_exit_2_with_one_line(tmp_path, args, message):
    done = tlkit("sweep", str(sweep_file(tmp_path)), "-o", str(tmp_path / "out"), *args)
    assert done.returncode == 2 and message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_bad_input_exits_2_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\nscenarios = ["paper"]\nalgos = ["semi"]\n[grid]\n"reward.mode" = ["loud"]\n')
    done = tlkit("sweep", str(bad), "-o", str(tmp_path / "out"))
    assert done.returncode == 2 and 'grid."reward.mode" = loud' in done.stderr and "Traceback" not in done.stderr
    big = tmp_path / "big.toml"
    big.write_text('[sweep]\nscenarios = ["four-agents"]\nalgos = ["centralized"]\nseeds = 1\n')
    done = tlkit("sweep", str(big), "-o", str(tmp_path / "out"))
    assert done.returncode == 2 and "over the memory budget" in done.stderr and "four-agents centralized" in done.stderr
    unreachable = tlkit("sweep", str(sweep_file(tmp_path)), "-o", str(tmp_path / "out"), "--cluster",
                        "tcp://127.0.0.1:1", env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "1s"})
    assert unreachable.returncode == 2 and "cannot reach a Dask scheduler" in unreachable.stderr
    assert not (tmp_path / "out").exists()
