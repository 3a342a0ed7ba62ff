"""verify reads the team: toy_text teams against Storm, heterogeneous agents, one joint index, size limits."""

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

import automata
from learners.model.labelling import parse_labels
from learners.model.team import AgentMDP, Team, joint_weights
from learners.model.toytext import make_env, team_from_env
from tests.grid_policies import dense
from tlkit import parse
from tlkit.errors import AutomatonTooLargeError, PolicyError
from verify import storm
from verify.chain import induced_chain
from verify.export import export_drn
from verify.model import TeamModel
from verify.optimal import optimal_probability
from verify.reach import bounded_reachability
from verify.rollout import simulate
from verify.verifier import Settings, verify_policy

#: A good FrozenLake 4x4 slippery policy by observation (0 left, 1 down, 2 right, 3 up).
LAKE_POLICY = np.array([0, 3, 3, 3, 0, 0, 0, 0, 3, 1, 0, 0, 0, 2, 1, 0])
LAKE_SPEC = "F goal & G !hole"


class Table:
    """A policy table indexed by observation (the team's ``layout.observation``), the same for every agent."""

    def __init__(self, table, observation):
        self.table, self.observation = np.asarray(table), np.asarray(observation)

    def act(self, states, q):
        return self.table[self.observation[states]]


def lake(horizon=30, agents=("agent",)):
    env = make_env("FrozenLake-v1", is_slippery=True)
    labels = parse_labels({"goal": [15], "hole": [5, 7, 11, 12]}, n_states=16)
    team = team_from_env(env, labels, agents=agents)
    return TeamModel(team, horizon, automata.translate(LAKE_SPEC), parse(LAKE_SPEC))


def product_mdp(model):
    """The product MDP written out the slow, obvious way (any team): rows per (state, joint action)."""
    team, fsa = model.team, model.fsa
    table = np.asarray(fsa.transition_table())
    tensors = [dense(agent) for agent in team.agents]
    joint = list(itertools.product(*(range(n) for n in team.state_shape)))
    acts = list(itertools.product(*(range(n) for n in team.action_shape)))
    val = {s: int(team.valuation(np.array([s]))[0]) for s in joint}
    index = {key: i for i, key in enumerate(itertools.product(joint, range(fsa.n_states)))}
    rows, cols, vals, groups = [], [], [], []
    for (s, q), i in index.items():
        groups.append(i * len(acts))
        for k, a in enumerate(acts):
            for s2 in joint:
                pr = np.prod([t[s[j], a[j], s2[j]] for j, t in enumerate(tensors)])
                if pr > 0:
                    rows.append(groups[-1] + k)
                    cols.append(index[(s2, int(table[q, val[s2]]))])
                    vals.append(pr)
    matrix = sp.csr_matrix((vals, (rows, cols)), shape=(len(index) * len(acts), len(index)))
    target = np.array([q in fsa.accepting for (_, q) in index])
    start = tuple(int(x) for x in team.start)
    return matrix, np.array(groups), target, index[(start, int(table[fsa.initial, val[start]]))], len(acts)


def brute_pmax(model):
    """max P(the automaton state after H moves is accepting): value iteration on :func:`product_mdp`'s matrix.

    Sinks loop on themselves, so an episode that ended keeps its verdict; an accepting state that
    can be left (``G !hole`` after the goal) counts only if the trace stays accepted.
    """
    matrix, groups, target, start, n_acts = product_mdp(model)
    v = target.astype(float)
    for _ in range(model.horizon):
        v = (matrix @ v).reshape(-1, n_acts).max(axis=1)
    return v[start]


def test_frozen_lake_exact_matches_storm_on_the_exported_chain(tmp_path):
    import stormpy

    model = lake()
    policy = Table(LAKE_POLICY, model.team.layout.observation)
    chain = induced_chain(model, policy)
    ours = bounded_reachability(chain.matrix, chain.accepting, model.horizon, initial=chain.initial).probability
    path = export_drn(chain, tmp_path / "lake.drn")
    drn = stormpy.build_model_from_drn(str(path))
    prop = stormpy.parse_properties(f'P=? [ F<={model.horizon} "accept" ]')[0]
    theirs = stormpy.model_checking(drn, prop, environment=storm.environment()).get_value(chain.initial)
    assert 0.3 < ours < 0.95 and abs(ours - theirs) <= 1e-9
    # the best policy, by Storm's Pmax on the product MDP and by tlkit's value iteration
    matrix, groups, target, start, _ = product_mdp(model)
    pmax = storm.check_bounded(storm.build_mdp(matrix, groups, target, start), model.horizon, maximize=True)
    assert abs(optimal_probability(model) - pmax) <= 1e-9 and pmax >= ours - 1e-12


def test_frozen_lake_interval_contains_the_exact_value():
    model = lake()
    verdict = verify_policy(model, Table(LAKE_POLICY, model.team.layout.observation), np.random.default_rng(4),
                            Settings(episodes=20_000, exact=True, confidence=0.99))
    assert verdict.disagreements == 0 and verdict.ci.low <= verdict.exact_probability <= verdict.ci.high
    assert verdict.optimal_probability >= verdict.exact_probability - 1e-12


def test_two_agents_on_one_lake():
    # two copies of the lake (a 256-state joint space)
    model = lake(horizon=12, agents=("a", "b"))
    policy = Table(LAKE_POLICY, model.team.layout.observation)
    verdict = verify_policy(model, policy, np.random.default_rng(1), Settings(episodes=8000, exact=True,
                                                                            confidence=0.99))
    # "F goal" is served by either agent, "G !hole" needs both out of the holes
    assert 0.05 < verdict.exact_probability < 0.95 and verdict.chain_states > 100
    assert verdict.ci.low <= verdict.exact_probability <= verdict.ci.high
    assert abs(verdict.optimal_probability - brute_pmax(model)) <= 1e-12


def heterogeneous(horizon=5, seed=0):
    """Agent A: 3 states, 2 actions; agent B: 4 states, 3 actions; both random sparse MDPs."""
    rng = np.random.default_rng(seed)
    agents = []
    for name, (n, m) in (("A", (3, 2)), ("B", (4, 3))):
        t = rng.random((n, m, n)) * (rng.random((n, m, n)) < 0.5) + 0.05 * np.eye(n)[rng.integers(0, n, (n, m))]
        agents.append(AgentMDP.from_dense(name, t / t.sum(axis=2, keepdims=True), start=0))
    robust = (np.array([[-1.0, -1.0, 1.0], [-np.inf] * 3]), np.array([[-1.0, 0.5, -1.0, -1.0], [-1, -1, -1, 2.0]]))
    team = Team(tuple(agents), ("a", "b"), robust)
    spec = "F a & F b"
    return TeamModel(team, horizon, automata.translate(spec), parse(spec))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pmax_on_a_heterogeneous_team_matches_brute_force(seed):
    model = heterogeneous(horizon=6, seed=seed)
    expected = brute_pmax(model)
    assert 0.0 < expected <= 1.0
    assert abs(optimal_probability(model) - expected) <= 1e-12
    matrix, groups, target, start, _ = product_mdp(model)
    assert abs(storm.check_bounded(storm.build_mdp(matrix, groups, target, start), 6, maximize=True) - expected) <= 1e-9


class JointTable:
    """A policy that acts on the joint index: ``actions[team.joint_index(states), q]`` (agent 0 most significant)."""

    def __init__(self, team, n_q, seed):
        self.team = team
        self.actions = np.stack([np.random.default_rng(seed + i).integers(0, a, (team.n_joint_states, n_q))
                                 for i, a in enumerate(team.action_shape)], axis=-1)

    def act(self, states, q):
        return self.actions[self.team.joint_index(states), q]


def brute_policy_value(model, policy):
    """P(accepted within H) of a joint-index policy, by iterating over joint states written with itertools."""
    team, fsa = model.team, model.fsa
    table = np.asarray(fsa.transition_table())
    tensors = [dense(agent) for agent in team.agents]
    joint = list(itertools.product(*(range(n) for n in team.state_shape)))
    final = np.array([q in fsa.accepting for q in range(fsa.n_states)])
    v = {(s, q): float(final[q]) for s in joint for q in range(fsa.n_states)}
    for _ in range(model.horizon):
        new = {}
        for (s, q), old in v.items():
            if (table[q] == q).all():
                new[(s, q)] = old
                continue
            a = policy.act(np.array([s]), np.array([q]))[0]
            total = 0.0
            for s2 in joint:
                pr = np.prod([t[s[j], a[j], s2[j]] for j, t in enumerate(tensors)])
                if pr > 0:
                    total += pr * v[(s2, int(table[q, int(team.valuation(np.array([s2]))[0])]))]
            new[(s, q)] = total
        v = new
    start = tuple(int(x) for x in team.start)
    return v[(start, int(table[fsa.initial, int(team.valuation(np.array([start]))[0])]))]


def test_one_joint_index_in_rollouts_chain_and_optimum():
    model = heterogeneous(horizon=5, seed=3)
    team = model.team
    policy = JointTable(team, int(model.fsa.n_states), seed=11)
    assert joint_weights(team.state_shape).tolist() == [4, 1]
    states = np.array([[2, 3], [1, 0], [0, 2]])
    assert (states @ joint_weights(team.state_shape)).tolist() == team.joint_index(states).tolist() == [11, 4, 2]
    chain = induced_chain(model, policy)
    normal = ~chain.absorbing
    # the chain's states are joint states of the team, and its rows follow the policy's moves
    assert team.joint_states(team.joint_index(chain.cells[normal])).tolist() == chain.cells[normal].tolist()
    exact = bounded_reachability(chain.matrix, chain.accepting, model.horizon, initial=chain.initial).probability
    assert abs(exact - brute_policy_value(model, policy)) <= 1e-12
    verdict = verify_policy(model, policy, np.random.default_rng(2), Settings(episodes=20_000, exact=True,
                                                                            confidence=0.999))
    assert verdict.exact_probability == pytest.approx(exact, abs=1e-15)
    assert verdict.ci.low <= exact <= verdict.ci.high and 0.05 < exact < 0.95
    assert exact <= verdict.optimal_probability + 1e-12
    assert abs(verdict.optimal_probability - brute_pmax(model)) <= 1e-12
    # every move of every rollout is a transition of the chain, between the same joint states
    index = {(tuple(c), int(q)): i for i, (c, q) in enumerate(zip(chain.cells.tolist(), chain.automaton, strict=True))
             if not chain.absorbing[i]}
    sink = {int(chain.automaton[i]): i for i in np.flatnonzero(chain.absorbing)}
    rollouts = simulate(model, policy, 300, np.random.default_rng(0))
    moves = 0
    for cells, qs, length in zip(rollouts.cells.tolist(), rollouts.automaton, rollouts.lengths, strict=True):
        path = [index.get((tuple(c), int(q)), sink.get(int(q))) for c, q in zip(cells[:length], qs[:length], strict=True)]
        assert None not in path
        moves += sum(chain.matrix[a, b] > 0 for a, b in itertools.pairwise(path))
    assert moves == int((rollouts.lengths - 1).sum()) > 300


def test_policy_actions_checked_per_agent():
    model = heterogeneous()

    class TooMany:
        def act(self, states, q):
            return np.column_stack([np.ones(len(q), dtype=np.int64), np.full(len(q), 2)])  # B has 3 actions: fine

    assert induced_chain(model, TooMany()).n_states > 1

    class Outside:
        def act(self, states, q):
            return np.full_like(states, 2)  # agent A has only 2 actions

    with pytest.raises(PolicyError, match="action 2 for agent 0, outside \\[0, 2\\)"):
        induced_chain(model, Outside())
    with pytest.raises(PolicyError, match="action 2 for agent 0"):
        simulate(model, Outside(), 3, np.random.default_rng(0))


def test_size_limits_are_checked_before_allocating():
    # 10^5 states per agent: the joint space has 10^10 states; the optimum would need 1.4e12
    # entries per iteration and is refused at once (no MemoryError), the chain refuses past its limit
    n = 100_000
    cells = np.arange(n)
    left, right = np.maximum(cells - 1, 0), np.minimum(cells + 1, n - 1)
    rows = np.concatenate([2 * cells, 2 * cells, 2 * cells + 1, 2 * cells + 1])  # a slippery line: mostly as asked
    line = AgentMDP.from_entries("A", n, 2, rows, np.concatenate([left, right, left, right]),
                                 np.repeat([0.9, 0.1, 0.1, 0.9], n), start=0)
    team = Team((line, line.renamed("B")), ("end",), (np.where(np.arange(n) == n - 1, 1.0, -1.0)[None, :],) * 2)
    model = TeamModel(team, 200_000, automata.translate("F end"), parse("F end"))
    with pytest.raises(AutomatonTooLargeError, match="entries per iteration, over the limit"):
        optimal_probability(model)

    class Wander:
        def act(self, states, q):
            return (states + q[:, None]) % 2

    with pytest.raises(AutomatonTooLargeError, match="more than 1,000 states"):
        induced_chain(model, Wander(), max_states=1000)
    # the model itself: proportional to its transitions (2 x 4 * 10^5 entries, under 30 MB), where one
    # agent's dense (S, A, S) tensor would take 160 GB
    assert line.n_transitions == 4 * n and team.nbytes < 30 * 2**20
