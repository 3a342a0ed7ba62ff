"""The reward design is one value: the product, the monitor, the kernels and the alignment check read it.

The compiled kernels are its twin: their reward of a step (global 3.10, local 3.11) is replayed here
against :class:`learners.spec.rewards.RewardDesign` on the same steps, bit for bit, in every design,
and whole training runs (4.14 included) against the plain-Python algorithm.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import learners
from learners import GridEnv, SpecEnv, SpecParallelEnv
from learners.analysis.alignment import CentralizedModel
from learners.envs import keys
from learners.model.settings import REWARD_MODES, SHAPINGS, RewardSettings
from learners.qlearning import kernels
from learners.spec import monitor as monitor_module
from learners.spec import rewards as rewards_module
from learners.spec.rewards import RewardDesign, mixed_reward, one_moved
from tests.test_learners_learning import LEARNERS, reference

DESIGNS = [RewardSettings(mode, step_cost=cost, shaping=shaping)
           for mode in REWARD_MODES for cost in (0.0, 0.05) for shaping in SHAPINGS]


def _product(name="paper-slip", formula=None, reward=None, **changes):
    scenario = learners.load_scenario(name).with_changes(reward=reward or RewardSettings(), **changes)
    if formula is not None:
        scenario = scenario.with_changes(spec=formula)
    return learners.Product(learners.GridGame(scenario))


@pytest.mark.parametrize("reward", DESIGNS, ids=lambda r: r.name())
@pytest.mark.parametrize("formula", [None, "!b U a"])
def test_the_kernels_reward_of_each_step_is_the_designs(reward, formula):
    product = _product(formula=formula, reward=reward)
    gamma = 0.9
    m = kernels.kernel_model(product, 50, gamma=gamma)
    design = product.design_at(gamma)
    assert_array_equal(m.table, design.table)  # the kernels read the design's arrays (at the learner's gamma)
    assert m.weights is design.weights is product.design.weights
    assert (m.dense, m.rho_max) == (design.dense, design.rho_max)
    rho, stack = np.empty(product.n_props), np.empty(m.depth + 1)
    rng = np.random.default_rng(0)
    steps = 0
    for _ in range(20):
        cells, q = product.initial(1)
        for _ in range(30):
            out = product.step(cells, q, rng.integers(4, size=(1, 2)), rng)
            new = out.cells
            q_int = int(q[0])
            r, q2 = kernels._reward(m, q_int, new[0], rho, stack)
            assert (r, q2) == (product.global_reward(q, new, gamma)[0], out.q[0])
            local = [kernels._reward(m, q_int, mixed, rho, stack)[0] for mixed in one_moved(cells, new, axis=1)[0]]
            reference_local = product.design_at(gamma).global_reward(
                np.repeat(q, 2), product.advance(np.repeat(q, 2), one_moved(cells, new, axis=1)[0]),
                product.guard_robustness(np.repeat(q, 2), one_moved(cells, new, axis=1)[0]) if design.dense else None)
            assert local == reference_local.tolist()
            steps += 1
            cells, q = new, out.q
            if out.terminated[0]:
                break
    assert steps > 100


@pytest.mark.parametrize("reward", [RewardSettings("indicator", step_cost=0.05),
                                    RewardSettings("sparse", shaping="automaton"),
                                    RewardSettings("dense", step_cost=0.1, shaping="automaton")], ids=lambda r: r.name())
@pytest.mark.parametrize("algo", ["semi", "centralized"])
def test_training_replays_exactly_in_every_design(reward, algo):
    """The kernels' episodes (4.14 with the local rewards, the bootstrapped targets) against the
    plain-Python algorithm, which takes its rewards from the product's design."""
    product = _product(reward=reward, horizon=25)
    result = LEARNERS[algo](product).train(seeds=[11], episodes=8)
    Q, returns = reference(product, algo, 11, 8)
    np.testing.assert_allclose(result.tables[0], Q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.episode_rewards[0], returns, atol=1e-12)


def test_the_product_and_the_monitor_build_the_same_design():
    product = _product(reward=RewardSettings("sparse", step_cost=0.05, shaping="automaton"))
    monitor = learners.SpecMonitor.of(product.fsa, reward="sparse", step_cost=0.05, shaping="automaton",
                                      rho_max=product.rho_max, gamma=product.design.gamma)
    assert monitor.design.settings == dataclasses.replace(product.design.settings, rho_max=product.rho_max)
    assert_array_equal(monitor.design.table, product.design.table)
    assert_array_equal(monitor.design.levels, product.design.levels)
    assert monitor.design.rho_max == product.design.rho_max == 0.5


def test_one_gamma_route_from_the_settings():
    scenario = learners.load_scenario("paper").with_changes(reward=RewardSettings("sparse", shaping="automaton"),
                                                            gamma=0.8)
    product = learners.Product(learners.GridGame(scenario))
    assert product.design.gamma == 0.8
    learner = learners.CentralizedQ(product)
    model = kernels.kernel_model(product, 10, gamma=learner.hyperparameters.gamma)
    assert model.table is product.design.table  # the same discount: the same design, not a rebuilt one
    other = kernels.kernel_model(product, 10, gamma=0.5)
    assert_array_equal(other.table, RewardDesign.build(product, scenario.reward, gamma=0.5, rho_max=0.5).table)
    assert product.design_at(0.5).gamma == 0.5 and product.design_at(None) is product.design
    alignment = CentralizedModel.from_product(product)
    assert alignment is not None and alignment.design is product.design
    assert_array_equal(alignment.reward(0.5) - alignment.reward_cells,
                       np.take_along_axis(product.design_at(0.5).table, alignment.next_q, axis=1))


def test_mixed_reward_and_one_moved_are_eqs_4_14_and_3_11():
    assert mixed_reward(0.25, 4.0, 8.0) == 7.0
    cells, new = np.array([[1, 2, 3]]), np.array([[4, 5, 6]])
    assert one_moved(cells, new, axis=1).tolist() == [[[4, 2, 3], [1, 5, 3], [1, 2, 6]]]
    rows_before, rows_after = np.zeros((2, 3)), np.ones((2, 3))
    moved = one_moved(rows_before, rows_after)
    assert moved.shape == (2, 2, 3) and moved[0, 0].tolist() == [1, 1, 1] and moved[0, 1].tolist() == [0, 0, 0]
    design = _product(reward=RewardSettings("sparse")).design
    assert design.agent_reward(0, 1.0, 0.0) == pytest.approx(0.9)
    assert design.with_weights([1.0, 1.0]).agent_reward(1, 1.0, float("nan")) == 1.0  # w = 1: the global reward


def test_the_mode_names_live_once():
    assert monitor_module.REWARD_MODES is REWARD_MODES and rewards_module.REWARD_MODES is REWARD_MODES
    assert monitor_module.SHAPINGS is SHAPINGS
    assert not hasattr(monitor_module, "SimpleNamespace")


def test_every_environment_face_names_the_automaton_state_alike():
    import gymnasium as gym

    grid = GridEnv("paper")
    _, infos = grid.reset(seed=0)
    assert infos["A1"][keys.AUTOMATON] == infos["A1"][keys.DEPRECATED_AUTOMATON] == grid.product.q_start
    _, _, _, _, infos = grid.step({"A1": 0, "A2": 0})
    assert infos["A1"][keys.AUTOMATON] == infos["A1"][keys.DEPRECATED_AUTOMATON]
    lake = SpecEnv(gym.make("FrozenLake-v1", is_slippery=False), "F goal",
                   lambda o, i: {"goal": 1.0 if o == 15 else -1.0})
    observation, info = lake.reset(seed=0)
    assert info[keys.AUTOMATON] == observation[keys.AUTOMATON] == lake.automaton_state
    parallel = SpecParallelEnv(GridEnv("paper", observation="local"), "F a",
                               lambda agent, o, i: {"a": 1.0 if o[0] == 3 else -1.0}, per_agent=True)
    observations, infos = parallel.reset(seed=0)
    assert infos["A1"][keys.AUTOMATON] == observations["A1"][keys.AUTOMATON] == parallel.automaton_state


def test_a_scenarios_labels_do_not_depend_on_the_reward():
    base = learners.load_scenario("paper")
    for reward in DESIGNS[:3] + [RewardSettings("dense", rho_max=3.0)]:
        team = learners.GridGame(dataclasses.replace(base, reward=reward)).team
        for a, b in zip(team.robustness, learners.GridGame(base).team.robustness, strict=True):
            assert_array_equal(a, b)
