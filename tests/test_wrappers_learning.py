"""Tabular learners through the spec wrappers: FrozenLake (single agent) and a small grid (semi and
centralized), reproducible per seed; spaces a table cannot index are refused by name."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import given
from hypothesis import strategies as st
from mpe2 import simple_spread_v4

import learners
from learners import GridEnv, Hyperparameters, SpecEnv, SpecParallelEnv
from learners.envs.spaces import space_index
from learners.qlearning.on_env import evaluate_policy, train_centralized, train_q, train_semi
from tlkit import BudgetExceededError, ScenarioError, SpaceError


def _hp(episodes=2000, **kw):
    """Settings with epsilon 1 -> 0.05 linear over 80% of the episodes (a schedule states its decay)."""
    return Hyperparameters(episodes=episodes, epsilon_schedule="linear", epsilon_rate=None,
                           epsilon_decay_episodes=max(1, int(0.8 * episodes)), **kw)

HOLES = (5, 7, 11, 12)


def lake_labels(observation, info):
    return {"goal": 1.0 if observation == 15 else -1.0, "hole": 1.0 if observation in HOLES else -1.0}


def lake(slippery=False):
    return SpecEnv(gym.make("FrozenLake-v1", is_slippery=slippery), "F goal & G !hole", lake_labels, reward="sparse")


# -- FrozenLake ------------------------------------------------------------------------------
def test_non_slippery_frozen_lake_is_learned_to_the_optimal_six_moves():
    env = lake()
    result = train_q(env, seed=0, hyperparameters=_hp(episodes=300, horizon=100))
    assert result.tables[0].shape == (16, 3, 4)
    run = evaluate_policy(env, result.policy(), episodes=3, seed=5)
    assert run.accepted.all() and run.steps.tolist() == [6, 6, 6]
    assert result.accepted[-50:].mean() > 0.5  # epsilon still explores at the end
    assert result.env_steps == result.episode_steps.sum() > 300


def test_slippery_frozen_lake_learns_a_sensible_success_rate():
    env = lake(slippery=True)
    hp = _hp(episodes=1000, horizon=100, gamma=0.99)
    result = train_q(env, seed=1, hyperparameters=hp)
    run = evaluate_policy(env, result.policy(), episodes=400, seed=2, horizon=100)
    # The optimal policy of the slippery 4x4 lake reaches the goal about 74% of the time within 100 steps;
    # a uniformly random one about 1% (1.2% measured over 4,000 episodes).
    assert run.success_rate > 0.6


def test_a_seed_reproduces_a_run_and_another_seed_does_not():
    hp = _hp(episodes=60, horizon=100)
    first, again, other = (train_q(lake(slippery=True), seed=s, hyperparameters=hp) for s in (3, 3, 4))
    np.testing.assert_array_equal(first.tables[0], again.tables[0])
    np.testing.assert_array_equal(first.episode_steps, again.episode_steps)
    assert not np.array_equal(first.tables[0], other.tables[0])


def test_the_policy_reads_tuple_observations_too():
    env = SpecEnv(gym.make("FrozenLake-v1", is_slippery=False), "F goal & G !hole", lake_labels, reward="sparse",
                  observation="tuple")
    result = train_q(env, seed=0, hyperparameters=_hp(episodes=300, horizon=100))
    assert evaluate_policy(env, result.policy(), episodes=1, seed=0).steps.tolist() == [6]


# -- a small grid, semi and centralized --------------------------------------------------------
SMALL = {
    "name": "small", "seeds": 1,
    "grid": {"width": 3, "height": 3},
    "sites": {"a": [1, 2], "b": [2, 0]},
    "agents": [{"name": "A1", "start": [2, 2], "capabilities": ["a"]},
               {"name": "A2", "start": [0, 0], "capabilities": ["b"]}],
    "spec": {"formula": "F a & F b"},
    "learning": {"horizon": 20},
}


def small_grid(**kwargs):
    grid = GridEnv(learners.parse_scenario(SMALL), observation="local")
    sites = {"A1": ("a", 5), "A2": ("b", 6)}

    def labelling(agent, observation, info):
        name, cell = sites[agent]
        return {name: 1.0 if int(observation[0]) == cell else -1.0}

    return SpecParallelEnv(grid, "F a & F b", labelling, per_agent=True, reward="sparse", **kwargs)


@pytest.mark.parametrize("train", [train_semi, train_centralized])
def test_the_small_grid_is_learned(train):
    """A1 is one move from a, A2 two from b: the optimum is a at step 1, b at step 2, which the
    centralized learner finds; semi-decentralized agents, each seeing only its own cell, satisfy the
    spec but may lose a move (A2's reward at step 1 is A1's doing, eq. 4.14 with w = 0.9)."""
    env = small_grid(weights=0.9 if train is train_semi else 1.0)
    hp = _hp(episodes=200 if train is train_semi else 400, horizon=20, alpha=0.5)
    result = train(env, seed=0, hyperparameters=hp)
    run = evaluate_policy(env, result.policy(), episodes=1, seed=0, horizon=20)
    assert run.accepted.all()
    assert run.steps[0] == 2 if train is train_centralized else run.steps[0] <= 3
    n_obs = 9 * env.env.product.n_states  # GridEnv's local observation: (cell, its automaton state)
    if train is train_semi:
        assert [t.shape for t in result.tables] == [(n_obs, 4, 4), (n_obs, 4, 4)]
        assert result.episode_returns.shape == (200, 2)
    else:
        assert [t.shape for t in result.tables] == [(n_obs**2, 4, 16)]


def test_semi_runs_are_reproducible_per_seed():
    hp = _hp(episodes=30, horizon=20)
    first, again = (train_semi(small_grid(), seed=9, hyperparameters=hp) for _ in range(2))
    for a, b in zip(first.tables, again.tables, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_joint_table_over_the_budget_is_refused_before_allocation():
    with pytest.raises(BudgetExceededError, match=r"^the Q-table \(1296x4x16 float64\) would take 648.0 KiB, "
                                                   r"over the memory budget of 64.0 KiB$"):
        train_centralized(small_grid(), seed=0, hyperparameters=_hp(memory_budget=1 << 16))


# -- spaces a table cannot index -----------------------------------------------------------------
def test_a_box_observation_is_refused_by_name():
    env = SpecEnv(gym.make("MountainCar-v0"), "F(x >= 0.5)", lambda o, i: {"x": o[0]})
    with pytest.raises(SpaceError, match=r"^a Q-table needs a finite observation space to index \(Discrete, "
                                         r"MultiDiscrete, or a Tuple/Dict of them\), found Box\("):
        train_q(env, seed=0)


def test_a_box_action_is_refused_by_name():
    env = SpecEnv(gym.make("FrozenLake-v1"), "F goal", lake_labels)
    env.action_space = spaces.Box(-1.0, 1.0, (1,))
    with pytest.raises(SpaceError, match="finite action space .* found Box"):
        train_q(env, seed=0)


def test_a_continuous_multi_agent_observation_is_refused_naming_the_agent():
    env = SpecParallelEnv(simple_spread_v4.parallel_env(N=2), "F(d < 0.1)", lambda a, o, i: {"d": 1.0},
                          per_agent=True)
    with pytest.raises(SpaceError, match="finite observation of agent 'agent_0' space"):
        train_semi(env, seed=0)


def test_a_part_that_cannot_be_indexed_is_named_inside_the_whole():
    whole = spaces.Tuple((spaces.Discrete(2), spaces.Box(0, 1, (2,))))
    with pytest.raises(SpaceError, match=r"found Box\(0.0, 1.0, \(2,\), float32\) inside Tuple\("):
        space_index(whole)


def test_an_unwrapped_environment_is_refused():
    with pytest.raises(SpaceError, match="wrap the environment in SpecEnv first, found TimeLimit"):
        train_q(gym.make("FrozenLake-v1"), seed=0)


@pytest.mark.parametrize(("train", "change", "named"), [
    (train_q, {"crm": True}, "crm True"),
    (train_semi, {"update": "hysteretic"}, "update 'hysteretic'"),
    (train_semi, {"exploration": "turns"}, "exploration 'turns'"),
    (train_centralized, {"trace_decay": 0.9, "crm": True}, "crm True, trace_decay 0.9"),
    (train_q, {"keep": "best"}, "keep 'best'"),
])
def test_the_grid_learners_options_are_refused_not_ignored(train, change, named):
    env = lake() if train is train_q else small_grid()
    with pytest.raises(ScenarioError, match=rf"^{train.__name__} learns with one-step updates of the plain rule, "
                                            rf"without CRM, every agent exploring, and returns its last table: "
                                            rf"found {named} \(those options"):
        train(env, seed=0, hyperparameters=_hp(episodes=5, **change))


@given(st.integers(0, 2 * 3 * 4 * 5 - 1))
def test_space_numbering_round_trips(number):
    space = spaces.Dict({"a": spaces.Discrete(2, start=-1), "b": spaces.Tuple((spaces.Discrete(3),
                                                                                spaces.MultiDiscrete([4, 5])))})
    index = space_index(space)
    assert index.n == 120
    value = index.value(number)
    assert space.contains(value)
    assert index.index(value) == number
