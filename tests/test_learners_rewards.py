"""Reward designs against hand-computed values (paper layout: a = (0, 3), b = (3, 2), c = (0, 0))."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from learners import GridGame, Product, load_scenario
from learners.model.settings import RewardSettings
from learners.spec.rewards import automaton_levels, global_reward, potential, transition_table

A, B, C = 3, 17, 0      # site cells (row * 5 + col)
FAR = 12                # (2, 2): no site


def _product(formula="F a & F b & F c"):
    return Product(GridGame(load_scenario("paper").with_changes(spec=formula)))


PAPER = _product()


def _reward(settings, q, cells, gamma=0.9, product=PAPER):
    return float(global_reward(product, settings, gamma, np.array([q]), np.array([cells]))[0])


def test_levels_count_the_tasks_left():
    # q0 nothing done; q1 a, q2 b, q3 c; q4 a b, q5 a c, q6 b c; qf all.
    assert automaton_levels(PAPER).tolist() == [3, 2, 2, 2, 1, 1, 1, 0]
    assert potential(PAPER).tolist() == [-3, -2, -2, -2, -1, -1, -1, 0]


def test_sparse_pays_each_level_passed():
    sparse = RewardSettings("sparse")
    assert _reward(sparse, 0, [FAR, FAR]) == 0.0           # no advance
    assert _reward(sparse, 0, [C, FAR]) == 1.0             # c: q0 -> q3, 3 - 2
    assert _reward(sparse, 0, [C, B]) == 2.0               # b and c at once: q0 -> q6, 3 - 1
    assert _reward(sparse, 6, [A, FAR]) == 1.0             # the last task
    assert _reward(sparse, 3, [C, FAR]) == 0.0             # c again: q3 stays


def test_step_cost_is_paid_on_every_step():
    cost = RewardSettings("sparse", step_cost=0.05)
    assert _reward(cost, 0, [FAR, FAR]) == pytest.approx(-0.05)
    assert _reward(cost, 0, [C, B]) == pytest.approx(1.95)


def test_automaton_shaping_is_gamma_phi_next_minus_phi():
    shaped = RewardSettings("sparse", shaping="automaton")
    # Staying in q0: 0 + 0.9 * (-3) - (-3) = 0.3; q0 -> q3: 1 + 0.9 * (-2) + 3 = 2.2; q6 -> qf: 1 + 0 + 1 = 2.
    assert _reward(shaped, 0, [FAR, FAR]) == pytest.approx(0.3)
    assert _reward(shaped, 0, [C, FAR]) == pytest.approx(2.2)
    assert _reward(shaped, 6, [A, FAR]) == pytest.approx(2.0)
    # Over a whole episode the shaping telescopes: the sum of gamma^t F_t is -Phi(q0) = 3 on reaching qf.
    table = transition_table(PAPER, RewardSettings("dense", shaping="automaton"), 0.9)
    path = [0, 0, 3, 3, 6, 7]
    assert sum(0.9 ** t * table[a, b] for t, (a, b) in enumerate(zip(path, path[1:], strict=False))) == pytest.approx(3.0)


def test_dense_is_the_guard_robustness():
    dense = RewardSettings("dense")
    # From q0 the guard is a | b | c: the best of 0.5 - distance to a (A1), b (A2), c (A1 or A2).
    assert _reward(dense, 0, [FAR, FAR]) == pytest.approx(0.5 - 1)   # (2, 2) is 1 move from b
    assert _reward(dense, 0, [24, 24]) == pytest.approx(0.5 - 3)     # (4, 4): b 3 moves away, a 5, c 8
    assert _reward(dense, 0, [C, FAR]) == pytest.approx(0.5)
    assert _reward(RewardSettings("dense", step_cost=0.1), 0, [C, FAR]) == pytest.approx(0.4)


def test_the_trap_pays_nothing_and_has_the_lowest_potential():
    product = _product("!b U a")        # b before a falls into the trap
    trap = int(np.flatnonzero(product.trap)[0])
    levels = automaton_levels(product)
    assert np.isinf(levels[trap]) and levels[product.q_start] == 1
    assert potential(product)[trap] == -2
    q0 = product.q_start
    assert _reward(RewardSettings("sparse"), q0, [FAR, B], product=product) == 0.0
    assert _reward(RewardSettings("sparse"), q0, [A, FAR], product=product) == 1.0
    shaped = RewardSettings("sparse", shaping="automaton")
    assert _reward(shaped, q0, [FAR, B], gamma=0.5, product=product) == pytest.approx(0.5 * -2 + 1)


def test_the_step_into_the_trap_pays_its_cost_for_ever():
    product = _product("!b U a")
    q0 = product.q_start
    cost = RewardSettings("sparse", step_cost=0.05)
    # 0 (the trap's base) - 0.05 (this step) - 0.05 * 0.9 / (1 - 0.9) (every step after it, discounted)
    assert _reward(cost, q0, [FAR, B], product=product) == pytest.approx(-0.05 - 0.45)
    assert _reward(cost, q0, [FAR, FAR], product=product) == pytest.approx(-0.05)   # elsewhere the step alone
    assert _reward(cost, q0, [A, FAR], product=product) == pytest.approx(0.95)
    dense = RewardSettings("dense", step_cost=0.1)
    into = _reward(dense, q0, [FAR, B], gamma=0.5, product=product)
    assert into == pytest.approx(_reward(RewardSettings("dense"), q0, [FAR, B], gamma=0.5, product=product) - 0.2)
    assert _reward(RewardSettings("sparse"), q0, [FAR, B], product=product) == 0.0   # no step cost: nothing


TRAPPED = _product("!b U a")


@settings(max_examples=60, deadline=None)
@given(gamma=st.floats(0.05, 0.99), cost=st.floats(0.001, 1.0), t=st.integers(0, 40))
def test_failing_at_any_step_is_worth_never_finishing(gamma, cost, t):
    # t steps without an advance, then the step into the trap: the discounted return of paying the step
    # cost for ever, whenever the trap comes, so no policy gains by ending its episode there.
    product = TRAPPED
    table = transition_table(product, RewardSettings("sparse", step_cost=cost), gamma)
    q0, trap = product.q_start, int(np.flatnonzero(product.trap)[0])
    ret = sum(gamma ** k * table[q0, q0] for k in range(t)) + gamma ** t * table[q0, trap]
    assert ret == pytest.approx(-cost / (1 - gamma), rel=1e-9)


def test_a_monitor_without_a_discount_adds_no_cost_for_ever():
    from learners.spec.monitor import SpecMonitor

    undiscounted = SpecMonitor.of("!b U a", reward="sparse", step_cost=0.05)   # gamma 1: unbounded, none added
    discounted = SpecMonitor.of("!b U a", reward="sparse", step_cost=0.05, gamma=0.8)
    trap = int(np.flatnonzero(undiscounted.trap)[0])
    start = undiscounted.fsa.initial
    assert undiscounted.design.table[start, trap] == pytest.approx(-0.05)
    assert discounted.design.table[start, trap] == pytest.approx(-0.05 - 0.2)
