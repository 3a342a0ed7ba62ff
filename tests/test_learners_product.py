"""The grid game, the FSA product and its rewards (hand-computed), and the PettingZoo environment."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from pettingzoo.test import parallel_api_test, parallel_seed_test

import learners
import tlkit
from learners.model.scenario import load_scenario, parse_scenario
from learners.spec.guard_robustness import compile_guards, evaluate
from tlkit.errors import ShapeError

PAPER = load_scenario("paper")
GAME = learners.GridGame(PAPER)
PRODUCT = learners.Product(GAME)
UP, DOWN, LEFT, RIGHT = range(4)


def cell(row, col):
    return row * 5 + col


def test_moves_walls_and_obstacle_stay_put():
    moves = GAME.moves
    assert moves[cell(4, 0), UP] == cell(3, 0) and moves[cell(4, 0), DOWN] == cell(4, 0)
    assert moves[cell(4, 0), LEFT] == cell(4, 0) and moves[cell(0, 4), RIGHT] == cell(0, 4)
    assert moves[cell(0, 1), RIGHT] == cell(0, 1)  # d is at (0, 2)
    assert moves[cell(1, 2), UP] == cell(1, 2) and moves[cell(0, 3), LEFT] == cell(0, 3)


def test_slip_transition_is_exactly_documented():
    slip = learners.GridGame(load_scenario("paper-slip"))
    row = slip.transition[cell(2, 2), UP]
    expected = np.zeros(25)
    expected[cell(1, 2)] += 0.9 + 0.025
    for other in (cell(3, 2), cell(2, 1), cell(2, 3)):
        expected[other] += 0.025
    assert_allclose(row, expected)
    corner = slip.transition[cell(4, 0), DOWN]  # down and left both stay put
    assert_allclose(corner[cell(4, 0)], 0.9 + 0.025 * 2)
    assert_allclose(GAME.transition[cell(2, 2), UP], np.eye(25)[cell(1, 2)])


def test_slip_sampling_matches_the_transition():
    slip = learners.GridGame(load_scenario("paper-slip"))
    n = 200_000
    cells = np.full((n, 2), cell(2, 2))
    actions = np.tile([UP, RIGHT], (n, 1))
    nxt = slip.step(cells, actions, np.random.default_rng(1))
    for agent, action in ((0, UP), (1, RIGHT)):
        freq = np.bincount(nxt[:, agent], minlength=25) / n
        assert_allclose(freq, slip.transition[cell(2, 2), action], atol=0.004)


@given(st.integers(1, 6), st.integers(1, 6), st.floats(0, 1), st.lists(st.integers(0, 35), max_size=5))
def test_transition_rows_sum_to_one(width, height, slip, blocked):
    obstacles = sorted({b for b in blocked if 0 < b < width * height})
    data = {"name": "h", "grid": {"width": width, "height": height, "slip": slip,
                                  "obstacles": {"o": [[b // width, b % width] for b in obstacles]} if obstacles else {}},
            "sites": {"a": [0, 0]}, "agents": [{"name": "R", "start": [0, 0], "capabilities": ["a"]}],
            "spec": {"formula": "F a"}}
    game = learners.GridGame(parse_scenario(data), fsa=object())
    assert_allclose(game.transition.sum(axis=2), 1.0)
    assert (game.transition >= 0).all()
    assert not np.isin(game.moves[[c for c in range(width * height) if c not in obstacles]], obstacles).any()


def test_step_checks_shapes():
    rng = np.random.default_rng(0)
    with pytest.raises(ShapeError, match=r"cells must have shape \(B, 2\), found \(3,\)"):
        GAME.step(np.zeros(3, dtype=int), np.zeros(3, dtype=int), rng)
    with pytest.raises(ShapeError, match="actions must have the shape of cells"):
        GAME.step(np.zeros((1, 2), dtype=int), np.zeros((2, 2), dtype=int), rng)
    with pytest.raises(ValueError, match=r"actions of agent .A1. must be in \[0, 4\)"):
        GAME.step(np.zeros((1, 2), dtype=int), np.full((1, 2), 4), rng)


def test_valuation_needs_a_capable_agent_on_the_site():
    cells = np.array([[cell(0, 0), cell(4, 4)],   # A1 on c
                      [cell(4, 4), cell(0, 0)],   # A2 on c
                      [cell(3, 2), cell(0, 3)],   # A1 on b, A2 on a: neither capable
                      [cell(0, 3), cell(3, 2)]])  # A1 on a, A2 on b
    assert PRODUCT.proposition_names == ("a", "b", "c")
    assert PRODUCT.valuation(cells).tolist() == [4, 4, 0, 3]
    rho = PRODUCT.proposition_robustness(cells)
    # a: only A1 (c - manhattan); b: only A2; c: the better of the two
    assert_allclose(rho[:, 2], [0.5, 0.5, 0.5 - 3, 0.5 - 3])
    assert_allclose(rho[:, 0], [0.5 - 3, 0.5 - 5, 0.5 - 4, 0.5])
    assert (rho > 0).astype(int) @ [1, 2, 4] == pytest.approx(PRODUCT.valuation(cells))


@given(st.lists(st.tuples(st.integers(0, 24), st.integers(0, 24)), min_size=1, max_size=20))
def test_valuation_is_the_sign_of_robustness(pairs):
    cells = np.array(pairs)
    bits = (PRODUCT.proposition_robustness(cells) > 0).astype(np.int64) @ (1 << np.arange(3))
    assert_array_equal(bits, PRODUCT.valuation(cells))


@given(st.integers(0, 7), st.lists(st.tuples(st.integers(0, 24), st.integers(0, 24)), min_size=1, max_size=8))
def test_guard_robustness_is_tlkits(q, pairs):
    cells = np.array(pairs)
    rho = PRODUCT.proposition_robustness(cells)
    guard = PRODUCT.fsa.progress_guard(q)
    trace = {name: rho[:, [p]] for p, name in enumerate(PRODUCT.proposition_names)}
    expected = tlkit.robustness(guard, trace, rho_max=PRODUCT.rho_max)
    assert_allclose(PRODUCT.guard_robustness(np.full(len(cells), q), cells), expected)


def test_guard_program_handles_every_boolean_connective():
    names = ("a", "b")
    texts = ["a -> b", "a <-> b", "!(a & !b) | false", "true & a"]
    program = compile_guards([tlkit.parse(t) for t in texts], names)
    rho = np.array([[0.7, -1.5], [-2.0, 3.0], [0.25, 0.5]])
    for k, text in enumerate(texts):
        expected = tlkit.robustness(tlkit.parse(text), {"a": rho[:, [0]], "b": rho[:, [1]]}, rho_max=2.0)
        assert_allclose(evaluate(program, np.full(3, k), rho, rho_max=2.0), expected)
    with pytest.raises(tlkit.InvalidAutomatonError, match="must be Boolean"):
        compile_guards([tlkit.parse("F a")], names)


def test_dense_rewards_by_hand():
    product = learners.Product(learners.GridGame(PAPER.with_changes(reward=learners.RewardSettings("dense"))))
    q0 = np.array([0])
    before = np.array([[cell(1, 0), cell(1, 4)]])
    after = np.array([[cell(0, 0), cell(2, 4)]])  # A1 steps onto c, A2 steps down
    rewards, r_global = product.rewards(q0, before, after)
    assert_allclose(r_global, [0.5])            # D_q0 = a | b | c, c reached
    local = product.local_rewards(q0, before, after)
    # only A1 moved: c reached (0.5); only A2 moved: best of A1 at (1,0) -> c is 0.5 - 1
    assert_allclose(local, [[0.5, -0.5]])
    assert_allclose(rewards, [[0.9 * 0.5 + 0.1 * 0.5, 0.9 * 0.5 + 0.1 * -0.5]])
    q3 = np.array([3])  # c done: D = a | b
    assert_allclose(product.global_reward(q3, after), [max(0.5 - 3, 0.5 - 3)])


def test_sparse_reward_and_termination():
    product = learners.Product(learners.GridGame(PAPER.with_changes(reward=learners.RewardSettings("sparse"))))
    q6 = np.array([6])  # b and c done; a pending
    cells = np.array([[cell(1, 3), cell(4, 4)]])
    on_a = np.array([[cell(0, 3), cell(4, 4)]])
    assert_allclose(product.global_reward(q6, cells), [0.0])
    assert_allclose(product.global_reward(q6, on_a), [1.0])
    rng = np.random.default_rng(0)
    step = product.step(cells, q6, np.array([[UP, DOWN]]), rng)
    assert step.cells.tolist() == on_a.tolist() and step.q.tolist() == [7] and step.terminated.tolist() == [True]
    assert_allclose(step.rewards, [[1.0, 0.9 * 1.0 + 0.1 * 0.0]])  # A2 alone moving advances nothing
    assert product.fsa.states[7].name == "qf" and product.terminal_states.tolist() == [False] * 7 + [True]


def test_trap_terminates():
    data = PAPER.to_dict()
    data["spec"] = {"formula": "!b U a"}
    product = learners.Product(learners.GridGame(parse_scenario(data)))
    q = np.array([product.q_start])
    step = product.step(np.array([[cell(4, 0), cell(3, 3)]]), q, np.array([[UP, LEFT]]), np.random.default_rng(0))
    assert product.trap[step.q[0]] and step.terminated.tolist() == [True]


def test_env_passes_the_pettingzoo_conformance_tests():
    for observation in ("joint", "local"):
        parallel_api_test(learners.GridEnv("paper-slip", observation=observation), num_cycles=100)
    parallel_seed_test(lambda: learners.GridEnv("paper-slip"), num_cycles=100)


def test_env_same_seed_same_episode_and_truncation():
    def episode(seed):
        env = learners.GridEnv("paper-slip", max_cycles=30)
        env.reset(seed=seed)
        rng = np.random.default_rng(99)
        out = []
        while env.agents:
            actions = {a: int(rng.integers(4)) for a in env.agents}
            obs, rew, term, trunc, info = env.step(actions)
            out.append((obs["A1"].tolist(), rew["A1"], term["A1"], trunc["A1"], info["A1"]["q"]))
        return out
    first = episode(5)
    assert first == episode(5) and first != episode(6)
    assert first[-1][2] or (first[-1][3] and len(first) == 30)
    env = learners.GridEnv("paper", render_mode="ansi")
    env.reset(seed=0)
    assert "automaton q0" in env.render()
    obs, *_ = env.step({"A1": UP, "A2": DOWN})
    assert obs["A1"].tolist() == [cell(3, 0), cell(1, 4), 0]
