"""The semi-decentralized learner (or, ``--algo centralized``, the other) on the shipped teams, beside each team's
optimum. Not a timed test.

Per scenario: the optimum and how it was found (:func:`learners.analysis.optimum.known_optimum`), the
greedy makespans of the tables that seeds ``--first`` .. ``--first + --seeds - 1`` return, each stopping as
``tlkit train``'s do (``--set 'learning.stop="never"'``: every episode), with the scenario's own settings (``--set KEY=VALUE``, a dotted scenario key with a TOML value, changes one), and
how many are within 1.1x of the optimum. Where the team slips, the optimum is a probability: the exact
probability that each greedy policy satisfies the spec within the step cap, beside the best any policy
reaches. From the repository root:

    .venv/bin/python benchmarks/teams.py --first 3000 --seeds 100
    .venv/bin/python benchmarks/teams.py --scenarios eight-agents --set learning.crm=false --seeds 20
    .venv/bin/python benchmarks/teams.py --scenarios frozenlake-two --first 100 --seeds 10 --set learning.alpha=0.05
    .venv/bin/python benchmarks/teams.py --scenarios frozenlake-two --seeds 10 --algo centralized
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections import Counter

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from learners.analysis.alignment import greedy_satisfaction  # noqa: E402
from learners.analysis.optimum import known_optimum  # noqa: E402
from learners.model.game import make_game  # noqa: E402
from learners.model.policy import Policy  # noqa: E402
from learners.model.scenario import load_scenario  # noqa: E402
from learners.runs.rundir import LEARNERS  # noqa: E402
from learners.spec.product import Product  # noqa: E402
from tlkit.commands.arguments import setting  # noqa: E402

TEAMS = ("three-agents", "four-agents", "eight-agents", "frozenlake-two")


def measure(name: str, seeds: range, changes: list[tuple[str, object]], algo: str = "semi") -> str:
    scenario = load_scenario(name, changes)  # a change means what the same key in the file means
    product = Product(make_game(scenario))
    optimum, method = known_optimum(product)
    began = time.perf_counter()
    learner = LEARNERS[algo](product)
    result = learner.train(seeds=seeds, stop=learner.hyperparameters.command_stop(), optimum=optimum)
    seconds = time.perf_counter() - began
    spans = [int(g) for g in result.final_makespan]
    counts = ", ".join(f"{'none' if g < 0 else g} ({n})" for g, n in sorted(Counter(spans).items()))
    within = sum(0 < g <= 1.1 * optimum for g in spans) if optimum is not None else 0
    line = (f"{name} ({algo}): optimum {optimum} ({method}); greedy makespans {counts}; within 1.1x {within}/{len(spans)}; "
            f"{result.episodes:,} episodes, {seconds:.0f} s")
    found = greedy_satisfaction(product, [Policy.from_result(result, i) for i in range(len(spans))])
    if found is not None:
        achieved, best = found
        line += (f"\n  with slip, exact probability of satisfying the spec in time: best {best:.4f}; greedy median "
                 f"{statistics.median(achieved):.4f} (min {min(achieved):.4f}, max {max(achieved):.4f}), "
                 f"within 0.9x of the best {sum(a >= 0.9 * best for a in achieved)}/{len(achieved)}")
    return line


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=list(TEAMS), metavar="NAME")
    parser.add_argument("--algo", choices=sorted(LEARNERS), default="semi")
    parser.add_argument("--first", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--seeds", type=int, default=20, help="number of seeds (default 20)")
    parser.add_argument("--set", action="append", default=[], type=setting, metavar="KEY=VALUE",
                        help="change a scenario setting, e.g. learning.crm=false (repeatable)")
    args = parser.parse_args()
    changes = args.set
    for name in args.scenarios:
        print(measure(name, range(args.first, args.first + args.seeds), changes, args.algo), flush=True)


if __name__ == "__main__":
    main()
