"""The team model (learners.model.team) and labels tables (learners.model.labelling): every rule by example, every error path."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from learners.model.labelling import LabelTable, load_labels, parse_labels
from learners.model.team import AgentMDP, Team, transition_bytes
from tlkit.errors import BudgetExceededError, ScenarioError, ShapeError


def line(name="A", n=3, start=0):
    """A line of ``n`` states, actions left / right, walls keep the agent."""
    moves = np.stack([np.maximum(np.arange(n) - 1, 0), np.minimum(np.arange(n) + 1, n - 1)], axis=1)
    return AgentMDP.deterministic(name, moves, start=start, action_names=("left", "right"))


def coin(name="C"):
    """Two states, one action: from 0 to 0 or 1 with 0.25 / 0.75; 1 absorbing."""
    return AgentMDP(name, 2, 1, 0, np.array([0, 2, 3]), np.array([0, 1, 1]), np.array([0.25, 0.75, 1.0]))


# -- AgentMDP -------------------------------------------------------------------------------------


def test_deterministic_agent_and_its_reading():
    a = line()
    assert (a.n_states, a.n_actions, a.n_transitions, a.max_successors, a.is_deterministic) == (3, 2, 6, 1, True)
    assert a.action_names == ("left", "right") and a.nbytes == transition_bytes(6, 6) == 8 * 7 + 8 * 6 + 24 * 6
    assert_array_equal(a.distribution(1, 1)[0], [2])
    assert_array_equal(a.nominal, [[0, 1], [0, 2], [1, 2]])
    b = a.renamed("B", start=2)
    assert (b.name, b.start) == ("B", 2)
    for key in ("indptr", "successors", "probabilities", "cumulative", "nominal"):
        assert_array_equal(getattr(b, key), getattr(a, key))


def test_cumulative_is_a_running_sum_within_each_row_ending_in_one():
    a = AgentMDP.from_entries("X", 3, 1, [0, 0, 0, 1, 2], [2, 0, 1, 1, 2], [0.1, 0.2, 0.7, 1.0, 1.0], start=0)
    assert_array_equal(a.indptr, [0, 3, 4, 5])
    assert_array_equal(a.successors, [0, 1, 2, 1, 2])
    assert a.cumulative.tolist() == [0.2, 0.2 + 0.7, 1.0, 1.0, 1.0]
    assert not a.cumulative.flags.writeable and not a.successors.flags.writeable


def test_sampling_rule_first_successor_whose_cumulative_exceeds_u():
    a = coin()
    u = np.array([0.0, 0.2499, 0.25, 0.9999])
    assert a.sample(np.zeros(4, int), np.zeros(4, int), u).tolist() == [0, 0, 1, 1]
    assert a.sample(np.ones(2, int), np.zeros(2, int), np.array([0.0, 0.999])).tolist() == [1, 1]
    succ, prob, cum = a.padded()
    assert succ.shape == (2, 1, 2) and prob[1, 0].tolist() == [1.0, 0.0] and cum[1, 0].tolist() == [1.0, 2.0]
    assert ((cum[0, 0][None, :] <= u[:, None]).sum(-1)).tolist() == [0, 0, 1, 1]  # the padded form, same rule


def test_nominal_defaults_to_the_most_likely_successor_lowest_among_ties():
    t = np.zeros((3, 2, 3))
    t[0, 0, [0, 1]] = [0.3, 0.7]
    t[0, 1, [1, 2]] = 0.5
    t[1, :, 1] = 1.0
    t[2, :, 0] = t[2, :, 2] = 0.5
    a = AgentMDP.from_dense("D", t, start=0)
    assert_array_equal(a.nominal, [[1, 1], [1, 1], [0, 0]])
    given_ = AgentMDP.from_dense("D", t, start=0, nominal=np.array([[0, 2], [1, 1], [2, 0]]))
    assert_array_equal(given_.nominal, [[0, 2], [1, 1], [2, 0]])


def test_from_entries_sums_duplicates_and_drops_zeros():
    a = AgentMDP.from_entries("E", 2, 1, [0, 0, 0, 1], [1, 1, 0, 0], [0.25, 0.25, 0.5, 1.0], start=1)
    assert a.successors.tolist() == [0, 1, 0] and a.probabilities.tolist() == [0.5, 0.5, 1.0]
    b = AgentMDP.from_entries("E", 2, 1, [0, 0, 1], [0, 1, 1], [1.0, 0.0, 1.0], start=0)
    assert b.successors.tolist() == [0, 1]


BAD_AGENTS = {
    "n_states not an integer": (lambda: AgentMDP("A", 2.0, 1, 0, [0, 1, 2], [0, 1], [1, 1]), "n_states must be an"),
    "bool start": (lambda: AgentMDP("A", 2, 1, True, [0, 1, 2], [0, 1], [1, 1]), "start must be an integer"),
    "no actions": (lambda: AgentMDP("A", 2, 0, 0, [0], [], []), "at least one state and one action"),
    "start outside": (lambda: AgentMDP("A", 2, 1, 2, [0, 1, 2], [0, 1], [1, 1]), r"start 2 is outside \[0, 2\)"),
    "indptr length": (lambda: AgentMDP("A", 2, 1, 0, [0, 2], [0, 1], [1, 1]), "indptr must have 3 entries"),
    "indptr end": (lambda: AgentMDP("A", 2, 1, 0, [0, 1, 1], [0], [1]), "has no successor"),
    "indptr total": (lambda: AgentMDP("A", 2, 1, 0, [0, 1, 3], [0, 1], [1, 1]), "indptr must have"),
    "shapes": (lambda: AgentMDP("A", 2, 1, 0, [0, 1, 2], [0, 1], [1, 1, 1]), "must be equal 1-D shapes"),
    "successor outside": (lambda: AgentMDP("A", 2, 1, 0, [0, 1, 2], [0, 2], [1, 1]), r"states in \[0, 2\)"),
    "zero probability": (lambda: AgentMDP("A", 2, 1, 0, [0, 2, 3], [0, 1, 1], [1, 0, 1]), "finite and positive"),
    "nan probability": (lambda: AgentMDP("A", 2, 1, 0, [0, 1, 2], [0, 1], [np.nan, 1]), "finite and positive"),
    "not increasing": (lambda: AgentMDP("A", 2, 1, 0, [0, 2, 3], [1, 0, 1], [0.5, 0.5, 1]), "distinct and increasing"),
    "repeated": (lambda: AgentMDP("A", 2, 1, 0, [0, 2, 3], [1, 1, 1], [0.5, 0.5, 1]), "distinct and increasing"),
    "sum": (lambda: AgentMDP("A", 2, 1, 0, [0, 2, 3], [0, 1, 1], [0.5, 0.4, 1]), "state 0, action 0 sum to 0.9"),
    "action names": (lambda: AgentMDP("A", 2, 1, 0, [0, 1, 2], [0, 1], [1, 1], ("x", "y")), "2 action names"),
    "nominal shape": (lambda: AgentMDP("A", 2, 1, 0, [0, 1, 2], [0, 1], [1, 1], (), np.zeros(2, int)),
                      r"nominal moves must have shape \(2, 1\)"),
    "nominal not a successor": (lambda: AgentMDP("A", 2, 1, 0, [0, 1, 2], [0, 1], [1, 1], (), [[1], [1]]),
                                "nominal move 1 of state 0, action 0 is not one of its successors"),
    "moves not 2-D": (lambda: AgentMDP.deterministic("A", np.zeros(3, int), start=0), "moves must be"),
    "entries shapes": (lambda: AgentMDP.from_entries("A", 2, 1, [0], [0, 1], [1], start=0), "equal 1-D"),
    "entries row": (lambda: AgentMDP.from_entries("A", 2, 1, [0, 2], [0, 1], [1, 1], start=0),
                    r"rows must be in \[0, 2\)"),
    "entries successor": (lambda: AgentMDP.from_entries("A", 2, 1, [0, 1], [0, 5], [1, 1], start=0),
                          r"states in \[0, 2\)"),
    "dense shape": (lambda: AgentMDP.from_dense("A", np.ones((2, 1, 3)), start=0), "must be \\(n_states"),
}


@pytest.mark.parametrize("case", list(BAD_AGENTS))
def test_agent_errors(case):
    make, message = BAD_AGENTS[case]
    with pytest.raises(ShapeError, match=message):
        make()


# -- Team -----------------------------------------------------------------------------------------


def two():
    """Line agent A (3 states, 2 actions) and coin agent C (2 states, 1 action): heterogeneous."""
    rob_a = np.array([[-1.0, -1.0, 2.0], [-np.inf] * 3])
    rob_c = np.array([[0.5, -0.5], [-3.0, 4.0]])
    return Team((line(), coin()), ("end", "heads"), (rob_a, rob_c))


def test_team_sizes_and_labels_of_heterogeneous_agents():
    team = two()
    assert (team.n_agents, team.n_props, team.agent_names) == (2, 2, ("A", "C"))
    assert team.state_shape == (3, 2) and team.action_shape == (2, 1)
    assert (team.n_joint_states, team.n_joint_actions) == (6, 2)
    assert team.start.tolist() == [0, 0]
    assert team.capable.tolist() == [[True, False], [True, True]]
    states = np.array([[2, 0], [0, 1], [0, 0]])
    rho = team.proposition_robustness(states)
    assert_allclose(rho, [[2.0, -3.0], [-0.5, 4.0], [0.5, -3.0]])  # max over the agents; A cannot serve heads
    assert team.valuation(states).tolist() == [1, 2, 1]
    bits = team.agent_bits()
    assert_array_equal(bits[0][states[:, 0]] | bits[1][states[:, 1]], [1, 2, 1])
    assert team.nbytes == sum(a.nbytes for a in team.agents) + 2 * 8 * 5


def test_joint_index_agent_zero_most_significant_mixed_radix():
    team = two()
    assert team.joint_index(np.array([[0, 0], [0, 1], [1, 0], [2, 1]])).tolist() == [0, 1, 2, 5]
    assert team.joint_states(np.array([5, 2])).tolist() == [[2, 1], [1, 0]]
    assert team.joint_action_index(np.array([[1, 0]])).tolist() == [1]
    assert team.joint_actions(np.array([1])).tolist() == [[1, 0]]


@settings(max_examples=60)
@given(st.lists(st.integers(1, 7), min_size=1, max_size=4), st.data())
def test_joint_index_round_trips(sizes, data):
    agents = tuple(AgentMDP.deterministic(f"a{i}", np.tile(np.arange(n)[:, None], (1, k)), start=0)
                   for i, (n, k) in enumerate(zip(sizes, reversed(sizes), strict=True)))
    team = Team(agents, (), tuple(np.zeros((0, n)) for n in sizes))
    states = np.array(data.draw(st.lists(st.tuples(*[st.integers(0, n - 1) for n in sizes]), min_size=1, max_size=9)))
    index = team.joint_index(states)
    assert_array_equal(team.joint_states(index), states)
    assert ((index >= 0) & (index < team.n_joint_states)).all()
    assert_array_equal(index, np.ravel_multi_index(tuple(states.T), team.state_shape))
    every = np.arange(team.n_joint_states)
    assert_array_equal(team.joint_index(team.joint_states(every)), every)
    actions = team.joint_actions(np.arange(team.n_joint_actions))
    assert_array_equal(team.joint_action_index(actions), np.arange(team.n_joint_actions))
    if sizes[0] > 1:  # agent 0 most significant: its unit step is the product of the others' sizes
        assert team.joint_index(np.array([[1] + [0] * (len(sizes) - 1)]))[0] == math.prod(sizes[1:])


def test_team_sampling_draws_one_uniform_per_agent_and_step():
    team = two()
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    states = np.array([[1, 0]] * 6)
    out = team.sample(states, np.array([[1, 0]] * 6), rng_a)
    u = rng_b.random((6, 2))
    assert out[:, 0].tolist() == [2] * 6
    assert out[:, 1].tolist() == (u[:, 1] >= 0.25).astype(int).tolist()


def test_with_propositions_reorders_and_flat_concatenates():
    team = two().with_propositions(["heads", "end"])
    assert team.propositions == ("heads", "end") and team.robustness[1][0].tolist() == [-3.0, 4.0]
    flat = team.flat()
    assert flat.n_states.tolist() == [3, 2] and flat.n_actions.tolist() == [2, 1]
    assert flat.row_offset.tolist() == [0, 6] and flat.indptr.tolist() == [0, 1, 2, 3, 4, 5, 6, 8, 9]
    assert flat.successors.tolist() == [0, 1, 0, 2, 1, 2, 0, 1, 1]
    assert flat.nominal.tolist() == [0, 1, 0, 2, 1, 2, 1, 1]
    assert flat.robustness.shape == (2, 2, 3) and flat.robustness[1, :, 2].tolist() == [-np.inf, -np.inf]
    with pytest.raises(ShapeError, match="labels no proposition 'tails'"):
        team.with_propositions(["tails"])


def test_derived_views_keep_every_field_nominal_included():
    # a nominal move that is not the most likely one: a view rebuilt by hand would lose it
    agent = AgentMDP.from_dense("C", np.array([[[0.25, 0.75]], [[0.0, 1.0]]]), start=0, nominal=np.array([[0], [1]]))
    assert agent.nominal.tolist() == [[0], [1]]
    for view in (agent.renamed("D"), agent.renamed("D", start=1), agent.replace(start=1), agent.replace(name="E")):
        assert_array_equal(view.nominal, agent.nominal)
        assert view.action_names == agent.action_names
        for key in ("indptr", "successors", "probabilities", "cumulative"):
            assert_array_equal(getattr(view, key), getattr(agent, key))
    assert agent.replace(start=1).start == 1 and agent.renamed("D").name == "D"
    swapped = agent.replace(nominal=np.array([[1], [1]]))
    assert swapped.nominal.tolist() == [[1], [1]] and agent.nominal.tolist() == [[0], [1]]
    with pytest.raises(ShapeError, match="nominal move 0 of state 1"):
        agent.replace(nominal=np.array([[0], [0]]))
    team = Team((agent, line("L")), ("p",), (np.array([[-1.0, 1.0]]), np.array([[-1.0, -1.0, 1.0]])), layout="here")
    for view in (team.replace(propositions=("q",)), team.with_propositions(["p"]),
                 team.replace(agents=(agent.replace(start=1), line("L")))):
        assert_array_equal(view.agents[0].nominal, agent.nominal) and view.layout == "here"
        assert view.agent_bits()[1].tolist() == [0, 0, 1]
    assert team.replace(propositions=("q",)).propositions == ("q",)


def test_dense_view_of_the_sparse_transitions():
    dense = coin().dense()
    assert dense.shape == (2, 1, 2) and dense[:, 0].tolist() == [[0.25, 0.75], [0.0, 1.0]]


BAD_TEAMS = {
    "no agents": (lambda: Team((), (), ()), "at least one AgentMDP"),
    "not an agent": (lambda: Team(("A",), (), ()), "at least one AgentMDP"),
    "same names": (lambda: Team((line(), line()), (), (np.zeros((0, 3)),) * 2), "agent names must be distinct"),
    "same propositions": (lambda: Team((line(),), ("p", "p"), (np.zeros((2, 3)),)), "proposition names must be"),
    "tables count": (lambda: Team((line(),), (), ()), r"one table per agent \(1\), found 0"),
    "table shape": (lambda: Team((line(),), ("p",), (np.zeros((1, 2)),)), r"shape \(1, 3\), found \(1, 2\)"),
    "nan": (lambda: Team((line(),), ("p",), (np.array([[0.0, np.nan, 1.0]]),)), "contains NaN"),
}


@pytest.mark.parametrize("case", list(BAD_TEAMS))
def test_team_errors(case):
    make, message = BAD_TEAMS[case]
    with pytest.raises(ShapeError, match=message):
        make()


def test_state_and_action_checks():
    team = two()
    with pytest.raises(ShapeError, match=r"states must have shape \(B, 2\), found \(3,\)"):
        team.joint_index(np.zeros(3, int))
    with pytest.raises(ShapeError, match="states must be integers, found dtype float64"):
        team.valuation(np.zeros((1, 2)))
    with pytest.raises(ValueError, match=r"states of agent 'C' must be in \[0, 2\), found 2..2"):
        team.proposition_robustness(np.array([[0, 2]]))
    with pytest.raises(ValueError, match=r"actions of agent 'C' must be in \[0, 1\)"):
        team.sample(np.zeros((1, 2), int), np.array([[0, 1]]), np.random.default_rng(0))
    with pytest.raises(ShapeError, match=r"actions must have shape \(2, 2\), found \(1, 2\)"):
        team.check_actions(np.zeros((1, 2), int), 2)
    huge = Team(tuple(line(f"a{i}", n=2**16) for i in range(4)), (), (np.zeros((0, 2**16)),) * 4)
    assert huge.n_joint_states == 2**64
    with pytest.raises(BudgetExceededError, match="beyond 64-bit indices"):
        huge.joint_index(np.zeros((1, 4), int))


# -- labels tables --------------------------------------------------------------------------------


def test_labels_states_values_and_agents():
    labels = parse_labels({"goal": [3], "near": {"values": [0.5, -1, 2, 0]}, "mine": {"states": 1, "agents": ["b"]}},
                          n_states=4)
    assert labels.propositions == ("goal", "near", "mine") and labels.n_states == 4
    assert labels.values.tolist() == [[-1, -1, -1, 1], [0.5, -1, 2, 0], [-1, 1, -1, -1]]
    assert labels.agents == (None, None, ("b",))
    a, b = labels.for_agents(["a", "b"])
    assert a[2].tolist() == [-np.inf] * 4 and b[2].tolist() == [-1, 1, -1, -1] and a[0].tolist() == b[0].tolist()


def test_labels_file(tmp_path):
    path = tmp_path / "labels.toml"
    path.write_text("[labels]\ngoal = [15]\nhole = [5, 7, 11, 12]\n")
    labels = load_labels(path, n_states=16)
    assert labels.propositions == ("goal", "hole") and (labels.values[1] > 0).sum() == 4


BAD_LABELS = {
    "empty": ({}, "no proposition is labelled"),
    "name": ({"": [1]}, "a proposition name must be a non-empty string"),
    "unknown key": ({"p": {"states": [1], "colour": 1}}, r"labels.p.colour: unknown key"),
    "both": ({"p": {"states": [1], "values": [0, 0, 0, 0]}}, "exactly one of 'states' or 'values'"),
    "neither": ({"p": {"agents": ["a"]}}, "exactly one of 'states' or 'values'"),
    "not a list": ({"p": "x"}, "a state or a non-empty list of states"),
    "empty list": ({"p": []}, "a state or a non-empty list of states"),
    "not an int": ({"p": [1, 2.0]}, r"labels.p\[1\]: a state index \(integer\)"),
    "bool": ({"p": [True]}, r"labels.p\[0\]: a state index"),
    "outside": ({"p": [4]}, r"labels.p\[0\]: 4 is not a state in \[0, 4\)"),
    "values length": ({"p": {"values": [1, 2]}}, r"one robustness value per state \(4\) is expected, found 2 values"),
    "values type": ({"p": {"values": "abc"}}, "one robustness value per state"),
    "value nan": ({"p": {"values": [0, float("nan"), 0, 0]}}, r"labels.p.values\[1\]: a finite number"),
    "value bool": ({"p": {"values": [0, False, 0, 0]}}, r"labels.p.values\[1\]: a finite number"),
    "agents": ({"p": {"states": [1], "agents": []}}, "a non-empty list of agent names"),
    "agents type": ({"p": {"states": [1], "agents": [1]}}, "a non-empty list of agent names"),
}


@pytest.mark.parametrize("case", list(BAD_LABELS))
def test_labels_errors(case):
    data, message = BAD_LABELS[case]
    with pytest.raises(ScenarioError, match=message):
        parse_labels(data, n_states=4)


def test_label_table_and_file_errors(tmp_path):
    with pytest.raises(ScenarioError, match="2 propositions need a table of that many rows"):
        LabelTable(("a", "b"), np.zeros((1, 3)), (None, None))
    with pytest.raises(ScenarioError, match="must be finite"):
        LabelTable(("a",), np.array([[np.inf]]), (None,))
    with pytest.raises(ScenarioError, match=r"labels.p.agents: 'z' names no agent \(agents: a, b\)"):
        parse_labels({"p": {"states": [0], "agents": ["z"]}}, n_states=2).for_agents(["a", "b"])
    with pytest.raises(ScenarioError, match="cannot read the labels file"):
        load_labels(tmp_path / "missing.toml", n_states=2)
    (tmp_path / "bad.toml").write_text("[labels\n")
    with pytest.raises(ScenarioError, match="not a TOML file"):
        load_labels(tmp_path / "bad.toml", n_states=2)
    (tmp_path / "none.toml").write_text("x = 1\n")
    with pytest.raises(ScenarioError, match=r"no \[labels\] table"):
        load_labels(tmp_path / "none.toml", n_states=2)
    (tmp_path / "extra.toml").write_text("x = 1\n[labels]\np = [0]\n")
    with pytest.raises(ScenarioError, match="x: unknown key"):
        load_labels(tmp_path / "extra.toml", n_states=2)
