"""Every shipped scenario trains the same tables from the same seeds and verifies to the same numbers.

``tests/data/pinned_runs.json`` was written by ``python tests/test_pinned_behaviour.py OUT.json``
on the tree before the package was reorganised; a refactoring must keep every fingerprint
(a change of behaviour rewrites the file on purpose, in its own commit). Per scenario and
learner: SHA-256 prefixes of the tables, the episode rewards and steps and the greedy makespans
of a 200-episode run on seeds 0 and 1; the reward-alignment check; each greedy policy's exact
satisfaction probability; and seed 0's exact verification (200 rollouts, exact and optimal
probabilities, interval, robustness, the induced chain's size).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import learners
import verify
from learners.analysis.alignment import alignment_for, greedy_satisfaction
from learners.model.game import make_game
from learners.model.policy import Policy
from learners.runs.rundir import LEARNERS
from tlkit.errors import BudgetExceededError
from verify.sources import scenario_model

PINNED = Path(__file__).parent / "data" / "pinned_runs.json"


def _digest(array: np.ndarray) -> str:
    array = np.ascontiguousarray(array)
    return hashlib.sha256(array.tobytes() + str(array.dtype).encode() + str(array.shape).encode()).hexdigest()[:16]


def fingerprint(name: str, algo: str) -> dict:
    """What one scenario and learner produce (the keys of one entry of the pinned file)."""
    scenario = learners.load_scenario(name)
    try:
        result = LEARNERS[algo](make_game(scenario)).train([0, 1], episodes=200)
    except BudgetExceededError as error:  # eight-agents' centralized table: refused before it is allocated
        return {"error": type(error).__name__}
    product = result.product
    policies = [Policy.from_result(result, i) for i in range(2)]
    found = verify.verify_policy(scenario_model(scenario), policies[0], np.random.default_rng(0),
                                 verify.Settings(episodes=200, exact=True))
    return {
        "tables": _digest(result.tables), "rewards": _digest(result.episode_rewards),
        "steps": _digest(result.episode_steps), "greedy": _digest(result.greedy_makespan),
        "alignment": alignment_for(product, result.hyperparameters.gamma).to_dict(),
        "greedy_satisfaction": greedy_satisfaction(product, policies),
        "verify": [found.exact_probability, found.optimal_probability, found.disagreements, found.satisfied,
                   found.ci.low, found.ci.high, found.mean_robustness, found.min_robustness,
                   found.mean_first_accept, found.chain_states, found.chain_transitions],
    }


def _normal(value):
    """The JSON form (tuples as lists), as the pinned file holds it."""
    return json.loads(json.dumps(value, default=str))


CASES = sorted(json.loads(PINNED.read_text()))


def test_every_shipped_scenario_is_pinned():
    assert CASES == sorted(f"{name}/{algo}" for name in learners.builtin_names() for algo in ("centralized", "semi"))


@pytest.mark.parametrize("case", CASES)
def test_training_and_verification_are_unchanged(case):
    name, algo = case.split("/")
    assert _normal(fingerprint(name, algo)) == json.loads(PINNED.read_text())[case]


if __name__ == "__main__":
    out = {f"{n}/{a}": fingerprint(n, a) for n in learners.builtin_names() for a in ("centralized", "semi")}
    Path(sys.argv[1]).write_text(json.dumps(out, indent=1, sort_keys=True, default=str))
