"""Speed of the spec wrappers and of tabular learning through them (one Python step at a time).

Prints a table; not a timed test. Run from the repository root:

    .venv/bin/python benchmarks/wrappers.py            # about a minute
    .venv/bin/python benchmarks/wrappers.py --quick

For each environment: steps per second of the bare environment under uniformly random actions,
of the same with the spec wrapper on it, and of the tabular learner training through the wrapper
(epsilon-greedy choice and a table update per step on top). The median of ``--repeats`` runs.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import gymnasium as gym
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import learners  # noqa: E402
from learners import GridEnv, Hyperparameters, SpecEnv, SpecParallelEnv  # noqa: E402

HOLES = (5, 7, 11, 12)


def lake_labels(observation, info):
    return {"goal": 1.0 if observation == 15 else -1.0, "hole": 1.0 if observation in HOLES else -1.0}


def spread_labels(agent, observation, info):
    landmarks = np.linalg.norm(observation[4:8].reshape(2, 2), axis=1)
    return {"d1": float(landmarks[0]), "d2": float(landmarks[1]), "dmin": float(np.linalg.norm(observation[8:10]))}


def grid_labelling(grid: GridEnv):
    product = grid.product
    index = {a: i for i, a in enumerate(grid.possible_agents)}

    def labelling(agent, observation, info):
        i, cell = index[agent], int(observation[0])
        return {p: float(product.agent_robustness[i, k, cell])
                for k, p in enumerate(product.proposition_names) if product.capable[i, k]}

    return labelling


def random_steps_gym(env, steps: int, seed: int) -> float:
    env.reset(seed=seed)
    env.action_space.seed(seed)
    started = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - started)


def random_steps_parallel(env, steps: int, seed: int) -> float:
    env.reset(seed=seed)
    for i, agent in enumerate(env.possible_agents):
        env.action_space(agent).seed(seed + i)
    started = time.perf_counter()
    for _ in range(steps):
        env.step({a: env.action_space(a).sample() for a in env.agents})
        if not env.agents:
            env.reset()
    return steps / (time.perf_counter() - started)


def cases(quick: bool):
    steps = 3000 if quick else 20000
    episodes = 300 if quick else 2000
    lake = lambda: gym.make("FrozenLake-v1", is_slippery=True)  # noqa: E731
    lake_spec = lambda: SpecEnv(lake(), "F goal & G !hole", lake_labels, reward="sparse")  # noqa: E731
    yield ("FrozenLake 4x4 slippery, F goal & G !hole", "q",
           lambda s: random_steps_gym(lake(), steps, s),
           lambda s: random_steps_gym(lake_spec(), steps, s),
           lambda s: learners.train_q(lake_spec(), seed=s, hyperparameters=Hyperparameters(
               episodes=episodes, horizon=100, gamma=0.99)).steps_per_second)
    paper = lambda: GridEnv("paper", observation="local")  # noqa: E731

    def paper_spec():
        grid = paper()
        return SpecParallelEnv(grid, grid.product.fsa, grid_labelling(grid), per_agent=True, weights=0.9,
                               reward="sparse", rho_max=grid.product.rho_max)

    yield ("tlkit grid 'paper' (2 agents), F a & F b & F c, per-agent labels", "semi",
           lambda s: random_steps_parallel(paper(), steps // 2, s),
           lambda s: random_steps_parallel(paper_spec(), steps // 2, s),
           lambda s: learners.train_semi(paper_spec(), seed=s, hyperparameters=Hyperparameters(
               episodes=episodes // 4, horizon=50)).steps_per_second)
    from mpe2 import simple_spread_v4

    spread = lambda: simple_spread_v4.parallel_env(N=2, max_cycles=25)  # noqa: E731
    spread_spec = lambda: SpecParallelEnv(spread(), "F(d1 < 0.1) & F(d2 < 0.1) & G(dmin > 0.05)",  # noqa: E731
                                          spread_labels, per_agent=True, weights=0.5)
    yield ("mpe2 simple_spread_v4 (N=2), distance predicates", None,
           lambda s: random_steps_parallel(spread(), steps // 2, s),
           lambda s: random_steps_parallel(spread_spec(), steps // 2, s), None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"{'environment':<66} {'bare':>9} {'wrapped':>9} {'learner':>16}   (env steps / s, median of "
          f"{args.repeats})")
    for name, algo, bare, wrapped, train in cases(args.quick):
        row = [statistics.median(f(seed) for seed in range(args.repeats)) for f in (bare, wrapped)]
        learned = f"{statistics.median(train(seed) for seed in range(args.repeats)):>9,.0f} ({algo})" if train else "-"
        print(f"{name:<66} {row[0]:>9,.0f} {row[1]:>9,.0f} {learned:>16}")


if __name__ == "__main__":
    main()
