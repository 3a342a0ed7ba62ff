"""Joint exploration of the semi-decentralized learner (``[learning] exploration``): the turns schedule written
out by hand (which agent explores in which episode), replayed in plain Python against the kernel, the default
unchanged, and its settings refused with the key named."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import learners
from learners.model.scenario import load_scenario, parse_scenario
from learners.model.settings import Hyperparameters
from tests.test_coordination import reference_semi
from tlkit.errors import ScenarioError


def test_turns_rotate_the_explorer_every_block_and_keep_the_others_greedy():
    hp = Hyperparameters(epsilon_schedule="linear", epsilon_start=1.0, epsilon_end=0.0, epsilon_decay_episodes=10,
                         epsilon_rate=None, exploration="turns", turn_episodes=3)
    eps = hp.agent_epsilons(2, 12)
    explorer = [0, 0, 0, 1, 1, 1, 0, 0, 0, 1, 1, 1]  # episodes 0-2 agent 0, 3-5 agent 1, ...
    schedule = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0, 0.0]
    expected = np.zeros((12, 2))
    expected[np.arange(12), explorer] = schedule
    assert_allclose(eps, expected, atol=1e-12)
    three = Hyperparameters(epsilon_schedule="constant", epsilon_end=None, epsilon_rate=None, epsilon_start=0.2,
                            exploration="turns").agent_epsilons(3, 151)  # the default turn: 50 episodes
    assert_array_equal((three > 0).argmax(axis=1), [0] * 50 + [1] * 50 + [2] * 50 + [0])
    assert_array_equal((three > 0).sum(axis=1), np.ones(151))


def test_joint_exploration_gives_every_agent_the_schedule():
    hp = Hyperparameters()
    assert hp.exploration == "joint"
    assert_array_equal(hp.agent_epsilons(3, 40), np.repeat(hp.epsilons(40)[:, None], 3, axis=1))


def test_the_kernel_explores_in_turns_as_the_reference_does():
    scenario = load_scenario("paper-slip").with_changes(horizon=40, alpha=0.3, crm=False, exploration="turns",
                                                        turn_episodes=2)
    product = learners.Product(learners.GridGame(scenario))
    learner = learners.SemiDecentralizedQ(product)
    hp = learner.hyperparameters
    episodes = 10
    explorer = np.array([0, 0, 1, 1, 0, 0, 1, 1, 0, 0])
    by_hand = np.zeros((episodes, 2))
    by_hand[np.arange(episodes), explorer] = hp.epsilons(episodes)
    result = learner.train(seeds=[5], episodes=episodes)
    assert_allclose(result.tables[0], reference_semi(product, hp, 5, episodes, by_hand), rtol=0, atol=1e-12)
    joint = learners.SemiDecentralizedQ(learners.Product(learners.GridGame(scenario.with_changes(
        exploration="joint", turn_episodes=None)))).train(seeds=[5], episodes=episodes)
    assert not np.array_equal(result.tables, joint.tables)  # the schedule reached the kernel


def test_the_centralized_learner_has_one_chooser_and_ignores_turns():
    base = load_scenario("paper").with_changes(crm=False)
    turns = base.with_changes(exploration="turns", turn_episodes=3)
    a = learners.CentralizedQ(learners.GridGame(base)).train(seeds=[2], episodes=20)
    b = learners.CentralizedQ(learners.GridGame(turns)).train(seeds=[2], episodes=20)
    assert_array_equal(a.tables, b.tables)


def test_turns_round_trip_and_joint_writes_no_keys():
    assert "exploration" not in Hyperparameters().to_dict() and "turn_episodes" not in Hyperparameters().to_dict()
    data = load_scenario("paper").to_dict()
    data["learning"] = {**data["learning"], "exploration": "turns", "turn_episodes": 25}
    scenario = parse_scenario(data)
    assert scenario.learning.exploration == "turns" and scenario.learning.turn_episodes == 25
    assert parse_scenario(scenario.to_dict()).learning == scenario.learning
    data["learning"] = {**load_scenario("paper").to_dict()["learning"], "semi": {"exploration": "turns"}}
    scenario = parse_scenario(data)
    assert scenario.learning_for("semi").exploration == "turns"
    assert scenario.learning_for("centralized").exploration == "joint"


BAD = [
    ({"exploration": "rotating"}, r"learning.exploration: must be one of joint, turns, found 'rotating'"),
    ({"turn_episodes": 20}, r"learning.turn_episodes: a parameter of the turns exploration, but exploration is "
                            r"'joint'"),
    ({"exploration": "turns", "turn_episodes": 0}, r"learning.turn_episodes: must be >= 1, found 0"),
    ({"exploration": "turns", "turn_episodes": 2.5}, r"learning.turn_episodes: an integer is expected, found 2.5"),
]


@pytest.mark.parametrize(("learning", "message"), BAD)
def test_bad_exploration_settings_are_refused_naming_the_key(learning, message):
    data = load_scenario("paper").to_dict()
    data["learning"] = {"alpha": 0.1, **learning}
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(data)


def test_bad_exploration_settings_in_code_are_refused_too():
    with pytest.raises(ScenarioError, match=r"^turn_episodes: the joint exploration does not take it, found 5"):
        Hyperparameters(turn_episodes=5)
    with pytest.raises(ScenarioError, match=r"^turn_episodes: must be an integer >= 1, found 0"):
        Hyperparameters(exploration="turns", turn_episodes=0)
    with pytest.raises(ScenarioError, match=r"^exploration: must be one of joint, turns, found 'Turns'"):
        Hyperparameters(exploration="Turns")
