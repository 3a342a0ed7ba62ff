"""How long Ctrl-C takes to stop training, in this tree beside another checkout (the code before a change).

Prints a table; not a timed test. Run from the repository root:

    git worktree add /tmp/tree-base 0470e30        # the code before training ran in stoppable threads
    nice -n 10 .venv/bin/python benchmarks/interrupts.py --other /tmp/tree-base
    nice -n 10 .venv/bin/python benchmarks/interrupts.py --other /tmp/tree-base --cases "verify iteration"

Each case is a fresh process (``PYTHONPATH`` puts the tree's code first; both trees run on this
tree's interpreter and packages) that builds a learner on ``paper``, says it is ready, and calls
``train(interruptible=True)``. SIGINT is sent ``--delay`` seconds later; the latency is from the
signal to ``train`` returning (both clocks are the machine's wall clock). Cases:

* ``long episode``: the spec ``F (a & b & c)``, which two agents never satisfy, and a horizon of
  10^12 steps: one episode would run for hours;
* ``cold compile``: the first call with an empty numba cache (``NUMBA_CACHE_DIR``), signalled
  while numba compiles; the cold compilation's own duration is printed beside it;
* ``short episodes``: 10^6 episodes of the shipped settings (chunks of about 0.25 s);
* ``verify iteration``: not training but verify's compiled value iteration
  (:func:`verify.reach.bounded_reachability`), one call of 3,000,000 steps on a 2,000-state chain whose
  values never settle (seconds); the latency is until the call raises ``KeyboardInterrupt``.

A process that has not returned ``--timeout`` seconds after the signal is killed and shown as such.
The last row is the command line: SIGINT 0.3 s after ``python -m tlkit train paper`` started
(in its imports), its exit status and whether it printed a traceback.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time

_CHILD = r"""
import sys, time
import learners
case = sys.argv[1]
scenario = learners.load_scenario("paper")
if case == "long episode":
    scenario = scenario.with_changes(spec="F (a & b & c)", horizon=10**12)
episodes = 10**6 if case == "short episodes" else 1
learner = learners.SemiDecentralizedQ(learners.GridGame(scenario))
print("ready", flush=True)
began = time.time()
result = learner.train([0], episodes=episodes, interruptible=True, stop="never")
print(f"returned {time.time():.6f} {time.time() - began:.3f} {result.episodes}", flush=True)
"""


sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from tests.test_signals import LONG_CHAIN  # noqa: E402  (the test's chain: one compiled iteration of seconds)

#: verify's compiled value iteration, one call of 3,000,000 steps that never settles.
_VERIFY_CHILD = LONG_CHAIN + r"""
began = time.time()
try:
    bounded_reachability(chain, target, 3_000_000, engine="numba")
except KeyboardInterrupt:
    pass
print(f"returned {time.time():.6f} {time.time() - began:.3f} -", flush=True)
"""


def _sigint_default() -> None:
    """In the child: Ctrl-C's default back (a shell's background job inherits SIGINT ignored, and Python keeps that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _case(tree: str, case: str, delay: float | None, timeout: float, cache: str | None) -> tuple[str, str]:
    env = {**os.environ, "PYTHONPATH": tree}
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = cache
    program = _VERIFY_CHILD if case == "verify iteration" else _CHILD
    child = subprocess.Popen([sys.executable, "-c", program, case], cwd=tree, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_default)
    assert child.stdout is not None
    if child.stdout.readline().strip() != "ready":
        child.kill()
        return "did not start", child.communicate()[1].strip()[-200:]
    sent = None
    if delay is not None:
        time.sleep(delay)
        sent = time.time()
        child.send_signal(signal.SIGINT)
    try:
        out, _ = child.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        child.kill()
        child.communicate()
        return f"> {timeout:g} s (killed)", ""
    words = out.split()
    if len(words) < 4 or words[0] != "returned":
        return f"ended without returning (status {child.returncode})", ""
    returned, took, episodes = float(words[1]), float(words[2]), words[3]
    if episodes == "-":  # verify's iteration: no episodes
        return (f"{took:.2f} s" if sent is None else f"{returned - sent:.3f} s"), ""
    if sent is None:
        return f"{took:.2f} s", f"{episodes} episode(s)"
    return f"{returned - sent:.3f} s", f"{episodes} episode(s) kept"


def _startup(tree: str) -> str:
    env = {**os.environ, "PYTHONPATH": tree}
    with tempfile.TemporaryDirectory() as folder:
        child = subprocess.Popen([sys.executable, "-m", "tlkit", "train", "paper", "-o", "run"], cwd=folder, env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                 preexec_fn=_sigint_default)
        time.sleep(0.3)
        child.send_signal(signal.SIGINT)
        err = child.communicate(timeout=60)[1]
    return f"status {child.returncode}, {'a traceback' if 'Traceback' in err else repr(err.strip()[:60])}"


_CASES = ("long episode", "cold compile", "short episodes", "verify iteration")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--other", required=True, help="another checkout (e.g. the commit before the change)")
    parser.add_argument("--delay", type=float, default=3.0, help="seconds from 'ready' to SIGINT (default 3)")
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds a process may take after it (default 30)")
    parser.add_argument("--cases", nargs="+", choices=_CASES, default=list(_CASES), metavar="CASE",
                        help=f"the cases to run (default: all of {', '.join(repr(c) for c in _CASES)})")
    args = parser.parse_args()
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    trees = (("other", os.path.abspath(args.other)), ("this", here))
    rows = []
    for case in args.cases:
        for name, tree in trees:
            with tempfile.TemporaryDirectory() as cache:
                latency, kept = _case(tree, case, args.delay, args.timeout, cache if case == "cold compile" else None)
                extra = ""
                if case == "cold compile":  # the compilation's own time, uninterrupted, on another empty cache
                    with tempfile.TemporaryDirectory() as fresh:
                        extra = f"cold compile alone: {_case(tree, case, None, 600, fresh)[0]}"
                elif case == "verify iteration":  # the call's own time, uninterrupted
                    extra = f"uninterrupted: {_case(tree, case, None, 600, None)[0]}"
            rows.append((case, name, latency, kept, extra))
    for name, tree in trees:
        rows.append(("start-up (CLI)", name, _startup(tree), "", ""))
    print(f"## SIGINT {args.delay:g} s into training on paper (or verify's iteration): time until train() returns "
          f"({os.cpu_count()} cores; other = {args.other})\n")
    print("| case | tree | latency | episodes | note |\n|---|---|---|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
