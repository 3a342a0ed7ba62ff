"""SpecParallelEnv: a spec on PettingZoo environments (tlkit's grid, MPE's simple_spread), checked by
PettingZoo's own API and seed tests and, on the grid, against the product's own rewards."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest
from mpe2 import simple_spread_v4 as simple_spread
from pettingzoo.test import parallel_api_test, parallel_seed_test

import learners
from learners import GridEnv, SpecParallelEnv
from tlkit import LabellingError

SPREAD_SPEC = "F(d1 < 0.1) & F(d2 < 0.1) & G(dmin > 0.05)"


def spread_labels(agent, observation, info):
    """simple_spread (N=2) observation: own velocity (2), own position (2), each landmark relative
    to the agent (2 x 2), the other agent relative to it (2), communication (2)."""
    landmarks = np.linalg.norm(observation[4:8].reshape(2, 2), axis=1)
    return {"d1": float(landmarks[0]), "d2": float(landmarks[1]), "dmin": float(np.linalg.norm(observation[8:10]))}


def spread(**kwargs):
    return SpecParallelEnv(simple_spread.parallel_env(N=2, max_cycles=25), SPREAD_SPEC, spread_labels,
                           per_agent=True, **kwargs)


def grid_joint_labels(observations, infos):
    return {"a": 1.0 if observations["A1"][0] == 0 else -1.0, "b": 1.0 if observations["A2"][0] == 24 else -1.0}


def quiet(test, *args):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        test(*args)
    return [str(w.message) for w in caught]


# -- conformance -----------------------------------------------------------------------------
@pytest.mark.parametrize("make", [
    lambda: spread(weights=0.5),
    lambda: spread(observation="tuple", reward="sparse"),
    lambda: SpecParallelEnv(GridEnv("paper", observation="local"), "F a & F b", grid_joint_labels),
    lambda: SpecParallelEnv(GridEnv("paper", observation="local"), "F a & G !b",
                            lambda agent, o, i: {"a": 1.0 if o[0] == 0 else -1.0, "b": 1.0 if o[0] == 6 else -1.0},
                            per_agent=True, weights={"A1": 0.2, "A2": 1.0}),
], ids=["spread", "spread-tuple-sparse", "grid-joint", "grid-per-agent"])
def test_the_wrapper_passes_pettingzoo_api_and_seed_tests(make):
    assert quiet(parallel_api_test, make(), 200) == []
    assert quiet(parallel_seed_test, make) == []


def test_spread_observations_rewards_and_infos():
    env = spread(weights=0.5)
    observations, infos = env.reset(seed=4)
    space = env.observation_space("agent_0")
    assert set(space.spaces) == {"automaton", "observation"} and space["automaton"].n == env.monitor.n_states
    assert all(space.contains(o) for o in observations.values())
    assert set(infos["agent_0"]["robustness"]) == {"d1 < 0.1", "d2 < 0.1", "dmin > 0.05"}
    d1 = min(spread_labels(a, observations[a]["observation"], {})["d1"] for a in observations)
    assert infos["agent_0"]["robustness"]["d1 < 0.1"] == pytest.approx(0.1 - d1)  # max over agents
    rng = np.random.default_rng(0)
    while env.agents:
        observations, rewards, terminations, truncations, infos = env.step(
            {a: int(rng.integers(5)) for a in env.agents})
        for a, info in infos.items():
            assert rewards[a] == pytest.approx(0.5 * info["global_reward"] + 0.5 * info["local_reward"])
            assert observations[a]["automaton"] == info["automaton"]
    assert all(truncations.values()) or all(terminations.values())


def test_terminal_automaton_ends_every_agent():
    # A1 starts on cell 20; "F a" with a = "A1 is on row 3 or 4" holds after one move up... or at once.
    env = SpecParallelEnv(GridEnv("paper", observation="local"), "F a",
                          lambda agent, o, i: {"a": 1.0 if agent == "A1" and o[0] == 15 else -1.0}, per_agent=True)
    observations, _ = env.reset(seed=0)
    assert int(observations["A1"]["observation"][0]) == 20
    _, _, terminations, truncations, infos = env.step({"A1": 0, "A2": 0})  # both up: A1 onto 15
    assert terminations == {"A1": True, "A2": True} and not any(truncations.values())
    assert env.agents == [] and infos["A2"]["accepting"]


# -- the grid's own product as an oracle --------------------------------------------------------
@pytest.mark.parametrize(("name", "mode", "step_cost", "shaping"), [
    ("paper", "sparse", 0.05, "none"), ("paper", "indicator", 0.0, "none"), ("paper", "dense", 0.0, "none"),
    ("paper", "sparse", 0.0, "automaton"), ("paper-slip", "dense", 0.1, "automaton"), ("three-agents", "dense", 0.0, "none"),
    ("three-agents", "sparse", 0.0, "none")])
def test_on_the_grid_a_per_agent_labelling_reproduces_the_products_rewards(name, mode, step_cost, shaping):
    """The product's labels as a black-box labelling: the wrapper's automaton and rewards (4.14 with
    the local reward 3.11) are the product's, step by step, in every reward design."""
    scenario = learners.load_scenario(name)
    design = dataclasses.replace(scenario.reward, mode=mode, step_cost=step_cost, shaping=shaping)
    scenario = dataclasses.replace(scenario, reward=design)
    grid = GridEnv(scenario, observation="local")
    product = grid.product
    index = {a: i for i, a in enumerate(grid.possible_agents)}

    def labelling(agent, observation, info):
        i, cell = index[agent], int(observation[0])
        return {p: float(product.agent_robustness[i, k, cell])
                for k, p in enumerate(product.proposition_names) if product.capable[i, k]}

    env = SpecParallelEnv(grid, product.fsa, labelling, per_agent=True, reward=mode, rho_max=product.rho_max,
                          step_cost=step_cost, shaping=shaping, gamma=scenario.learning.gamma, weights=dict(zip(grid.possible_agents, product.weights.tolist(), strict=True)))
    rng = np.random.default_rng(7)
    compared = 0
    for episode in range(15):
        observations, infos = env.reset(seed=episode)
        while env.agents:
            observations, rewards, terminations, _, infos = env.step({a: int(rng.integers(4)) for a in env.agents})
            for a in observations:
                own_q = int(observations[a]["observation"][1])  # GridEnv's local observation: (cell, q)
                assert observations[a]["automaton"] == own_q
                assert rewards[a] == pytest.approx(infos[a]["env_reward"], abs=1e-12)
                compared += 1
    assert compared > 100


# -- bad input ---------------------------------------------------------------------------------
def test_a_joint_labelling_cannot_give_local_rewards():
    with pytest.raises(LabellingError, match=r"local rewards \(eq. 3.11; weights below 1\) need the per-agent"):
        SpecParallelEnv(GridEnv("paper", observation="local"), "F a & F b", grid_joint_labels, weights=0.9)


@pytest.mark.parametrize(("weights", "message"), [
    (1.5, "must be a number in [0, 1], found 1.5"),
    ({"A1": 0.5}, "weights must give every agent (A1, A2), found none for A2"),
    ({"A1": 0.5, "A2": 0.5, "A3": 1.0}, "found unknown A3"),
    (True, "found True"),
])
def test_bad_weights(weights, message):
    with pytest.raises(LabellingError) as error:
        SpecParallelEnv(GridEnv("paper", observation="local"), "F a", lambda *args: {"a": 1.0}, per_agent=True,
                        weights=weights)
    assert message in str(error.value)


def test_a_signal_no_agent_gives_is_named():
    env = SpecParallelEnv(GridEnv("paper", observation="local"), "F a & F b",
                          lambda agent, o, i: {"a": 1.0}, per_agent=True)
    with pytest.raises(LabellingError, match=r"^no agent's labelling gives signal 'b', which the spec reads \(given: a\)$"):
        env.reset(seed=0)


def test_an_atom_over_two_agents_signals_needs_the_joint_labelling():
    env = SpecParallelEnv(GridEnv("paper", observation="local"), "F(x + y < 3)",
                          lambda agent, o, i: {"x": 1.0} if agent == "A1" else {"y": 1.0}, per_agent=True)
    with pytest.raises(LabellingError, match="'x \\+ y < 3' reads signals x, y, which no one agent's labelling gives"):
        env.reset(seed=0)


def test_a_per_agent_labelling_error_names_the_agent():
    env = SpecParallelEnv(GridEnv("paper", observation="local"), "F a",
                          lambda agent, o, i: {"a": "far"}, per_agent=True)
    with pytest.raises(LabellingError, match="^the labelling of 'A1' gave signal 'a' as str 'far'"):
        env.reset(seed=0)


# -- the step cost owed by an episode that ends unsatisfied ------------------------------------
def _corridor_end(spec):
    """One robot in a 3-cell corridor whose own task, F a, ends the grid's episode on its first step right;
    the wrapper's ``spec`` reads a = cell 2, b = cell 0."""
    scenario = learners.parse_scenario({
        "name": "corridor", "seeds": [0], "grid": {"width": 3, "height": 1}, "sites": {"a": [0, 2]},
        "agents": [{"name": "R", "start": [0, 1], "capabilities": ["a"]}], "spec": {"formula": "F a"},
        "reward": {"mode": "sparse"}, "learning": {"horizon": 5}})
    env = SpecParallelEnv(GridEnv(scenario, observation="local"), spec,
                          lambda o, i: {"a": 1.0 if o["R"][0] == 2 else -1.0, "b": 1.0 if o["R"][0] == 0 else -1.0},
                          reward="sparse", step_cost=0.1, gamma=0.8)
    env.reset(seed=0)
    return env.step({"R": 3})  # right, onto cell 2: the grid's episode is over


def test_a_team_episode_the_environment_ends_unsatisfied_owes_the_step_cost_for_ever():
    _, rewards, terms, _, infos = _corridor_end("F a & F b")         # a is done, b never will be
    assert terms == {"R": True} and not infos["R"]["accepting"]
    assert rewards["R"] == pytest.approx(1.0 - 0.1 - 0.1 * 0.8 / 0.2)
    _, rewards, terms, _, infos = _corridor_end("F a")                # satisfied as the grid ends: nothing owed
    assert terms == {"R": True} and infos["R"]["accepting"] and rewards["R"] == pytest.approx(1.0 - 0.1)
