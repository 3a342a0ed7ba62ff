"""Memory and time of the learners on large grids: the model is proportional to its transitions.

Prints a table; not a timed test. Run from the repository root:

    .venv/bin/python benchmarks/learners_scale.py              # 50x50, 100x100, 200x200
    .venv/bin/python benchmarks/learners_scale.py --sizes 300  # other sizes

Each size runs in its own process, so the peak resident memory (``ru_maxrss``) is that of
one grid: two agents with slip 0.1 (four successors per cell and action), sites in opposite
corners, spec ``F a & F b``, the semi-decentralized learner. Columns: the team's build time
(transitions and robustness tables), the product's, the model's bytes (``Team.nbytes``), the
Q-tables' bytes, training throughput (env steps per second over all seeds) and the process's
peak RSS (the Python interpreter, numpy, numba and Spot included: about 200 MB of it is the
interpreter before any grid exists, printed as the ``baseline`` row).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def scenario_data(size: int) -> dict:
    return {
        "name": f"grid{size}", "grid": {"width": size, "height": size, "slip": 0.1},
        "sites": {"a": [0, size - 1], "b": [size - 1, 0]},
        "agents": [{"name": "A1", "start": [size - 1, size - 1], "capabilities": ["a", "b"]},
                   {"name": "A2", "start": [0, 0], "capabilities": ["a", "b"]}],
        "spec": {"formula": "F a & F b"}, "reward": {"mode": "dense"},
        "learning": {"horizon": 4 * size, "episodes": 20, "memory_budget": "2 GiB"},
    }


def measure(size: int, seeds: int, episodes: int) -> dict:
    import learners
    from learners.model.scenario import parse_scenario

    out: dict = {"size": size}
    if size == 0:  # the interpreter with every import, no grid
        learners.SemiDecentralizedQ(learners.GridGame(parse_scenario(scenario_data(5)))).train(seeds=[0], episodes=1)
        out["rss"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        return out
    scenario = parse_scenario(scenario_data(size))
    began = time.perf_counter()
    game = learners.GridGame(scenario)
    out["team_seconds"] = time.perf_counter() - began
    began = time.perf_counter()
    product = learners.Product(game)
    out["product_seconds"] = time.perf_counter() - began
    learner = learners.SemiDecentralizedQ(product)
    out["model_bytes"] = game.team.nbytes
    out["table_bytes"] = learner.table_bytes(seeds)
    learner.train(seeds=[0], episodes=1)  # compile (or load the cache) outside the timing
    result = learner.train(seeds=range(seeds), episodes=episodes)
    out["steps_per_second"] = result.env_steps_per_second
    out["env_steps"] = result.env_steps
    out["rss"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--one", type=int, help=argparse.SUPPRESS)  # the child process: one size, JSON out
    args = parser.parse_args()
    if args.one is not None:
        print(json.dumps(measure(args.one, args.seeds, args.episodes)))
        return 0
    from tlkit.units import format_bytes

    rows = []
    for size in [0] + args.sizes:
        child = subprocess.run([sys.executable, __file__, "--one", str(size), "--seeds", str(args.seeds),
                                "--episodes", str(args.episodes)], capture_output=True, text=True, check=True)
        m = json.loads(child.stdout.strip().splitlines()[-1])
        if size == 0:
            rows.append(["baseline", "-", "-", "-", "-", "-", format_bytes(m["rss"])])
            continue
        rows.append([f"{size}x{size}", f"{m['team_seconds']:.2f}", f"{m['product_seconds']:.2f}",
                     format_bytes(m["model_bytes"]), format_bytes(m["table_bytes"]), f"{m['steps_per_second']:,.0f}",
                     format_bytes(m["rss"])])
    header = ["grid", "team build s", "product s", "model", f"Q-tables ({args.seeds} seeds)", "env steps/s",
              "peak RSS"]
    widths = [max(len(str(r[k])) for r in rows + [header]) for k in range(len(header))]
    print(f"## Large grids: 2 agents, slip 0.1, semi-decentralized, {args.seeds} seeds x {args.episodes} episodes "
          f"(horizon 4 x size; {os.cpu_count()} cores)\n")
    for r in [header, ["-" * w for w in widths]] + rows:
        print("  ".join(str(c).rjust(w) if k else str(c).ljust(w) for k, (c, w) in enumerate(zip(r, widths,
                                                                                              strict=True))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
