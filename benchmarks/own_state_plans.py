"""Is a layout's optimum within reach of the semi-decentralized learner's policies? Not a timed test.

The optimum ``benchmarks/layouts.py`` scores against (:func:`learners.analysis.optimum.optimal_makespan`)
is a breadth-first search over joint states: a plan in it may have an agent act differently at two
visits of the same (own cell, automaton state), e.g. wait one step by bumping into a wall and then
move on. An agent of Algorithm 1 holds one greedy action per (own cell, automaton state), so it
cannot follow such a plan. This script searches for the shortest plan in which every agent's action
is a function of (own cell, automaton state): depth first on nominal moves with the exact joint
distance to acceptance as a lower bound (iterative deepening from the joint optimum), a joint state
met twice on one path being a loop (a deterministic policy repeats it forever). It prints per layout
the joint optimum and the best own-state plan (``unknown`` past ``--nodes`` at some depth), and the
share of layouts whose optimum an own-state plan reaches. From the repository root:

    .venv/bin/python benchmarks/own_state_plans.py --limit 8
    .venv/bin/python benchmarks/own_state_plans.py --layouts learners/layouts/heldout
    .venv/bin/python benchmarks/own_state_plans.py --set grid.stay=true      # with the stay action
    .venv/bin/python benchmarks/own_state_plans.py --scenarios three-agents four-agents eight-agents

Teams whose joint space is too large for that search (``--scenarios``) are judged on the plan of
:func:`learners.analysis.optimum.assignment_plan` instead: each agent takes a fastest route through its
tasks of the best assignment, which reaches the assignment optimum (itself exact). If, rolled out, no agent
meets one (own cell, automaton state) twice with two different actions, Algorithm 1's tables can hold it.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from learners.analysis.optimum import assignment_plan, known_optimum  # noqa: E402
from learners.model.game import make_game  # noqa: E402
from learners.model.grid import GridGame  # noqa: E402
from learners.model.scenario import load_scenario  # noqa: E402
from learners.spec.product import Product  # noqa: E402
from tlkit.commands.arguments import setting  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


class _Budget(Exception):
    pass


class JointGraph:
    """Every (joint cell, automaton state) of a product on nominal moves: successors and distance to acceptance."""

    def __init__(self, product: Product) -> None:
        team = product.team
        self.product = product
        self.n_agents = team.n_agents
        self.n_q = product.n_states
        self.joints = list(itertools.product(*[range(k) for k in team.action_shape]))
        cells = np.array(list(itertools.product(*[range(n) for n in team.state_shape])), dtype=np.int64)
        self.cells = cells
        n_j = len(cells)
        size = n_j * self.n_q
        self.succ = np.empty((size, len(self.joints)), dtype=np.int64)
        q_all = np.repeat(np.arange(self.n_q), n_j)  # state s = q * n_j + j
        c_all = np.tile(cells, (self.n_q, 1))
        for a, joint in enumerate(self.joints):
            new = product.nominal_step(c_all, np.tile(np.array(joint), (size, 1)))
            q2 = product.advance(q_all, new)
            self.succ[:, a] = q2 * n_j + team.joint_index(new)
        self.accepting = product.accepting[q_all]
        self.trap = product.trap[q_all] & ~self.accepting
        # distance to acceptance: backward breadth-first search (inf where unreachable)
        self.dist = np.full(size, np.inf)
        self.dist[self.accepting] = 0
        frontier = self.accepting.copy()
        depth = 0
        while frontier.any():
            depth += 1
            hit = frontier[self.succ].any(axis=1) & np.isinf(self.dist) & ~self.trap
            self.dist[hit] = depth
            frontier = hit
        start_cells, q0 = product.initial(1)
        self.start = int(q0[0]) * n_j + int(team.joint_index(start_cells)[0])
        self.n_j = n_j

    def own_plan(self, depth: int, nodes: int) -> bool:
        """Whether a plan of at most ``depth`` steps reaches acceptance with every agent's action a function of
        its (own cell, automaton state). Raises :class:`_Budget` past ``nodes`` search nodes."""
        count = [0]
        n = self.n_agents
        on_path: set[int] = set()

        def search(s: int, t: int, chosen: list[dict]) -> bool:
            count[0] += 1
            if count[0] > nodes:
                raise _Budget
            q, j = divmod(s, self.n_j)
            keys = [(int(self.cells[j, i]), q) for i in range(n)]
            options = []
            for a, joint in enumerate(self.joints):
                if any(chosen[i].get(keys[i], joint[i]) != joint[i] for i in range(n)):
                    continue
                s2 = int(self.succ[s, a])
                if self.accepting[s2]:
                    return True
                if t + 1 + self.dist[s2] > depth or s2 in on_path:
                    continue
                options.append((self.dist[s2], a, s2))
            for _, a, s2 in sorted(options):
                on_path.add(s2)
                found = search(s2, t + 1, [{**chosen[i], keys[i]: self.joints[a][i]} for i in range(n)])
                on_path.discard(s2)
                if found:
                    return True
            return False

        on_path.add(self.start)
        return search(self.start, 0, [{} for _ in range(n)])


def best_own_plan(graph: JointGraph, optimum: int, nodes: int, slack: int) -> tuple[int | None, bool]:
    """The fewest steps of an own-state plan, searched from ``optimum`` to ``optimum + slack``: (steps, exact);
    ``(None, True)`` when none within the slack, ``(depth, False)`` when the search passed ``nodes`` at ``depth``."""
    for depth in range(optimum, optimum + slack + 1):
        try:
            if graph.own_plan(depth, nodes):
                return depth, True
        except _Budget:
            return depth, False
    return None, True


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
    parser.add_argument("--nodes", type=int, default=2_000_000, help="search nodes per depth (default 2,000,000)")
    parser.add_argument("--slack", type=int, default=4, help="steps over the optimum searched (default 4)")
    parser.add_argument("--set", action="append", default=[], type=setting, metavar="KEY=VALUE",
                        help="a dotted scenario key and a TOML value applied to every layout, e.g. grid.stay=true")
    parser.add_argument("--scenarios", nargs="+", metavar="NAME",
                        help="scenarios (built-in names or TOML files) judged on their assignment plan instead")
    args = parser.parse_args()
    if args.scenarios:
        scenarios(args.scenarios)
        return
    reachable = unreachable = unknown = 0
    for path in sorted(args.layouts.glob("*.toml"))[:args.limit]:
        scenario = load_scenario(path, args.set)  # a change means what the same key in the file means
        graph = JointGraph(Product(GridGame(scenario)))
        if np.isinf(graph.dist[graph.start]):
            print(f"{path.stem:12} no optimum")
            continue
        optimum = int(graph.dist[graph.start])
        steps, exact = best_own_plan(graph, optimum, args.nodes, args.slack)
        if not exact:
            text = (f"unknown (no own-state plan under {steps} steps; over {args.nodes:,} nodes at {steps})"
                    if steps > optimum else f"unknown (over {args.nodes:,} nodes)")
            unknown += steps == optimum
            unreachable += steps > optimum
        elif steps is None:
            text, unreachable = f"no own-state plan within {optimum + args.slack} steps", unreachable + 1
        else:
            text = f"best own-state plan {steps}" + (" (reaches the optimum)" if steps == optimum else "")
            reachable += steps == optimum
            unreachable += steps > optimum
        print(f"{path.stem:12} optimum {optimum:>2}: {text}", flush=True)
    total = reachable + unreachable + unknown
    print(f"\n{reachable}/{total} optima reachable by own-state plans, {unreachable} not, {unknown} unknown")


if __name__ == "__main__":
    main()
