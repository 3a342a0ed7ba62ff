"""Benchmark of verify: exact bounded reachability (tlkit vs Storm) and rollouts + checks.

Prints two tables; not a timed test. Run: ``.venv/bin/python benchmarks/verify.py``
(``--quick`` for the 10^4 and 10^5 chains only, ``--no-rollouts`` to skip table 2,
``--sides 36 --no-rollouts --repeats 1`` for the 10^7-state chain; ``--scale`` for table 3 alone).

1. ``P=? [F<=H "accept"]`` on the chains ``tlkit verify --exact`` analyses: the chain a
   policy induces on a multi-agent grid product, built by :func:`verify.chain.induced_chain`
   from a :class:`verify.model.TeamModel` over a grid team (sparse per-agent transitions).
   Two agents on an ``n x n`` grid with slip 0.2;
   sites ``a`` (top right), ``b`` (bottom left), ``c`` (centre); about 4% of the other
   cells are hazards ``h``; the spec ``(!h U a) & (!h U b) & (!h U c)``, visit every site
   before anyone steps on a hazard (co-safe: a 9-state automaton, the subsets of {a, b,
   c} seen so far and the trap, whose accepting state is a sink, so "accepted within the
   horizon" is bounded reachability); agent 0 serves ``a`` and ``c``,
   agent 1 serves ``b`` and ``c``. The policy: each agent walks, around the hazards, to
   the nearest site it can serve that the automaton state says is still unserved (a
   table lookup per agent, vectorized). ``n`` is picked so that the reachable chain
   (automaton state included, accepted and trapped states collapsed into one each) has
   about 10^4, 10^5 and 10^6 states; the horizon is 3x the grid's diameter, a
   scenario-like step cap (the paper's 5x5 scenario allows 50 moves).

   Columns (medians; seconds): tlkit ``build`` (the induced chain) and ``check``
   (:func:`verify.reach.bounded_reachability`, numba kernel on every core, and on one
   core: Storm's sparse engine uses one); plain scipy (``H`` CSR products of the whole
   matrix); Storm (stormpy 2, precision 1e-12; ``build`` turns the same matrix into a
   sparse DTMC, ``check`` is ``model_checking``); the speed-ups of tlkit's check over
   Storm's and of build + check over Storm's build + check; the value and the largest
   difference among the three.
2. 10^5 rollouts plus every per-trace check (automaton verdict, robustness, their
   agreement) of a policy trained on the ``paper`` scenario (``tlkit train paper --algo
   semi --seeds 1``; ``--run DIR`` uses an existing run), in ``paper`` and in ``paper-slip``.
   "mean moves" is the mean first accepting step of the satisfied episodes.
3. ``--scale``: exact verification at scale, one process per row (:data:`SCALE_CASES`): the
   same generator (:func:`scene`, any side, one or two agents, any slip; agent 0 serves every
   site when alone) and courier policy, 10^3 rollouts, then ``exact_analysis`` with the default
   settings (the memory budget of :mod:`verify.budget`): the induced chain, its bounded
   reachability and the optimum, timed together and apart, beside Storm building and checking
   the same chain (``P=? [F<=H "accept"]``). Two agents without slip walk a single path: the
   chain has H + 1 states and the optimum over the 10^8 joint cells is refused by its limit.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
import time
from pathlib import Path

# This file is called verify.py: keep its own folder off the path so that `import verify`
# finds the package, and put the repository first so a clone runs as is.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
sys.path.insert(0, str(_HERE.parent))

import numpy as np  # noqa: E402

from benchmarks.timing import median_time  # noqa: E402
from tests.grid_policies import ACTION_DELTAS, grid_model  # noqa: E402

SPEC = "(!h U a) & (!h U b) & (!h U c)"
GOALS = ("a", "b", "c")
#: Grid sides whose induced chains have about 10^4, 10^5 and 10^6 states.
SIDES = (6, 11, 20)
#: Which agents serve which proposition.
CAPABLE = {"a": (0,), "b": (1,), "c": (0, 1), "h": (0, 1)}


def scene(n: int, slip: float = 0.2, hazards: float = 0.04, seed: int = 0, horizon: int | None = None,
          agents: int = 2):
    """The :class:`~verify.model.TeamModel` of the benchmark on an ``n x n`` grid (one agent: it serves all)."""
    import automata
    from tlkit import parse

    cell = lambda col, row: row * n + col  # noqa: E731
    sites = {"a": (cell(n - 1, 0),), "b": (cell(0, n - 1),), "c": (cell(n // 2, n // 2),)}
    start = [cell(0, 0), cell(n - 1, n - 1)][:agents]
    free = np.setdiff1d(np.arange(n * n), [s for v in sites.values() for s in v] + start)
    rng = np.random.default_rng(seed)
    sites["h"] = tuple(sorted(rng.choice(free, max(1, round(hazards * n * n)), replace=False).tolist()))
    capable = CAPABLE if agents == 2 else {p: (0,) for p in CAPABLE}
    return grid_model(n, n, start, sites, capable, slip=slip, fsa=automata.translate(SPEC), spec=parse(SPEC),
                      horizon=3 * 2 * (n - 1) if horizon is None else horizon)


def _distances(n: int, goals, blocked: np.ndarray) -> np.ndarray:
    """Moves from every cell to the nearest of ``goals`` around ``blocked`` cells (grid BFS)."""
    dist = np.full(n * n, np.inf)
    dist[list(goals)] = 0.0
    col, row = np.arange(n * n) % n, np.arange(n * n) // n
    for _ in range(n * n):  # relax until nothing changes: one array sweep per distance
        best = dist.copy()
        for dr, dc in ACTION_DELTAS:
            c2, r2 = col + dc, row + dr
            inside = (c2 >= 0) & (c2 < n) & (r2 >= 0) & (r2 < n)
            nxt = np.where(inside, r2 * n + c2, 0)
            best = np.where(inside & ~blocked, np.minimum(best, dist[nxt] + 1), best)
        if np.array_equal(best, dist):
            return dist
        dist = best
    return dist


class Courier:
    """Each agent walks to the nearest unserved site it can serve, around the hazards.

    ``act`` is one table lookup per agent: ``table[agent, q, cell]``.
    """

    def __init__(self, model) -> None:
        n, fsa, sites = model.layout.width, model.fsa, model.layout.sites
        table = np.asarray(fsa.transition_table())
        names = list(fsa.proposition_names)
        blocked = np.zeros(n * n, dtype=bool)
        blocked[list(sites["h"])] = True
        col, row = np.arange(n * n) % n, np.arange(n * n) // n
        nxt = np.stack([np.where((col + dc >= 0) & (col + dc < n) & (row + dr >= 0) & (row + dr < n),
                                 (row + dr) * n + col + dc, np.arange(n * n)) for dr, dc in ACTION_DELTAS], axis=1)
        agents = len(model.start)
        self.table = np.zeros((agents, table.shape[0], n * n), dtype=np.int64)
        for agent in range(agents):
            for q in range(table.shape[0]):
                mine = [p for p in GOALS if model.team.capable[agent, names.index(p)]]
                # a goal is unserved in q when seeing it alone moves the automaton on
                todo = [p for p in mine if table[q, 1 << names.index(p)] != q] or mine
                dist = _distances(n, [s for p in todo for s in sites[p]], blocked)
                ahead = np.where(blocked[nxt], np.inf, dist[nxt])
                self.table[agent, q] = np.argmin(ahead, axis=1)

    def act(self, cells: np.ndarray, q: np.ndarray) -> np.ndarray:
        return self.table[np.arange(cells.shape[1])[None, :], q[:, None], cells]


def plain_scipy(matrix, target, horizon, initial):
    x = target.astype(np.float64)
    for _ in range(horizon):
        x = matrix @ x
        x[target] = 1.0
    return float(x[initial])


def _one_core(function, *args, **kwargs):
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        return function(*args, **kwargs)
    finally:
        numba.set_num_threads(threads)


def chain_row(n: int, repeats: int) -> str:
    from verify import storm
    from verify.chain import induced_chain
    from verify.reach import bounded_reachability

    model = scene(n)
    policy = Courier(model)
    horizon = model.horizon
    t_build, chain = median_time(lambda: induced_chain(model, policy), repeats, budget=20.0)
    matrix, target, initial = chain.matrix, chain.accepting, chain.initial
    t_check, ours = median_time(lambda: bounded_reachability(matrix, target, horizon, initial=initial), repeats, budget=20.0)
    t_one, _ = median_time(lambda: _one_core(bounded_reachability, matrix, target, horizon, initial=initial), repeats, budget=20.0)
    t_plain, plain = median_time(lambda: plain_scipy(matrix, target, horizon, initial), repeats, budget=20.0)
    t_sbuild, dtmc = median_time(lambda: storm.build_dtmc(matrix, target, initial), repeats, budget=20.0)
    t_scheck, theirs = median_time(lambda: storm.check_bounded(dtmc, horizon), repeats, budget=20.0)
    values = (ours.probability, plain, theirs)
    diff = max(values) - min(values)
    flag = "" if diff <= 1e-9 else "  VALUES DIFFER"
    return (f"| {n:>2} | {chain.n_states:>9,} | {chain.n_transitions:>10,} | {horizon:>3} | {t_build:6.2f} | "
            f"{t_check:6.2f} | {t_one:6.2f} | {ours.iterations:>5} | {t_plain:6.2f} | {t_sbuild:6.2f} | "
            f"{t_scheck:7.2f} | {t_scheck / t_check:5.1f} ({t_scheck / t_one:.1f}) | "
            f"{(t_sbuild + t_scheck) / (t_build + t_check):6.1f} | {ours.probability:.10f} | {diff:8.1e} |{flag}")


def chain_table(sides, repeats: int) -> None:
    from verify.reach import bounded_reachability

    small = scene(4)
    from verify.chain import induced_chain

    warm = induced_chain(small, Courier(small))
    bounded_reachability(warm.matrix, warm.accepting, small.horizon)  # compile the kernels outside the timings
    print(f"Exact bounded reachability P=? [F<=H accept] of the induced chain, spec {SPEC} "
          f"(seconds, median of up to {repeats})")
    print()
    print("|  n |    states |        nnz |   H |  build |  check | check 1 core | iters |  scipy | storm build "
          "| storm check | x storm check (1 core) | x storm total |    P(accept) | max diff |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n in sides:
        print(chain_row(n, repeats), flush=True)


def rollout_table(episodes: int, run_dir: str | None) -> None:
    print()
    print(f"{episodes:,} rollouts + checks (automaton verdict, robustness, agreement) of a policy trained on "
          f"the paper scenario (seconds, median of 3)")
    with tempfile.TemporaryDirectory(prefix="tlkit-bench-") as scratch:
        run_dir = run_dir or _train_paper(scratch)
        if run_dir is not None:
            _rollout_rows(episodes, run_dir)


def _rollout_rows(episodes: int, run_dir: str) -> None:
    from verify.sources import load_run
    from verify.verifier import Settings, verify_policy

    print()
    print("| scenario | seconds | episodes/s | mean moves | satisfied | disagreements |")
    print("|---|---:|---:|---:|---:|---:|")
    for scenario in ("paper", "paper-slip"):
        run = load_run(run_dir, scenario=scenario)
        label, policy = run.policies[0]
        verify_policy(run.model, policy, np.random.default_rng(0), Settings(episodes=1000))  # warm caches

        def call(model=run.model, policy=policy, label=label):
            return verify_policy(model, policy, np.random.default_rng(1), Settings(episodes=episodes), label=label)

        seconds, verdict = median_time(call, 3, budget=20.0)
        moves = "-" if verdict.mean_first_accept is None else f"{verdict.mean_first_accept:.2f}"
        print(f"| {scenario} | {seconds:.3f} | {verdict.episodes / seconds:,.0f} | {moves} | "
              f"{verdict.satisfied:,} | {verdict.disagreements} |")


def _train_paper(scratch: str) -> str | None:
    from tlkit.cli import main

    folder = str(Path(scratch) / "paper")
    start = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):  # its training summary is not part of the table
        code = main(["train", "paper", "--algo", "semi", "--seeds", "1", "-o", folder])
    if code != 0:
        print(f"  skipped: 'tlkit train paper' exited with {code}")
        return None
    print(f"(trained in {time.perf_counter() - start:.1f} s: tlkit train paper --algo semi --seeds 1)")
    return folder


#: Rows of the scale table: (grid side, agents, slip). Two agents without slip walk one path.
SCALE_CASES = ((50, 1, 0.2), (100, 1, 0.2), (150, 1, 0.2), (100, 2, 0.0), (150, 2, 0.0))


def scale_row(n: int, agents: int, slip: float, episodes: int, storm_check: bool = True) -> str:
    """One row of the scale table, measured in this process (its peak RSS is the row's).

    tlkit's exact analysis (``exact_analysis`` with the default settings: the induced chain, its
    bounded reachability and the optimum), then Storm on the same chain (``build_dtmc`` +
    ``check_bounded``) and on the same product MDP's optimum where Storm's MDP is given, side by side.
    """
    import resource

    from verify import storm
    from verify.chain import induced_chain
    from verify.optimal import optimal_probability
    from verify.reach import bounded_reachability
    from verify.verifier import Settings, exact_analysis, verify_policy

    small = scene(4, agents=agents, slip=slip)  # compile the kernels outside the timings
    exact_analysis(small, Courier(small), verify_policy(small, Courier(small), np.random.default_rng(0),
                                                        Settings(episodes=10)))
    model = scene(n, agents=agents, slip=slip)
    policy = Courier(model)
    start = time.perf_counter()
    verdict = verify_policy(model, policy, np.random.default_rng(0), Settings(episodes=episodes))
    t_roll = time.perf_counter() - start
    start, cpu = time.perf_counter(), time.process_time()
    exact = exact_analysis(model, policy, verdict, Settings())
    t_exact, c_exact = time.perf_counter() - start, time.process_time() - cpu
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    start = time.perf_counter()
    chain = induced_chain(model, policy) if exact.chain_states is not None else None
    t_chain = time.perf_counter() - start
    t_check = t_opt = float("nan")
    theirs, t_storm = "-", "-"
    if chain is not None:
        start = time.perf_counter()
        bounded_reachability(chain.matrix, chain.accepting, model.horizon, initial=chain.initial)
        t_check = time.perf_counter() - start
        if storm_check:
            start = time.perf_counter()
            value = storm.check_bounded(storm.build_dtmc(chain.matrix, chain.accepting, chain.initial), model.horizon)
            t_storm = f"{time.perf_counter() - start:.2f}"
            theirs = f"{value:.6f}"
    if exact.optimal_probability is not None:
        start = time.perf_counter()
        optimal_probability(model)
        t_opt = time.perf_counter() - start
    value = "-" if exact.exact_probability is None else f"{exact.exact_probability:.6f}"
    best = "-" if exact.optimal_probability is None else f"{exact.optimal_probability:.6f}"
    states = "refused" if exact.chain_states is None else f"{exact.chain_states:,}"
    moves = "-" if exact.chain_transitions is None else f"{exact.chain_transitions:,}"
    note = (exact.exact_note or "").replace("exact analysis skipped: ", "").replace("optimal probability skipped: ", "")
    return (f"| {n}x{n} | {agents} | {slip:g} | {model.horizon} | {states} | {moves} | {value} | {best} | "
            f"{t_exact:.2f} ({c_exact:.2f}) | {t_chain:.2f} + {t_check:.2f} | {t_opt:.2f} | {t_storm} | {theirs} | {t_roll:.2f} | "
            f"{rss:,.0f} MB | {note.split(' (')[0]} |")


def scale_table(cases, episodes: int, storm_check: bool = True) -> None:
    import subprocess

    print()
    print(f"Exact verification at scale: the courier policy (H = 3x the diameter), tlkit verify --exact's work with "
          f"the default budget (wall and CPU seconds: the wall time includes waiting for a busy machine's cores) (exact_analysis: induced chain + bounded reachability + the optimum) beside Storm "
          f"checking the same chain; {episodes:,} rollouts before; one process per row (peak RSS)")
    print()
    print("| grid | agents | slip | H | chain states | transitions | exact P | optimum | tlkit exact s "
          "(cpu s) | chain + check s | optimum s | Storm build + check s | Storm P | rollouts s | peak RSS | note |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for n, agents, slip in cases:
        argv = [sys.executable, __file__, "--scale-row", str(n), str(agents), str(slip), str(episodes)]
        out = subprocess.run(argv + ([] if storm_check else ["--no-storm"]), capture_output=True, text=True,
                             check=False)
        print(out.stdout.strip() or f"| {n}x{n} | {agents} | failed: {out.stderr.strip().splitlines()[-1:]} |",
              flush=True)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="only the 10^4 and 10^5 chains")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per cell (default 3)")
    parser.add_argument("--episodes", type=int, default=100_000)
    parser.add_argument("--run", metavar="DIR", help="a run directory of the paper scenario (default: train one)")
    parser.add_argument("--no-rollouts", action="store_true", help="skip the rollout table")
    parser.add_argument("--scale", action="store_true",
                        help="only the scale table (grids of 50x50 to 150x150, one and two agents)")
    parser.add_argument("--sides", type=int, nargs="+", metavar="N",
                        help="grid sides of the chain table (default 6 11 20: 10^4 to 10^6 states; 36: 10^7)")
    parser.add_argument("--no-storm", action="store_true", help="scale table without Storm's columns")
    parser.add_argument("--scale-row", nargs=4, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.scale_row:
        n, agents, slip, episodes = args.scale_row
        print(scale_row(int(n), int(agents), float(slip), int(episodes), not args.no_storm))
        return
    if args.scale:
        scale_table(SCALE_CASES, 1_000, not args.no_storm)
        return
    if args.sides:
        chain_table(args.sides, args.repeats)
        return
    chain_table(SIDES[:2] if args.quick else SIDES, args.repeats)
    if not args.no_rollouts:
        rollout_table(args.episodes, args.run)


if __name__ == "__main__":
    main()
