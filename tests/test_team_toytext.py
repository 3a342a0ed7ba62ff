"""The toy_text team maker against Gymnasium's own explicit model, and the labels' error paths."""

from collections import defaultdict

import gymnasium
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from learners.model.labelling import load_labels, parse_labels
from learners.model.toytext import agent_from_env, has_model, make_env, team_from_env
from tlkit.errors import ScenarioError

ENVS = [
    ("FrozenLake-v1", {"map_name": "4x4", "is_slippery": False}),
    ("FrozenLake-v1", {"map_name": "4x4", "is_slippery": True}),
    ("FrozenLake-v1", {"map_name": "8x8", "is_slippery": False}),
    ("FrozenLake-v1", {"map_name": "8x8", "is_slippery": True}),
    ("CliffWalking-v1", {}),
    ("Taxi-v4", {}),
]


def _gym_rows(P, s, a):
    """Gymnasium's entries of (s, a) as next -> (probability summed, terminated flags)."""
    out = defaultdict(lambda: [0.0, set()])
    for p, t, _r, done in P[s][a]:
        if p > 0:
            out[int(t)][0] += p
            out[int(t)][1].add(bool(done))
    return out


def _absorbing(agent, state):
    return all(agent.distribution(state, a)[0].tolist() == [state] for a in range(agent.n_actions))


@pytest.mark.parametrize(("env_id", "kwargs"), ENVS, ids=lambda v: str(v))
def test_every_distribution_is_gymnasiums(env_id, kwargs):
    env = gymnasium.make(env_id, **kwargs)
    P = env.unwrapped.P
    start = 0 if env_id.startswith("Taxi") else None  # Taxi starts at random: the model needs one start
    agent, observation = agent_from_env(env, start=start)
    n_obs = len(P)
    assert observation[:n_obs].tolist() == list(range(n_obs))
    assert agent.n_actions == env.action_space.n
    ends = {int(t) for s in range(n_obs) for a in P[s] for p, t, _r, done in P[s][a] if done and p > 0}
    compared = 0
    for s in range(n_obs):
        if s in ends and _absorbing(agent, s):
            continue  # a state only terminating moves enter: the episode is over there
        for a in range(agent.n_actions):
            succ, prob = agent.distribution(s, a)
            got = defaultdict(float)
            for t, p in zip(succ, prob, strict=True):
                got[int(observation[t])] += p
                if t >= n_obs or int(t) in ends and _absorbing(agent, int(t)):
                    assert _absorbing(agent, int(t))
            want = _gym_rows(P, s, a)
            assert sorted(got) == sorted(want), (s, a)
            assert_allclose([got[t] for t in sorted(got)], [want[t][0] for t in sorted(want)], atol=1e-12)
            for t, (_p, flags) in want.items():  # a terminating move enters an absorbing state showing t
                if flags == {True}:
                    targets = [x for x in succ if observation[x] == t]
                    assert len(targets) == 1 and _absorbing(agent, int(targets[0]))
            compared += 1
    assert compared >= n_obs * agent.n_actions // 2


def test_taxi_drop_off_gets_an_absorbing_copy():
    env = gymnasium.make("Taxi-v4")
    agent, observation = agent_from_env(env, start=0)
    P = env.unwrapped.P
    shared = {int(t) for s in range(500) for a in P[s] for p, t, _r, done in P[s][a] if done}
    assert agent.n_states == 500 + len(shared) and sorted(observation[500:].tolist()) == sorted(shared)
    for copy in range(500, agent.n_states):
        assert _absorbing(agent, copy)


def test_team_labels_follow_the_observations():
    env = gymnasium.make("FrozenLake-v1", is_slippery=True)
    labels = parse_labels({"goal": [15], "hole": [5, 7, 11, 12], "near": {"values": list(np.linspace(-1, 1, 16))}},
                          n_states=16)
    team = team_from_env(env, labels, agents=("a", "b"), starts=(0, 3))
    assert team.agent_names == ("a", "b") and team.start.tolist() == [0, 3]
    rob = team.proposition_robustness(np.array([[15, 0], [5, 12], [0, 1]]))
    assert rob[:, 0].tolist() == [1.0, -1.0, -1.0] and rob[:, 1].tolist() == [-1.0, 1.0, -1.0]
    assert_allclose(rob[:, 2], [1.0, np.linspace(-1, 1, 16)[12], np.linspace(-1, 1, 16)[1]])
    assert team.valuation(np.array([[15, 5]])).tolist() == [0b11 | 0b100]


def test_env_teams_derive_their_agents_and_keep_the_nominal_moves():
    # every agent is the first one's MDP under another name and start; a slippery lake's scenario team
    # takes the nominal moves of the lake without slip, for every agent; a restarted team keeps them
    from learners.model.game import env_team
    from learners.model.scenario import load_scenario
    from verify.env.exact import _restarted

    env = gymnasium.make("FrozenLake-v1", is_slippery=True)
    labels = parse_labels({"goal": [15]}, n_states=16)
    team = team_from_env(env, labels, agents=("a", "b"), starts=(0, 3))
    for key in ("nominal", "indptr", "successors", "probabilities", "cumulative"):
        assert_array_equal(getattr(team.agents[1], key), getattr(team.agents[0], key))
    plain, _ = agent_from_env(gymnasium.make("FrozenLake-v1", is_slippery=False))
    scenario_team = env_team(load_scenario("frozenlake-two"))
    assert not np.array_equal(plain.nominal, team.agents[0].nominal)  # the slippery lake's most likely moves differ
    for agent in scenario_team.agents:
        assert_array_equal(agent.nominal, plain.nominal)
        assert_array_equal(agent.successors, team.agents[0].successors)
    alone = team_from_env(env, labels).replace(agents=(scenario_team.agents[0].renamed("agent"),))
    moved = _restarted(alone, 6)
    assert moved.start.tolist() == [6]
    assert_array_equal(moved.agents[0].nominal, plain.nominal)


def test_capabilities_restrict_agents():
    env = gymnasium.make("FrozenLake-v1")
    labels = parse_labels({"goal_a": {"states": [15], "agents": ["a"]}, "goal_b": {"states": [3], "agents": ["b"]}},
                          n_states=16)
    team = team_from_env(env, labels, agents=("a", "b"), starts=(0, 0))
    assert team.capable.tolist() == [[True, False], [False, True]]
    assert team.valuation(np.array([[3, 15]])).tolist() == [0]  # each on the other's goal
    assert team.valuation(np.array([[15, 3]])).tolist() == [0b11]


@pytest.mark.parametrize(("data", "message"), [
    ({"hole": [5, 16]}, "labels.hole[1]: 16 is not a state in [0, 16)"),
    ({"hole": [-1]}, "labels.hole[0]: -1 is not a state in [0, 16)"),
    ({"hole": [1.5]}, "labels.hole[0]: a state index (integer) is expected, found 1.5"),
    ({"hole": [True]}, "labels.hole[0]: a state index (integer) is expected, found True"),
    ({"hole": []}, "labels.hole: a state or a non-empty list of states is expected, found []"),
    ({"hole": "5"}, "labels.hole: a state or a non-empty list of states is expected, found '5'"),
    ({"near": {"values": [0.0] * 3}}, "labels.near.values: one robustness value per state (16) is expected, found 3 values"),
    ({"near": {"values": [0.0] * 15 + ["x"]}}, "labels.near.values[15]: a finite number is expected, found 'x'"),
    ({"near": {"values": [0.0] * 15 + [float("nan")]}}, "labels.near.values[15]: a finite number is expected, found nan"),
    ({"near": {"states": [1], "values": [0.0] * 16}}, "labels.near: give exactly one of 'states' or 'values'"),
    ({"near": {"states": [1], "agents": "a"}}, "labels.near.agents: a non-empty list of agent names is expected"),
    ({}, "labels: no proposition is labelled"),
])
def test_bad_labels_name_the_key(data, message):
    with pytest.raises(ScenarioError) as caught:
        parse_labels(data, n_states=16)
    assert message in str(caught.value)
    assert "\n" not in str(caught.value)


def test_label_files(tmp_path):
    good = tmp_path / "labels.toml"
    good.write_text('[labels]\ngoal = [15]\nhole = [5, 7, 11, 12]\n')
    assert load_labels(good, n_states=16).propositions == ("goal", "hole")
    for text, message in (("[labels\n", "not a TOML file"), ("goal = [15]\n", "no [labels] table"),
                          ("[labels]\ngoal = [64]\n", "labels.goal[0]: 64 is not a state in [0, 16)")):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ScenarioError) as caught:
            load_labels(bad, n_states=16)
        assert message in str(caught.value)
    with pytest.raises(ScenarioError, match="cannot read the labels file"):
        load_labels(tmp_path / "missing.toml", n_states=16)


def test_team_maker_refusals():
    lake = gymnasium.make("FrozenLake-v1")
    with pytest.raises(ScenarioError, match="the environment has 16 states, the labels 64"):
        team_from_env(lake, parse_labels({"goal": [63]}, n_states=64))
    with pytest.raises(ScenarioError, match="names no agent"):
        team_from_env(lake, parse_labels({"goal": {"states": [15], "agents": ["x"]}}, n_states=16))
    cart = gymnasium.make("CartPole-v1")
    assert has_model(lake) and not has_model(cart)
    with pytest.raises(ScenarioError, match=r"CartPoleEnv exposes no explicit model \(env.unwrapped.P\)"):
        agent_from_env(cart)
    with pytest.raises(ScenarioError, match="starts in one of 300 states at random"):
        agent_from_env(gymnasium.make("Taxi-v4"))
    with pytest.raises(ScenarioError, match="'NoSuchEnv-v0'"):
        make_env("NoSuchEnv-v0")
    with pytest.raises(ScenarioError, match="refuses the arguments"):
        make_env("FrozenLake-v1", wings=3)
