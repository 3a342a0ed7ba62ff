"""Is a layout's optimum within reach of the semi-decentralized learner's policies? Not a timed test.

The optimum ``benchmarks/layouts.py`` scores against (:func:`learners.analysis.optimum.optimal_makespan`)
is a breadth-first search over joint states: a plan in it may have an agent act differently at two
visits of the same (own cell, automaton state), e.g. wait one step by bumping into a wall and then
move on. An agent of Algorithm 1 holds one greedy action per (own cell, automaton state), so it
cannot follow such a plan. This script searches, depth first on nominal moves, for a plan of the
optimum's length in which every agent's action is a function of (own cell, automaton state), and
prints per layout whether there is one (``unknown`` when the search passes ``--nodes``).

Teams whose joint space is too large for that search (``--scenarios``) are judged on the plan of
:func:`learners.analysis.optimum.assignment_plan` instead: each agent takes a fastest route through its
tasks of the best assignment, which reaches the assignment optimum (itself exact). If, rolled out, no agent
meets one (own cell, automaton state) twice with two different actions, Algorithm 1's tables can hold it.
From the repository root:

    .venv/bin/python benchmarks/own_state_plans.py --limit 8
    .venv/bin/python benchmarks/own_state_plans.py --layouts learners/layouts/heldout
    .venv/bin/python benchmarks/own_state_plans.py --scenarios three-agents four-agents eight-agents
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from learners.analysis.optimum import assignment_plan, known_optimum, optimal_makespan  # noqa: E402
from learners.model.game import make_game  # noqa: E402
from learners.model.grid import GridGame  # noqa: E402
from learners.model.scenario import load_scenario  # noqa: E402
from learners.spec.product import Product  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


class _Budget(Exception):
    pass


def own_state_plan(product: Product, depth: int, nodes: int) -> bool:
    """Whether some plan of at most ``depth`` steps reaches acceptance with each agent's action a function of
    its (own cell, automaton state) along the way. Raises :class:`_Budget` past ``nodes`` search nodes."""
    team = product.team
    joints = list(itertools.product(*[range(k) for k in team.action_shape]))
    count = [0]

    def search(cells: np.ndarray, q: np.ndarray, t: int, chosen: list[dict]) -> bool:
        count[0] += 1
        if count[0] > nodes:
            raise _Budget
        keys = [(int(cells[0, i]), int(q[0])) for i in range(team.n_agents)]
        for joint in joints:
            if any(chosen[i].get(keys[i], joint[i]) != joint[i] for i in range(team.n_agents)):
                continue
            new = product.nominal_step(cells, np.array([joint]))
            q2 = product.advance(q, new)
            if product.accepting[q2[0]]:
                return True
            if product.trap[q2[0]] or t + 1 == depth:
                continue
            if search(new, q2, t + 1, [{**chosen[i], keys[i]: joint[i]} for i in range(team.n_agents)]):
                return True
        return False

    cells, q = product.initial(1)
    return search(cells, q, 0, [{} for _ in range(team.n_agents)])


def assignment_plan_is_own_state(product: Product) -> tuple[int, bool] | None:
    """The assignment plan's makespan, and whether it reaches acceptance then with each agent's action a function
    of its (own cell, automaton state) along the way; None where there is no assignment plan."""
    found = assignment_plan(product)
    if found is None:
        return None
    span, actions = found
    chosen: list[dict] = [{} for _ in range(product.team.n_agents)]
    cells, q = product.initial(1)
    for t in range(span):
        for i in range(product.team.n_agents):
            key = (int(cells[0, i]), int(q[0]))
            if chosen[i].setdefault(key, int(actions[t, i])) != actions[t, i]:
                return span, False
        cells = product.nominal_step(cells, actions[t:t + 1])
        q = product.advance(q, cells)
    return span, bool(product.accepting[q[0]])


def scenarios(names: list[str]) -> None:
    for name in names:
        product = Product(make_game(load_scenario(name)))
        optimum, method = known_optimum(product)
        found = assignment_plan_is_own_state(product)
        if found is None:
            print(f"{name:14} optimum {optimum} ({method}): no assignment plan (not a conjunction of F tasks)")
            continue
        span, own = found
        print(f"{name:14} optimum {optimum} ({method}); the assignment plan takes {span} steps: "
              + ("an own-state plan, Algorithm 1 can be optimal" if own else
                 "not an own-state plan as it stands (unknown whether another is)"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--layouts", type=Path, default=ROOT / "learners" / "layouts" / "train")
    parser.add_argument("--limit", type=int, default=None, help="only the first N layouts")
    parser.add_argument("--nodes", type=int, default=200_000, help="search nodes per layout (default 200,000)")
    parser.add_argument("--scenarios", nargs="+", metavar="NAME",
                        help="scenarios (built-in names or TOML files) judged on their assignment plan instead")
    args = parser.parse_args()
    if args.scenarios:
        scenarios(args.scenarios)
        return
    reachable = unreachable = unknown = 0
    for path in sorted(args.layouts.glob("*.toml"))[:args.limit]:
        product = Product(GridGame(load_scenario(path)))
        optimum = optimal_makespan(product)
        if optimum is None:
            print(f"{path.stem:12} no optimum known")
            continue
        try:
            found = own_state_plan(product, optimum, args.nodes)
        except _Budget:
            unknown += 1
            print(f"{path.stem:12} optimum {optimum:>2}: unknown (over {args.nodes:,} nodes)")
            continue
        reachable += found
        unreachable += not found
        print(f"{path.stem:12} optimum {optimum:>2}: " + ("an own-state plan reaches it" if found else
              f"no own-state plan of {optimum} steps (Algorithm 1 cannot be optimal here)"))
    print(f"\n{reachable} reachable, {unreachable} not reachable by own-state plans, {unknown} unknown")


if __name__ == "__main__":
    main()
