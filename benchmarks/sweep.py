"""tlkit sweep: local speed-up from 1 to 2 worker processes, and the per-cell overhead of the Dask path.

Two tables:

1. One study (paper, semi-decentralized, 4 grid cells x 4 seeds) on 1 and on 2 local worker
   processes: wall-clock time (pool start-up included) and the speed-up.
2. The per-cell overhead: 8 tiny cells (1 seed, 10 episodes) on 2 local processes and on a
   Dask cluster of 2 single-threaded workers started here with Dask's own CLI (``dask
   scheduler``, ``dask worker``; warmed by one sweep first). Per cell: (wall-clock - the fixed
   part - the tasks' own time / 2) / cells, the fixed part being a re-run of the same sweep with
   every cell complete (expansion, checks, report). What is left is scheduling, moving the run
   directory back and writing it, and for the local path the start of its processes.

Run: ``python benchmarks/sweep.py [--episodes N] [--seeds N]`` (each study in a fresh folder).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from learners.runs.sweep import DaskBackend, LocalBackend, parse_sweep, run_sweep  # noqa: E402


def _sweep(episodes: int, seeds: int, alphas=(0.1, 0.2, 0.3, 0.5)):
    return parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["semi"], "seeds": seeds, "episodes": episodes},
                        "grid": {"learning.alpha": list(alphas)}}, source="benchmark")


def _run(sweep, make_backend) -> tuple[float, float, int, float]:
    """Wall-clock seconds, the tasks' own seconds (from each cell.json), cells, and a re-run's seconds."""
    with tempfile.TemporaryDirectory() as folder:
        began = time.perf_counter()
        outcome = run_sweep(sweep, folder, backend=make_backend)
        wall = time.perf_counter() - began
        own = sum(json.loads((Path(folder) / "runs" / c / "cell.json").read_text())["seconds"]
                  for c in outcome.complete)
        began = time.perf_counter()
        run_sweep(sweep, folder, backend=make_backend)  # every cell complete: the fixed part only
        fixed = time.perf_counter() - began
    return wall, own, len(outcome.complete), fixed


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _cluster(folder: Path) -> tuple[str, list[subprocess.Popen]]:
    address = f"tcp://127.0.0.1:{_free_port()}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    processes = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port",
                                   address.rsplit(":", 1)[1], "--no-dashboard"], **quiet)]
    for name in ("w1", "w2"):
        processes.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nworkers", "1",
                                           "--nthreads", "1", "--no-dashboard", "--name", name,
                                           "--local-directory", str(folder / name)], **quiet))
    return address, processes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3000, help="episodes per seed of the speed-up study")
    parser.add_argument("--seeds", type=int, default=4, help="seeds per cell of the speed-up study")
    args = parser.parse_args()
    print(f"cores: {len(os.sched_getaffinity(0))}, load average: {os.getloadavg()[0]:.1f}")
    study = _sweep(args.episodes, args.seeds)
    print(f"\nlocal speed-up: 4 cells x {args.seeds} seeds x {args.episodes} episodes (paper, semi)")
    print(f"{'workers':>8} {'wall s':>8} {'task s':>8} {'speed-up':>9}")
    base = None
    for workers in (1, 2):
        wall, own, _, _ = _run(study, lambda w=workers: LocalBackend(w))
        base = base or wall
        print(f"{workers:>8} {wall:>8.1f} {own:>8.1f} {base / wall:>8.2f}x")
    small = _sweep(10, 1, (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8))
    print("\nper-cell overhead: 8 cells x 1 seed x 10 episodes, 2 workers")
    print(f"{'path':>8} {'wall s':>8} {'fixed s':>8} {'task s':>8} {'overhead s/cell':>16}")

    def row(path: str, wall: float, own: float, cells: int, fixed: float) -> None:
        print(f"{path:>8} {wall:>8.1f} {fixed:>8.1f} {own:>8.1f} {(wall - fixed - own / 2) / cells:>16.2f}")

    row("local", *_run(small, lambda: LocalBackend(2)))
    with tempfile.TemporaryDirectory() as folder:
        address, processes = _cluster(Path(folder))
        try:
            DaskBackend(address).client.wait_for_workers(2, timeout=120)
            _run(small, lambda: DaskBackend(address))  # the workers' imports and compiled kernels loaded once
            row("dask", *_run(small, lambda: DaskBackend(address)))
        finally:
            for process in processes:
                process.kill()
                process.wait()

if __name__ == "__main__":
    main()
