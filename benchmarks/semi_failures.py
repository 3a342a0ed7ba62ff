"""Why the semi-decentralized learner's failing seeds fail: a wrong equilibrium, or one agent's stale values? Not a
timed test.

Trains the semi learner on every layout of a folder (``benchmarks/layouts.py``'s scenarios, ``--set`` as there;
each seed stops as ``tlkit train``'s do) and, for each seed whose returned tables' greedy joint plan is not
optimal, computes each agent's best response to the
others' greedy policies: the fewest steps to acceptance when the others follow their tables' greedy actions and
the agent may take any action in any joint state (:func:`learners.analysis.optimum.fewest_steps` with the
others' actions fixed). If some agent's best response is shorter than the plan, a unilateral improvement exists:
that agent's values are at fault (stale), not the joint plan (an equilibrium of a wrong plan). The agent's best
response may act on the joint state, so this bounds what its own-state table could do. From the repository root:

    .venv/bin/python benchmarks/semi_failures.py --episodes 3000 --set 'reward.mode="sparse"' ...
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks.layouts import ROOT, layout_scenarios  # noqa: E402
from learners.analysis.optimum import fewest_steps, optimal_makespan  # noqa: E402
from learners.model.grid import GridGame  # noqa: E402
from learners.runs.rundir import LEARNERS  # noqa: E402
from learners.spec.product import Product  # noqa: E402
from tlkit.commands.arguments import setting  # noqa: E402


def best_responses(product: Product, table: np.ndarray) -> list[int | None]:
    """Each agent's fewest steps to acceptance with the other agents on their greedy actions of ``table``
    (a semi learner's ``(agent, state, automaton state, action)`` table of one seed)."""
    team = product.team
    cells = np.array(list(itertools.product(*[range(n) for n in team.state_shape])))
    joint = np.array(list(itertools.product(*[range(k) for k in team.action_shape])))
    greedy = [table[i, :, :, :team.action_shape[i]].argmax(axis=-1) for i in range(team.n_agents)]  # (S_i, q)
    out = []
    for i in range(team.n_agents):
        allowed = np.ones((product.n_states, len(cells), len(joint)), dtype=bool)
        for other in range(team.n_agents):
            if other != i:
                chosen = greedy[other][cells[:, other]].T  # (q, joint state)
                allowed &= joint[None, None, :, other] == chosen[:, :, None]
        out.append(fewest_steps(product, allowed))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--layouts", type=Path, default=ROOT / "learners" / "layouts" / "train")
    parser.add_argument("--seeds", type=int, default=10, help="seeds per layout (default 10)")
    parser.add_argument("--episodes", type=int, default=None, help="episodes per seed (default: the scenarios')")
    parser.add_argument("--set", action="append", default=[], type=setting, metavar="KEY=VALUE",
                        help="a dotted scenario key and a TOML value applied to every layout")
    parser.add_argument("--limit", type=int, default=None, help="only the first N layouts")
    args = parser.parse_args()
    scenarios = layout_scenarios(args.layouts, args.seeds, args.episodes, args.set)[:args.limit]
    counts = {"optimal": 0, "unilateral improvement": 0, "equilibrium": 0}
    for scenario in scenarios:
        game = GridGame(scenario)
        product = Product(game)
        optimum = optimal_makespan(product)
        learner = LEARNERS["semi"](game)
        result = learner.train(list(scenario.seeds), stop=learner.hyperparameters.command_stop(), optimum=optimum)
        for k, seed in enumerate(result.seeds):
            plan = int(result.final_makespan[k])  # the greedy plan of the tables the seed returns
            if plan == optimum:
                counts["optimal"] += 1
                continue
            responses = best_responses(product, result.tables[k])
            better = [r for r in responses if r is not None and (plan < 0 or r < plan)]
            kind = "unilateral improvement" if better else "equilibrium"
            counts[kind] += 1
            print(f"{scenario.name} seed {seed}: plan {plan if plan >= 0 else 'fails'}, optimum {optimum}, "
                  f"best responses {responses}: {kind}", flush=True)
    failing = counts["unilateral improvement"] + counts["equilibrium"]
    print(f"\n{counts['optimal']} seeds optimal; of the {failing} failing, {counts['unilateral improvement']} have a "
          f"unilateral improvement (an agent's stale values), {counts['equilibrium']} are equilibria of a wrong plan")


if __name__ == "__main__":
    main()
