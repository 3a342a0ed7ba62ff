"""The compiled kernels' reward designs and counterfactual updates (CRM), against the numpy reference."""

from __future__ import annotations

import numpy as np
import pytest

from learners import CentralizedQ, GridGame, Product, SemiDecentralizedQ, load_scenario
from learners.model.settings import RewardSettings
from learners.spec.rewards import global_reward

ALPHA = 0.5


def _one_step(reward, crm, algo):
    """One training episode of one step from the start, always exploring, on the paper layout."""
    scenario = load_scenario("paper").with_changes(
        reward=reward, crm=crm, horizon=1, episodes=1, alpha=ALPHA, q_init=0.0, epsilon_schedule="constant",
        epsilon_start=1.0, epsilon_end=None, epsilon_decay_episodes=None, epsilon_rate=None)
    product = Product(GridGame(scenario))
    cls = CentralizedQ if algo == "centralized" else SemiDecentralizedQ
    learner = cls(product)
    return product, learner, learner.train(seeds=[3]).tables[0]


def _moved(product, cells, actions):
    return np.array([product.game.moves[c, a] for c, a in zip(cells, actions, strict=True)])


def _unvisited(product, new):
    q0 = product.q_start
    q1 = int(product.advance(np.array([q0]), new[None, :])[0])
    return [q for q in range(product.n_states) if q not in (q0, q1) and not product.terminal_states[q]]


@pytest.mark.parametrize("reward", [RewardSettings("dense"), RewardSettings("dense", step_cost=0.2),
                                    RewardSettings("sparse", step_cost=0.1, shaping="automaton")])
def test_crm_semi_updates_unvisited_automaton_states_with_their_own_targets(reward):
    product, learner, table = _one_step(reward, True, "semi")
    gamma, start, q0 = learner.hyperparameters.gamma, product.game.start, product.q_start
    actions = np.array([int(np.flatnonzero(table[i, start[i], q0])[0]) for i in range(2)])
    new = _moved(product, start, actions)
    others = _unvisited(product, new)
    assert others  # states this one-step episode never visited
    for q in others:
        r_global = global_reward(product, reward, gamma, np.array([q]), new[None, :])[0]
        for i in range(2):
            mixed = start.copy()
            mixed[i] = new[i]
            r_local = global_reward(product, reward, gamma, np.array([q]), mixed[None, :])[0]
            w = product.weights[i]
            expected = ALPHA * (w * r_global + (1 - w) * r_local)  # the table was 0: no future term
            assert table[i, start[i], q, actions[i]] == pytest.approx(expected, abs=1e-12)
            assert np.count_nonzero(table[i, start[i], q]) <= 1
    without = _one_step(reward, False, "semi")[2]
    assert not without[:, :, others].any()


def test_crm_centralized_updates_unvisited_automaton_states_with_their_own_targets():
    reward = RewardSettings("dense", step_cost=0.05)
    product, learner, table = _one_step(reward, True, "centralized")
    game, q0 = product.game, product.q_start
    here = int(game.start[0] * game.n_cells + game.start[1])
    joint = int(np.flatnonzero(table[here, q0])[0])
    new = _moved(product, game.start, np.array(divmod(joint, 4)))
    for q in _unvisited(product, new):
        expected = ALPHA * global_reward(product, reward, learner.hyperparameters.gamma, np.array([q]), new[None])[0]
        assert table[here, q, joint] == pytest.approx(expected, abs=1e-12)
    assert not _one_step(reward, False, "centralized")[2][:, _unvisited(product, new)].any()


@pytest.mark.parametrize("reward", [RewardSettings("sparse", step_cost=0.3), RewardSettings("dense"),
                                    RewardSettings("sparse", shaping="automaton"),
                                    RewardSettings("dense", step_cost=0.1, shaping="automaton")])
def test_kernel_rewards_match_the_numpy_reference(reward):
    # One-step episodes from the start with alpha 1 and a negligible gamma: each joint action's entry is its reward.
    gamma = 1e-12
    scenario = load_scenario("paper").with_changes(
        reward=reward, horizon=1, episodes=300, alpha=1.0, gamma=gamma, epsilon_schedule="constant",
        epsilon_start=1.0, epsilon_end=None, epsilon_decay_episodes=None, epsilon_rate=None)
    product = Product(GridGame(scenario))
    table = CentralizedQ(product).train(seeds=[0]).tables[0]
    game, start, q0 = product.game, product.game.start, product.q_start
    row = table[int(start[0] * game.n_cells + start[1]), q0]
    rewards = [global_reward(product, reward, gamma, np.array([q0]), _moved(product, start, np.array(divmod(a, 4)))[None])[0]
               for a in range(16)]
    np.testing.assert_allclose(row, rewards, atol=1e-9)
