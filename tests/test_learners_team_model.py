"""The learners on the team model: the grid maker against the dense formula, heterogeneous agents in the
kernels, env scenarios (FrozenLake), and the memory budget checked before the model is allocated."""

import json
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from pettingzoo.test import parallel_api_test

import learners
from learners.model.game import TeamGame, make_game
from learners.model.grid import ACTION_DELTAS, GridLayout, grid_model_bytes, grid_team
from learners.model.scenario import load_scenario, parse_scenario
from learners.model.settings import SiteRobustness
from learners.model.team import AgentMDP, Team
from tests.test_learners_learning import LEARNERS, reference
from tlkit.cli import main
from tlkit.errors import BudgetExceededError, ScenarioError


def dense_formula(width, height, slip, obstacles):
    """``P(next | cell, action)`` as the grid module documents it, written independently of it."""
    n = width * height
    out = np.zeros((n, 4, n))
    for c in range(n):
        r, col = divmod(c, width)
        for a in range(4):
            for e, (dr, dc) in enumerate(ACTION_DELTAS):
                rr, cc = r + dr, col + dc
                target = rr * width + cc if 0 <= rr < height and 0 <= cc < width else c
                target = c if target in obstacles else target
                out[c, a, target] += (1 - slip) * (e == a) + slip / 4
    return out


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 5), st.integers(1, 5), st.sampled_from([0.0, 0.1, 0.37, 1.0]), st.lists(st.integers(1, 24)))
def test_grid_team_is_the_dense_formula(width, height, slip, blocked):
    obstacles = sorted({b for b in blocked if b < width * height})
    data = {"name": "h", "grid": {"width": width, "height": height, "slip": slip,
                                  "obstacles": {"o": [[b // width, b % width] for b in obstacles]} if obstacles else {}},
            "sites": {"a": [0, 0]}, "agents": [{"name": "R", "start": [0, 0], "capabilities": ["a"]},
                                               {"name": "S", "start": [0, 0], "capabilities": ["a"]}],
            "spec": {"formula": "F a"}}
    team = grid_team(parse_scenario(data))
    expected = dense_formula(width, height, slip, set(obstacles))
    for agent in team.agents:
        assert_allclose(agent.dense(), expected, atol=1e-12)  # the CSR, densified
        assert agent.max_successors <= (1 if slip == 0 else 4)
        assert_array_equal(expected[np.arange(width * height)[:, None], np.arange(4)[None, :], agent.nominal]
                           >= 1 - slip + slip / 4 - 1e-12, True)  # the nominal move is the chosen one
    assert isinstance(team.layout, GridLayout) and team.layout.obstacles == parse_scenario(data).obstacles


def test_grid_team_robustness_and_layout():
    scenario = load_scenario("paper")
    team = learners.GridGame(scenario).team
    assert team.propositions == ("a", "b", "c") and team.layout.width == 5 and team.layout.sites["a"] == (3,)
    assert team.robustness[0][1].tolist() == [-np.inf] * 25  # A1 cannot serve b
    assert team.robustness[1][1, 17] == 0.5 and team.robustness[1][1, 16] == -0.5  # c - manhattan
    geodesic = grid_team(scenario.with_changes(site_robustness=SiteRobustness(metric="geodesic")))
    assert geodesic.robustness[0][0, 1] == 0.5 - 4  # (0, 1) to a at (0, 3) goes around d at (0, 2)


def heterogeneous_game(mode="sparse"):
    """Agent a on a noisy line of 4 states (2 actions); agent b on 3 states with 3 actions."""
    scenario = load_scenario("frozenlake-two").with_changes(horizon=12, reward=learners.RewardSettings(mode))
    moves = np.zeros((4, 2, 4))
    for s in range(4):  # left: always; right: 0.8, else stay
        moves[s, 0, max(s - 1, 0)] = 1.0
        moves[s, 1, min(s + 1, 3)] += 0.8
        moves[s, 1, s] += 0.2
    line = AgentMDP.from_dense("a", moves, start=0)
    t = np.zeros((3, 3, 3))
    t[0] = [[1, 0, 0], [0.2, 0.8, 0], [0.5, 0, 0.5]]
    t[1] = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    t[2] = [[0, 0, 1]] * 3
    other = AgentMDP.from_dense("b", t, start=0)
    robustness = (np.array([[-1, -1, -1, 1.0], [-np.inf] * 4, [-1.0] * 4]),
                  np.array([[-np.inf] * 3, [-1, -1, 1.0], [-1, 1.0, -1]]))
    team = Team((line, other), ("goal_a", "goal_b", "hole"), robustness)
    return TeamGame(scenario, team=team)


@pytest.mark.parametrize(("algo", "mode"), [("semi", "sparse"), ("semi", "dense"), ("centralized", "sparse")])
def test_kernels_on_heterogeneous_agents_are_exactly_the_algorithm(algo, mode):
    product = learners.Product(heterogeneous_game(mode))
    learner = LEARNERS[algo](product)
    assert learner.table_shape == ((2, 4, product.n_states, 3) if algo == "semi" else (12, product.n_states, 6))
    result = learner.train(seeds=[4], episodes=30)
    Q, returns = reference(product, algo, 4, 30)
    assert_allclose(result.tables[0], Q, rtol=0, atol=1e-12)
    assert_allclose(result.episode_rewards[0], returns, atol=1e-12)
    assert np.abs(Q).sum() > 0
    if algo == "semi":  # padding: agent a's third action and agent b's fourth state stay untouched
        assert (result.tables[0, 0, :, :, 2] == 0).all() and (result.tables[0, 1, 3] == 0).all()
    policy = result.policy(0)
    states = np.array([[s, t] for s in range(4) for t in range(3)])
    for q in range(product.n_states):
        actions = policy.act(states, np.full(len(states), q))
        assert actions[:, 0].max() <= 1 and actions[:, 1].max() <= 2


def test_huge_grid_refused_before_anything_is_allocated():
    data = {"name": "huge", "grid": {"width": 10**6, "height": 10**6}, "sites": {"a": [0, 0]},
            "agents": [{"name": "R", "start": [5, 5], "capabilities": ["a"]},
                       {"name": "S", "start": [9, 9], "capabilities": ["a"]}], "spec": {"formula": "F a"}}
    scenario = parse_scenario(data)
    tracemalloc.start()
    with pytest.raises(BudgetExceededError, match=r"grid model of 2 agents needs about [0-9,]+ bytes .* over the "
                                                  r"memory budget of 1,073,741,824 bytes .*--memory-budget"):
        learners.GridGame(scenario)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 10**7
    assert grid_model_bytes(scenario, 1) > 10**14
    alone = parse_scenario({**data, "agents": data["agents"][:1]})
    with pytest.raises(BudgetExceededError, match=r"grid model of 1 agent needs about"):
        learners.GridGame(alone)
    medium = parse_scenario({**data, "grid": {"width": 60, "height": 60, "slip": 0.1}})
    with pytest.raises(BudgetExceededError, match="60x60 grid model"):
        learners.GridGame(medium, memory_budget=1_000_000)
    game = learners.GridGame(medium, memory_budget=50_000_000)
    assert game.team.nbytes <= grid_model_bytes(medium, 1)
    with pytest.raises(BudgetExceededError, match="beside the model's"):
        learners.SemiDecentralizedQ(game, memory_budget=game.team.nbytes).check_budget(1)


def test_train_cli_refuses_the_huge_grid_in_one_line(tmp_path, capsys):
    data = {"name": "huge", "grid": {"width": 10**6, "height": 10**6}, "sites": {"a": [0, 0]},
            "agents": [{"name": "R", "start": [5, 5], "capabilities": ["a"]}], "spec": {"formula": "F a"}}
    path = tmp_path / "huge.toml"
    path.write_text('name = "huge"\n[grid]\nwidth = 1000000\nheight = 1000000\n[sites]\na = [0, 0]\n'
                    '[[agents]]\nname = "R"\nstart = [5, 5]\ncapabilities = ["a"]\n[spec]\nformula = "F a"\n')
    assert parse_scenario(data).width == 10**6
    assert main(["train", str(path), "-o", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs about" in err[0] and "--memory-budget" in err[0]
    assert not (tmp_path / "run").exists()


# -- env scenarios ------------------------------------------------------------------------------


def test_frozenlake_scenario_reads_gymnasiums_model():
    import gymnasium

    scenario = load_scenario("frozenlake-two")
    assert scenario.env.id == "FrozenLake-v1" and scenario.width == 0 and scenario.agent_names == ("a", "b")
    team = make_game(scenario).team
    P = gymnasium.make("FrozenLake-v1", map_name="4x4", is_slippery=True).unwrapped.P
    agent = team.agents[1]
    for s in (0, 6, 14):
        for a in range(4):
            expected = {}
            for p, t, _, _ in P[s][a]:
                expected[t] = expected.get(t, 0.0) + p
            succ, prob = agent.distribution(s, a)
            assert dict(zip(succ.tolist(), prob.tolist(), strict=True)) == pytest.approx(expected)
    assert int(agent.nominal[0, 1]) == 4 and int(agent.nominal[14, 2]) == 15  # down from 0, right to the goal
    assert team.robustness[0][0, 15] == 1 and team.robustness[1][0].tolist() == [-np.inf] * 16
    assert parse_scenario(json.loads(json.dumps(scenario.to_dict()))).to_dict() == scenario.to_dict()


def test_env_agents_without_a_start_take_the_environments_initial_state():
    data = json.loads(json.dumps(load_scenario("frozenlake-two").to_dict()))
    data["agents"][0]["start"] = 1
    data["agents"][1].pop("start", None)
    team = make_game(parse_scenario(data)).team
    assert [a.start for a in team.agents] == [1, 0]  # FrozenLake starts in state 0


def test_env_passes_the_pettingzoo_conformance_tests_on_frozenlake():
    parallel_api_test(learners.GridEnv("frozenlake-two", observation="local"), num_cycles=60)
    env = learners.GridEnv("frozenlake-two", render_mode="ansi")
    env.reset(seed=0)
    assert env.observation_space("a").nvec.tolist() == [16, 16, learners.Product(make_game(env.scenario)).n_states]
    assert "a in 0, b in 0" in env.render()


def _success(product, act, n=2000, seed=0):
    """Share of n sampled episodes (the real slippery dynamics) in which the automaton accepts."""
    rng = np.random.default_rng(seed)
    cells, q = product.initial(n)
    done, accepted = np.zeros(n, bool), np.zeros(n, bool)
    for _ in range(product.game.scenario.horizon):
        step = product.step(cells, q, act(cells, q, rng), rng)
        live = ~done
        cells, q = np.where(live[:, None], step.cells, cells), np.where(live, step.q, q)
        accepted |= live & product.accepting[step.q]
        done |= step.terminated
    return accepted.mean()


def test_train_frozenlake_two_semi(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "frozenlake-two", "--algo", "semi", "--seeds", "2", "--episodes", "20000",
                 "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "semi Q-learning on frozenlake-two" in printed and "optimal makespan without slip: 6 (exact search over joint states)" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["table_entries"] == 2 * 16 * 5 * 4 and summary["seeds"] == [0, 1]
    policy = learners.load_policy(out, seed_index=0)
    product = learners.Product(make_game(policy.scenario))
    learned = _success(product, lambda c, q, rng: policy.act(c, q))
    random = _success(product, lambda c, q, rng: rng.integers(0, 4, c.shape))
    assert learned > 0.1 and random < 0.01  # both agents through the holes: learned, not luck


ENV_ERRORS = {
    "grid beside env": (lambda d: d.update(grid={"width": 2, "height": 2}), r"grid: a scenario built from \[env\]"),
    "unknown id": (lambda d: d["env"].update(id="NoSuchEnv-v9"), "gymnasium environment 'NoSuchEnv-v9'"),
    "bad argument": (lambda d: d["env"].update(args={"map_size": 3}), "refuses the arguments"),
    "no model": (lambda d: d.update(env={"id": "CartPole-v1"}), "exposes no explicit model"),
    "labels outside": (lambda d: d["labels"].update(hole=[16]), r"labels.hole\[0\]: 16 is not a state in \[0, 16\)"),
    "label agent": (lambda d: d["labels"].update(goal_a={"states": [15], "agents": ["z"]}), "'z' names no agent"),
    "start outside": (lambda d: d["agents"][0].update(start=16), r"agents\[0\].start: 16 is not a state"),
    "unlabelled": (lambda d: d["spec"].update(formula="F goal_c"), "proposition 'goal_c' is not labelled"),
    "capabilities": (lambda d: d["agents"][0].update(capabilities=["x"]), r"agents\[0\].capabilities: unknown key"),
    "labels on a grid": (lambda d: (d.pop("env"), d.update(grid={"width": 2, "height": 1}, sites={"x": [0, 0]})),
                         r"labels: a grid scenario labels its sites"),
}


@pytest.mark.parametrize("case", list(ENV_ERRORS))
def test_env_scenario_errors_name_the_key(case):
    data = json.loads(json.dumps(load_scenario("frozenlake-two").to_dict()))
    ENV_ERRORS[case][0](data)
    with pytest.raises(ScenarioError, match=ENV_ERRORS[case][1]):
        parse_scenario(data)
