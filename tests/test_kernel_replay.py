"""The compiled kernels keep twins of the team model's rules; each is replayed here against the reference
on the same inputs: sampling (on the kernel's own uniforms), the joint index of states and actions, the
labels (proposition robustness and valuation) and the progress-guard robustness."""

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import learners
from automata.valuation import valuation_index, valuation_of
from learners.model.game import make_game
from learners.model.scenario import load_scenario
from learners.qlearning import kernels
from learners.spec.guard_robustness import evaluate
from tests.test_learners_team_model import heterogeneous_game

BATCH = 400


@pytest.fixture(scope="module", params=["paper", "paper-slip", "heterogeneous"])
def case(request):
    if request.param == "heterogeneous":
        product = learners.Product(heterogeneous_game("dense"))
    else:
        product = learners.Product(make_game(load_scenario(request.param)))
    return product, kernels.kernel_model(product, 10)


def _batch(team, seed):
    rng = np.random.default_rng(seed)
    states = np.column_stack([rng.integers(0, n, BATCH) for n in team.state_shape]).astype(np.int64)
    actions = np.column_stack([rng.integers(0, n, BATCH) for n in team.action_shape]).astype(np.int64)
    return states, actions


def test_kernel_sampling_is_the_teams_rule_on_the_same_uniforms(case):
    product, m = case
    team = product.team
    states, actions = _batch(team, 1)
    rng = kernels.seed_states([7])
    uniforms = np.empty(states.shape)
    moved = np.empty_like(states)
    for b in range(BATCH):
        replay = rng.copy()
        uniforms[b] = [kernels._uniform(replay, 0) for _ in range(team.n_agents)]
        kernels._move(m, states[b], actions[b], moved[b], rng, 0)
        assert rng[0] == replay[0]  # one draw per agent and step, in agent order
    assert_array_equal(moved, team.move(states, actions, uniforms))
    if team.agents[0].is_deterministic:
        assert m.deterministic


def test_kernel_joint_index_is_the_teams(case):
    product, m = case
    team = product.team
    states, actions = _batch(team, 2)
    index = team.joint_index(states)
    assert_array_equal([kernels._joint_index(s, m) for s in states], index)
    joint = team.joint_action_index(actions)
    decoded = np.empty_like(actions)
    for b in range(BATCH):
        kernels._decode(joint[b], m, decoded[b])
    assert_array_equal(decoded, actions)
    assert_array_equal(team.joint_actions(joint), actions)
    assert_array_equal(team.joint_states(index), states)


def test_kernel_labels_are_the_teams(case):
    product, m = case
    team = product.team
    states, _ = _batch(team, 3)
    rho = np.empty((BATCH, team.n_props))
    for b in range(BATCH):
        kernels._prop_rho(m, states[b], rho[b])
    assert_array_equal(rho, team.proposition_robustness(states))
    valuation = team.valuation(states)
    assert_array_equal([kernels._valuation(r) for r in rho], valuation)
    assert_array_equal(valuation_index(rho > 0), valuation)
    assert [valuation_of(row) for row in rho > 0] == valuation.tolist()


def test_kernel_guard_is_the_programs_robustness(case):
    product, m = case
    team = product.team
    states, _ = _batch(team, 4)
    rng = np.random.default_rng(5)
    rho = np.concatenate([team.proposition_robustness(states),
                          np.round(rng.normal(size=(BATCH, team.n_props)), 1)])  # ties and signs of every kind
    stack = np.empty(m.depth + 1)
    for q in range(product.n_states):
        which = np.full(rho.shape[0], q)
        expected = evaluate(product.guards, which, rho, rho_max=product.rho_max)
        assert_array_equal([kernels._guard(m, q, r, stack) for r in rho], expected)


@pytest.mark.parametrize("formula", ["F a & F b & F c", "!b U (a & X c)", "G (a -> F (b | c)) & F c"])
def test_monitor_guards_are_the_programs_robustness(formula):
    # the black-box monitor keeps its own one-step evaluator of the guards: it must agree with the program
    from learners.spec.guard_robustness import compile_guards
    from learners.spec.monitor import SpecMonitor

    monitor = SpecMonitor.of(formula, rho_max=2.0)
    fsa = monitor.fsa
    program = compile_guards([fsa.progress_guard(q) for q in range(fsa.n_states)], fsa.proposition_names)
    rho = np.round(np.random.default_rng(6).normal(size=(300, len(fsa.proposition_names))), 1)
    for q in range(fsa.n_states):
        expected = evaluate(program, np.full(rho.shape[0], q), rho, rho_max=2.0)
        assert_array_equal([monitor.guard_robustness(q, r) for r in rho], expected)
