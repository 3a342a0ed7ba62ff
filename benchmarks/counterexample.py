"""The most probable violating path beside exact bounded reachability, on one induced chain.

The chain: the paper-slip scenario under a seeded random policy (3,659 states). Both run on
the same chain in the same process, reachability after its numba kernel is compiled.

    python benchmarks/counterexample.py
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]  # benchmarks/learners.py is not the package
sys.path.insert(0, str(_HERE.parent))

import learners  # noqa: E402
from verify.chain import induced_chain  # noqa: E402
from verify.counterexample import most_probable_violation  # noqa: E402
from verify.reach import bounded_reachability  # noqa: E402
from verify.sources import scenario_model  # noqa: E402


class RandomPolicy:
    def __init__(self, model, seed: int = 0) -> None:
        shape = tuple(int(n) for n in model.team.action_shape)
        joint = int(np.prod(model.team.state_shape))
        self.states = tuple(int(n) for n in model.team.state_shape)
        self.table = np.random.default_rng(seed).integers(0, min(shape), size=(joint, model.fsa.n_states, len(shape)))

    def act(self, states, q):
        return self.table[np.ravel_multi_index(states.T, self.states), q]


def main() -> None:
    model = scenario_model(learners.load_scenario("paper-slip"))
    chain = induced_chain(model, RandomPolicy(model))
    horizon = int(model.horizon)
    bounded_reachability(chain.matrix, chain.accepting, horizon, initial=chain.initial)  # compile the kernel
    start = time.perf_counter()
    reach = bounded_reachability(chain.matrix, chain.accepting, horizon, initial=chain.initial)
    reach_time = time.perf_counter() - start
    start = time.perf_counter()
    path = most_probable_violation(chain.matrix, chain.accepting, horizon, initial=chain.initial)
    path_time = time.perf_counter() - start
    print(f"chain: {chain.n_states:,} states, {chain.n_transitions:,} transitions, H = {horizon}")
    print(f"bounded reachability ({reach.engine}): {reach_time * 1000:8.1f} ms   P(accept) = {reach.probability:.6g}")
    if path is not None:
        print(f"most probable violating path:   {path_time * 1000:8.1f} ms   p = {path.probability:.6g}, "
              f"{path.states.size} positions")


if __name__ == "__main__":
    main()
