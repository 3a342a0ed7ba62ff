"""Wall time of one tlkit command in this tree beside another checkout, the two run alternately.

Each round runs the command once in each tree, in turn (the order swapped every round, so a
load that drifts over the run falls on both alike), each time a new process with warm caches:
one run per tree is made first and not counted (it fills numba's cache and the OS file cache).
A tree runs as ``python -P -m tlkit ...`` with its own folder first on ``PYTHONPATH`` and as the
working directory, on this tree's interpreter and packages; ``-P`` keeps the working directory
of this script off the path (without it, ``python -m`` run from a checkout imports that checkout,
whatever ``PYTHONPATH`` says). ``{out}`` in the command is a new, not yet existing folder each run.

Usage (the issue's measure, and the start-up of two other commands)::

    nice -n 10 .venv/bin/python benchmarks/train_wall.py --peer /tmp/tree-13b5713 --rounds 7
    .venv/bin/python benchmarks/train_wall.py --peer /tmp/tree-13b5713 --rounds 7 -- --help
    .venv/bin/python benchmarks/train_wall.py --peer /tmp/tree-13b5713 --rounds 7 -- compile "F a & F b" -o {out}.json

``--profile`` runs ``tlkit train paper --algo semi --seeds 20`` of this tree ``--rounds`` times with a
timer around each phase (imports, the translation, numba's cache load, the kernel, the figures, the
files) and prints the median seconds of each; the phases add up to the command's wall time.

Each run gets a warm bytecode cache (``PYTHONPYCACHEPREFIX`` in a scratch folder, outside both trees,
filled by the uncounted first run; ``PYTHONDONTWRITEBYTECODE`` is dropped), as an installed package has;
``--no-bytecode`` measures without one (every run compiles the trees' modules from source).

``--learners`` instead times this tree's ``tlkit train paper --algo semi`` beside ``--algo centralized``
(alternately, 20 seeds) and prints the ratio of their median env steps to optimality (stable and K-rule,
from the runs' ``summary.json``), of their kernels' seconds per env step (the same training in this
process, the kernel loaded beforehand), the time to optimality these two give (steps to optimality x
seconds per step: the seeds train together in one kernel, so no seed's own time is measured), of their
``train_seconds`` (numba's cache load included) and of the whole command's wall time.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
TRAIN = ["train", "paper", "--algo", "semi", "--seeds", "20", "-o", "{out}"]


def run_once(tree: Path, command: list[str], scratch: Path, extra_env: dict[str, str] | None = None
             ) -> tuple[float, float, Path]:
    """Wall seconds and CPU seconds (user + system, its child processes included) of one ``tlkit`` process in
    ``tree``, and the folder ``{out}`` stood for."""
    out = Path(tempfile.mkdtemp(dir=scratch)) / "run"
    argv = [sys.executable, "-P", "-m", "tlkit", *(a.replace("{out}", str(out)) for a in command)]
    env = _with_bytecode({**os.environ, **(extra_env or {}), "PYTHONPATH": str(tree)}, scratch)
    cpu = _children_cpu()
    start = time.perf_counter()
    child = subprocess.run(argv, cwd=tree, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    cpu = _children_cpu() - cpu
    if child.returncode != 0:
        raise SystemExit(f"{tree}: {' '.join(command)} exited {child.returncode}:\n{child.stderr[-2000:]}")
    return seconds, cpu, out


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def compare(trees: dict[str, Path], command: list[str], rounds: int, here_env: dict[str, str]) -> None:
    """Median wall and CPU seconds of ``command`` in each tree over ``rounds`` alternating rounds; prints a table."""
    times: dict[str, list[float]] = {name: [] for name in trees}
    cpus: dict[str, list[float]] = {name: [] for name in trees}
    with tempfile.TemporaryDirectory(prefix="train-wall-") as scratch:
        envs = {name: here_env if tree == HERE else {} for name, tree in trees.items()}
        for name, tree in trees.items():  # warm-up, not counted
            run_once(tree, command, Path(scratch), envs[name])
        names = list(trees)
        for r in range(rounds):
            for name in names if r % 2 == 0 else names[::-1]:
                wall, cpu, _ = run_once(trees[name], command, Path(scratch), envs[name])
                times[name].append(wall)
                cpus[name].append(cpu)
    print(f"command: tlkit {' '.join(command)}   ({rounds} rounds, alternating; "
          f"load average {os.getloadavg()[0]:.1f} at the end; "
          f"{'warm' if BYTECODE else 'no'} bytecode cache)")
    if here_env:
        print(f"  this tree with {' '.join(f'{k}={v}' for k, v in here_env.items())}")
    for name, values in times.items():
        print(f"  {name:<40} wall median {statistics.median(values):6.3f} s (runs {' '.join(f'{v:.2f}' for v in values)})"
              f"   CPU median {statistics.median(cpus[name]):6.3f} s")
    wall = statistics.median(times[names[0]]) / statistics.median(times[names[1]])
    cpu = statistics.median(cpus[names[0]]) / statistics.median(cpus[names[1]])
    print(f"  ratio this tree / peer: wall {wall:.3f}, CPU {cpu:.3f}")


def learners(rounds: int) -> None:
    """This tree's semi and centralized learners on ``paper``: wall, training seconds and env-step ratios."""
    keys = ("wall", "train", "steps", "stable", "k")
    rows: dict[str, dict[str, list[float]]] = {algo: {k: [] for k in keys} for algo in ("semi", "centralized")}
    with tempfile.TemporaryDirectory(prefix="train-wall-") as scratch:
        for algo in rows:  # warm-up, not counted
            run_once(HERE, _train(algo), Path(scratch))
        for r in range(rounds):
            for algo in ("semi", "centralized") if r % 2 == 0 else ("centralized", "semi"):
                seconds, _, out = run_once(HERE, _train(algo), Path(scratch))
                summary = json.loads((out / "summary.json").read_text())
                for key, value in zip(keys, (seconds, summary["train_seconds"], summary["env_steps"],
                                             _median_censored(summary["steps_to_optimal"]),
                                             _median_censored(summary["steps_to_optimal_k"])), strict=True):
                    rows[algo][key].append(value)
        for r in range(rounds):  # the kernels alone, loaded beforehand, in this process
            for algo in ("semi", "centralized") if r % 2 == 0 else ("centralized", "semi"):
                rows[algo].setdefault("kernel", []).append(_kernel_seconds(algo, rows[algo]["steps"][0]))
    print(f"tlkit train paper --seeds 20, this tree ({rounds} rounds, alternating; "
          f"load average {os.getloadavg()[0]:.1f} at the end)")
    med = {algo: {k: statistics.median(v) for k, v in row.items()} for algo, row in rows.items()}
    for algo, m in med.items():
        print(f"  {algo:<12} command wall {m['wall']:6.2f} s   train_seconds {m['train']:6.3f} s (numba's cache load "
              f"included)   kernel alone {m['kernel']:6.3f} s for {m['steps']:,.0f} env steps "
              f"({m['kernel'] / m['steps'] * 1e6:.2f} us/step)   median env steps to optimality: stable "
              f"{m['stable']:,.0f}, K-rule {m['k']:,.0f}")
    semi, cent = med["semi"], med["centralized"]
    cost = (cent["kernel"] / cent["steps"]) / (semi["kernel"] / semi["steps"])
    print(f"  centralized / semi: env steps to optimality {cent['stable'] / semi['stable']:.2f}x (stable), "
          f"{cent['k'] / semi['k']:.2f}x (K-rule); kernel time per env step {cost:.2f}x; so time to optimality "
          f"{cost * cent['stable'] / semi['stable']:.2f}x (stable), {cost * cent['k'] / semi['k']:.2f}x (K-rule); "
          f"training seconds {cent['train'] / semi['train']:.2f}x; command wall {cent['wall'] / semi['wall']:.2f}x")


_KERNEL = """
import json, sys, time
from learners.analysis.optimum import known_optimum
from learners.model.game import make_game
from learners.model.scenario import load_scenario
from learners.runs.rundir import LEARNERS

learner = LEARNERS[sys.argv[1]](make_game(load_scenario("paper")))
learner.train([0], episodes=1)  # numba's cache load, not counted
start = time.perf_counter()
result = learner.train(list(range(20)), stop="converged", optimum=known_optimum(learner.product)[0])
print(json.dumps({"seconds": time.perf_counter() - start, "env_steps": result.env_steps}))
"""


def _kernel_seconds(algo: str, env_steps: float) -> float:
    """Seconds of the training ``tlkit train paper --algo ALGO --seeds 20`` does, its kernel loaded beforehand
    (in a new process of this tree)."""
    child = subprocess.run([sys.executable, "-P", "-c", _KERNEL, algo], cwd=HERE, capture_output=True, text=True,
                           check=True, env={**os.environ, "PYTHONPATH": str(HERE)})
    measured = json.loads(child.stdout)
    if measured["env_steps"] != env_steps:
        raise SystemExit(f"{algo}: {measured['env_steps']} env steps here, {env_steps:.0f} in the command")
    return measured["seconds"]


#: The driver of ``--profile``: runs ``tlkit ARGS`` in this process with a timer around each phase's function
#: and prints the phases' seconds as JSON (to stderr: the command's own output is discarded).
_PHASES = r"""
import json, os, sys, time
seconds = {"start-up": time.time() - float(os.environ["TRAIN_WALL_SPAWNED"])}
began = time.perf_counter()

def timed(owner, name, label):
    function = getattr(owner, name)
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            seconds[label] = seconds.get(label, 0.0) + time.perf_counter() - start
    setattr(owner, name, wrapper)

def imported(label, name):
    start = time.perf_counter()
    __import__(name)
    seconds[label] = time.perf_counter() - start

import gc
gc.disable()  # as the program loads a command's modules (tlkit.cli._load), with the collector off
imported("numpy", "numpy")
imported("numba", "numba")
imported("project", "learners.runs.rundir")
imported("command", "learners.commands.train")
gc.freeze()
gc.enable()
import learners.runs.rundir as rundir, learners.qlearning.training as training, learners.analysis.figures as figures
timed(rundir, "make_game", "game")
timed(rundir, "known_optimum", "optimum")
timed(training, "_compile", "load")
timed(training, "call_interruptibly", "training")
timed(rundir, "write_run", "write")
timed(figures, "save_figure", "figures")
timed(figures, "draw_learning_curves", "figures")
timed(figures, "draw_rollout", "figures")
timed(rundir, "summarize", "summary")
from tlkit.cli import _main
start = time.perf_counter()
_main(sys.argv[1:], program=True)
seconds["main"] = time.perf_counter() - start
seconds["driver"] = time.perf_counter() - began
print(json.dumps(seconds), file=sys.stderr)
from tlkit.cli import _end  # how the tlkit program exits
_end(0)
"""

#: ``--profile`` rows: name -> its seconds, from the driver's timers (exclusive: the rows add up to the wall).
PHASES = {
    "interpreter start-up (before the first import)": lambda t: t["start-up"],
    "interpreter exit": lambda t: t["wall"] - t["start-up"] - t["driver"],
    "numpy": lambda t: t["numpy"],
    "numba (import)": lambda t: t["numba"],
    "tlkit, learners, automata, verify, Spot (import)": lambda t: t["project"] + t["command"],
    "scenario and game (Spot's translation)": lambda t: t["game"],
    "exact optimum": lambda t: t["optimum"],
    "numba's cache load of the kernel": lambda t: t["load"],
    "the kernel (training)": lambda t: t["training"] - t["load"],
    "figures (curves.svg, trajectory.svg)": lambda t: t.get("figures", 0.0),
    "summary (metrics, reward alignment)": lambda t: t["summary"],
    "the other files (policy, history, curves, ...)": lambda t: t["write"] - t.get("figures", 0.0) - t["summary"],
    "the rest (arguments, report, staging)": lambda t: t["driver"] - t["numpy"] - t["numba"] - t["project"]
    - t["command"]
    - t["game"] - t["optimum"] - t["training"] - t["write"],
}


def profile(here_env: dict[str, str], rounds: int) -> None:
    """``tlkit train paper --algo semi --seeds 20`` of this tree, ``rounds`` times (after one run not counted):
    the median wall seconds of each phase (timers around its functions; the phases add up to the wall)."""
    runs = []
    with tempfile.TemporaryDirectory(prefix="train-wall-") as scratch:
        env = _with_bytecode({**os.environ, **here_env, "PYTHONPATH": str(HERE)}, Path(scratch))
        for r in range(rounds + 1):
            command = [a.replace("{out}", str(Path(scratch) / f"run{r}")) for a in TRAIN]
            start = time.perf_counter()
            child = subprocess.run([sys.executable, "-P", "-c", _PHASES, *command], cwd=HERE,
                                   env={**env, "TRAIN_WALL_SPAWNED": repr(time.time())}, capture_output=True,
                                   text=True, check=True)
            wall = time.perf_counter() - start
            if r:
                runs.append({**json.loads(child.stderr.strip().splitlines()[-1]), "wall": wall})
    print(f"tlkit {' '.join(TRAIN)}, this tree"
          + (f" with {' '.join(f'{k}={v}' for k, v in here_env.items())}" if here_env else "")
          + f": median of {rounds} runs per phase (load average {os.getloadavg()[0]:.1f} at the end)")
    wall = statistics.median(t["wall"] for t in runs)
    for name, part in PHASES.items():
        seconds = statistics.median(part(t) for t in runs)
        print(f"  {name:<52} {seconds:6.3f} s  {100 * seconds / wall:5.1f}%")
    print(f"  {'the whole command (wall)':<52} {wall:6.3f} s")


def _with_bytecode(env: dict[str, str], scratch: Path) -> dict[str, str]:
    """``env`` with a warm Python bytecode cache: ``PYTHONDONTWRITEBYTECODE`` (which makes every run compile
    the trees' modules from source again) dropped, and the cache kept in ``scratch`` (``PYTHONPYCACHEPREFIX``),
    outside both trees. The warm-up runs fill it; unless --no-bytecode."""
    if not BYTECODE:
        return env
    env = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPYCACHEPREFIX": str(scratch / "pycache")}


#: Whether the runs get a warm bytecode cache (:func:`_with_bytecode`); --no-bytecode clears it.
BYTECODE = True


def _train(algo: str) -> list[str]:
    return ["train", "paper", "--algo", algo, "--seeds", "20", "-o", "{out}"]


def _median_censored(values: list) -> float:
    """Median with never-converged seeds (None) counted as infinitely late."""
    return statistics.median([float("inf") if v is None else v for v in values])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--peer", metavar="TREE", help="the other checkout (e.g. a worktree of commit 13b5713)")
    parser.add_argument("--rounds", type=int, default=5, help="alternating rounds (default 5)")
    parser.add_argument("--learners", action="store_true", help="semi beside centralized in this tree instead")
    parser.add_argument("--profile", action="store_true", help="where a train's time goes in this tree instead")
    parser.add_argument("--no-bytecode", action="store_true",
                        help="no bytecode cache: each run compiles the trees' modules again (as with "
                             "PYTHONDONTWRITEBYTECODE=1)")
    parser.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                        help="set in this tree's runs only, e.g. NUMBA_DEBUG_CACHE=1 (repeatable)")
    parser.add_argument("command", nargs="*", help="the tlkit arguments after --, default: " + " ".join(TRAIN))
    args = parser.parse_args()
    here_env = dict(item.split("=", 1) for item in args.env)
    global BYTECODE
    BYTECODE = not args.no_bytecode
    if args.learners:
        learners(args.rounds)
        return
    if args.profile:
        profile(here_env, args.rounds)
        return
    if not args.peer:
        parser.error("--peer TREE is needed (or --learners)")
    trees = {f"this tree ({HERE})": HERE, f"peer ({args.peer})": Path(args.peer).resolve()}
    compare(trees, args.command or TRAIN, args.rounds, here_env)


if __name__ == "__main__":
    main()
