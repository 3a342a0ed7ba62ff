"""Draw the README's figures into docs/: the paper's automaton (Fig. 4) and a learned trajectory.

Run with `make figures`; the SVG files it writes are the ones the README shows.
"""

from __future__ import annotations

from pathlib import Path

import automata
import learners
from learners.analysis import figures
from learners.analysis.rollout import automaton_trajectory, greedy_rollout

HERE = Path(__file__).resolve().parent


def main() -> None:
    scenario = learners.load_scenario("paper")
    automata.render(automata.translate(scenario.spec), HERE / "fsa-paper.svg")
    learner = learners.SemiDecentralizedQ(learners.GridGame(scenario))
    result = learner.train(seeds=[0])
    rollout = greedy_rollout(result.policy(0), result.product)
    trajectory = automaton_trajectory(result.product, rollout)
    ax = figures.draw_trajectory(
        scenario.width, scenario.height, rollout.cells, sites=scenario.sites, obstacles=scenario.obstacles,
        agent_names=scenario.agent_names, title=f"semi-decentralized, greedy: {trajectory}",
    )
    figures.save_figure(ax, HERE / "trajectory-paper.svg")
    print(f"wrote {HERE / 'fsa-paper.svg'} and {HERE / 'trajectory-paper.svg'}")


if __name__ == "__main__":
    main()
