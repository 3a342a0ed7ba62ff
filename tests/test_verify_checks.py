"""Rollouts, per-trace checks, disagreement detection, traces from files, reports and figures."""

import numpy as np
import pytest
from hypothesis import given, settings
from numpy.testing import assert_allclose, assert_array_equal

import automata
import verify
from learners.model.team import AgentMDP, Team
from tests.grid_policies import DOWN, RIGHT, grid_agent, grid_model, grid_team
from tests.strategies import formulas, traces
from tlkit import parse, robustness, satisfies
from tlkit.errors import PolicyError, ShapeError, TraceError
from verify.checks import spec_robustness
from verify.model import TeamModel
from verify.report import format_markdown, format_table
from verify.rollout import simulate
from verify.verifier import Settings, make_report, verify_policy, verify_traces


class Right:
    def act(self, cells, q):
        return np.full_like(cells, RIGHT)


def corridor(slip=0.0, horizon=5, spec="F a"):
    return grid_model(4, 1, [0], {"a": (2,)}, {"a": (0,)}, slip=slip, horizon=horizon, fsa=automata.translate(spec),
                      spec=parse(spec))


def test_every_public_name_imports():
    for name in verify.__all__:
        assert getattr(verify, name) is not None


def test_policy_and_model_satisfy_the_protocols():
    assert isinstance(Right(), verify.Policy)
    assert isinstance(corridor(), verify.Model)
    assert isinstance(corridor().fsa, verify.Automaton)


def test_deterministic_rollout_stops_at_acceptance():
    r = simulate(corridor(), Right(), 3, np.random.default_rng(0))
    assert r.cells.shape == (3, 6, 1) and r.lengths.tolist() == [3, 3, 3]
    assert r.cells[0, :, 0].tolist() == [0, 1, 2, 2, 2, 2]  # after the end the last position repeats
    names = [corridor().fsa.states[q].name for q in r.automaton[0, :3]]
    assert names == ["q0", "q0", "qf"]


def test_same_seed_same_rollouts_and_different_seed_differs():
    model = corridor(slip=0.5, horizon=8)
    a = simulate(model, Right(), 500, np.random.default_rng(42))
    b = simulate(model, Right(), 500, np.random.default_rng(42))
    c = simulate(model, Right(), 500, np.random.default_rng(43))
    assert_array_equal(a.cells, b.cells)
    assert not np.array_equal(a.cells, c.cells)


def test_rollout_labels_are_the_teams(monkeypatch):
    import verify.rollout

    fsa = automata.translate("F a & F b")
    model = grid_model(4, 3, [0, 3], {"a": (11,), "b": (8,)}, {"a": (0,), "b": (1,)}, slip=0.3, horizon=9, fsa=fsa,
                       spec=parse("F a & F b"))
    rollouts = simulate(model, Right(), 400, np.random.default_rng(7))
    monkeypatch.setattr(verify.rollout, "_TABLE_JOINT", 0)  # labels agent by agent, no joint table
    untabulated = simulate(model, Right(), 400, np.random.default_rng(7))
    for name in ("cells", "automaton", "valuations", "robustness", "lengths"):
        assert_array_equal(getattr(rollouts, name), getattr(untabulated, name))
    assert 1 < rollouts.lengths.min() and rollouts.lengths.max() == 10  # some finish, some run out of moves
    flat = rollouts.cells.reshape(-1, 2)
    assert_array_equal(rollouts.valuations.ravel(), model.team.valuation(flat))
    assert_allclose(rollouts.robustness.reshape(-1, 2), model.team.proposition_robustness(flat))


def test_model_takes_the_automatons_proposition_order():
    fsa = automata.translate("F a & F b")
    team = grid_team(4, 3, [0, 3], {"b": (8,), "zz": (1,), "a": (11,)}, {"a": (0,), "b": (1,), "zz": (0,)})
    model = TeamModel(team, 5, fsa, parse("F a & F b"))
    assert model.team.propositions == fsa.proposition_names
    states = np.array([[11, 8], [11, 0], [0, 0]])
    expected = [(1 << fsa.proposition_names.index("a")) | (1 << fsa.proposition_names.index("b")),
                1 << fsa.proposition_names.index("a"), 0]
    assert model.valuation(states).tolist() == expected
    with pytest.raises(ShapeError, match="labels no proposition 'b'"):
        TeamModel(grid_team(4, 3, [0], {"a": (11,)}, {"a": (0,)}), 5, fsa, parse("F a & F b"))
    with pytest.raises(ShapeError, match="horizon"):
        TeamModel(team, -1, fsa, parse("F a & F b"))


def test_model_errors_name_the_problem():
    model = corridor()

    class NoTeam:
        fsa, spec, horizon, team = model.fsa, model.spec, 3, None

    with pytest.raises(ShapeError, match="needs a team"):
        simulate(NoTeam(), Right(), 2, np.random.default_rng(0))

    class Unordered(NoTeam):
        team = grid_team(4, 1, [0], {"x": (1,), "a": (2,)}, {"a": (0,), "x": (0,)})

    with pytest.raises(ShapeError, match="automaton's, in its order"):
        simulate(Unordered(), Right(), 2, np.random.default_rng(0))


def test_sampling_draws_the_transition_probabilities():
    agent = grid_agent("A", 3, 3, 0, slip=0.4, obstacles=[4])
    team = Team((agent,), (), (np.zeros((0, 9)),))
    n = 200_000
    cells = np.full((n, 1), 1)
    actions = np.full((n, 1), DOWN)  # into the obstacle
    drawn = np.bincount(team.sample(cells, actions, np.random.default_rng(1)).ravel(), minlength=9) / n
    expected = np.zeros(9)
    succ, prob = agent.distribution(1, DOWN)
    expected[succ] = prob
    assert_allclose(drawn, expected, atol=4 * np.sqrt(0.25 / n))


def test_padded_view_follows_the_teams_rule_on_heterogeneous_agents():
    # AgentMDP.padded() promises (cumulative <= u).sum(-1) picks the successor Team.sample draws:
    # same draws, same moves; one uniform per agent and step, the first cumulative above it
    rng = np.random.default_rng(5)
    dense = rng.random((3, 2, 3)) * (rng.random((3, 2, 3)) < 0.7) + np.eye(3)[:, None, :]
    small = AgentMDP.from_dense("s", dense / dense.sum(axis=2, keepdims=True), start=0)
    big = grid_agent("g", 3, 2, 5, slip=0.3)
    team = Team((small, big), (), (np.zeros((0, 3)), np.zeros((0, 6))))
    states = np.column_stack([rng.integers(0, 3, 5000), rng.integers(0, 6, 5000)])
    actions = np.column_stack([rng.integers(0, 2, 5000), rng.integers(0, 4, 5000)])
    u = np.random.default_rng(9).random(states.shape)
    ours = np.empty_like(states)
    for i, agent in enumerate(team.agents):
        successors, _, cumulative = agent.padded()
        s, a = states[:, i], actions[:, i]
        pick = (cumulative[s, a] <= u[:, i, None]).sum(axis=-1)
        ours[:, i] = np.take_along_axis(successors[s, a], pick[:, None], axis=-1)[:, 0]
    assert_array_equal(ours, team.sample(states, actions, np.random.default_rng(9)))
    assert_array_equal(ours, team.move(states, actions, u))


def test_robustness_per_length_matches_one_by_one():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(50, 9))
    lengths = rng.integers(1, 10, 50)
    spec = parse("!a U X a")
    batched = spec_robustness(spec, {"a": a}, lengths)
    single = [robustness(spec, {"a": a[i, :lengths[i]]}) for i in range(50)]
    assert_allclose(batched, single, rtol=0, atol=0)


def test_checks_agree_with_the_semantics_on_random_models():
    model = grid_model(3, 3, [0, 8], {"a": (2,), "b": (6,)}, {"a": (0, 1), "b": (0, 1)}, slip=0.5, horizon=6,
                       fsa=automata.translate("!b U a"), spec=parse("!b U a"))

    class Wander:
        def act(self, cells, q):
            return (cells + q[:, None]) % 4

    verdict = verify_policy(model, Wander(), np.random.default_rng(3), Settings(episodes=3000, keep=3000))
    assert verdict.disagreements == 0
    for record in verdict.failures[:200]:  # each rejected trace is false by the Boolean semantics too
        signals = {n: record.proposition_robustness[:, i] for i, n in enumerate(record.proposition_names)}
        assert not record.accepted and not satisfies(model.spec, signals)


def test_disagreement_is_detected_and_decides():
    class Liar(Team):
        """Claims ``a`` holds everywhere while its robustness says it holds only on the site."""

        def agent_bits(self):
            return tuple(np.ones(a.n_states, dtype=np.int64) for a in self.agents)

    base = corridor(horizon=1)
    liar = TeamModel(Liar(base.team.agents, base.team.propositions, base.team.robustness), 1, base.fsa, base.spec)
    verdict = verify_policy(liar, Right(), np.random.default_rng(0), Settings(episodes=50))
    assert verdict.disagreements == 50 and verdict.satisfied == 50
    assert verdict.failures[0].kind == "disagreement" and verdict.failures[0].robustness < 0
    report = make_report("F a", "liar", (verdict,), Settings(), {})
    assert not report.holds and "disagree" in report.reason
    assert "DISAGREEMENTS" in format_markdown(report)


def test_traces_single_and_batch():
    spec = parse("F(x >= 2) & G(y <= 1)")
    fsa = automata.translate(spec)
    one = verify_traces({"x": [0.0, 3.0], "y": [0.0, 0.5]}, spec, fsa)
    assert (one.episodes, one.satisfied, one.min_robustness) == (1, 1, 0.5)
    batch = verify_traces({"x": [[0.0, 3.0], [0.0, 1.0]], "y": [[0.0, 0.5], [0.0, 0.5]]}, spec, fsa)
    assert (batch.episodes, batch.satisfied) == (2, 1)
    assert batch.failures[0].index == 1 and batch.failures[0].positions is None


def test_trace_on_the_boundary_is_no_disagreement():
    # x == 2 gives robustness 0: x >= 2 holds there (as tlkit.satisfies says), the automaton
    # accepts, and rho = 0 claims nothing either way -- not a disagreement
    spec = parse("F(x >= 2)")
    verdict = verify_traces({"x": [0.0, 2.0]}, spec, automata.translate(spec))
    assert verdict.satisfied == 1 and verdict.disagreements == 0 and verdict.min_robustness == 0.0
    strict = parse("F(x > 2)")
    verdict = verify_traces({"x": [0.0, 2.0]}, strict, automata.translate(strict))
    assert verdict.satisfied == 0 and verdict.disagreements == 0 and verdict.min_robustness == 0.0


def test_trace_errors():
    spec = parse("F(x >= 2)")
    with pytest.raises(TraceError, match="lacks signal 'x'"):
        verify_traces({"z": [1.0]}, spec, automata.translate(spec))
    with pytest.raises(TraceError, match="non-finite"):
        verify_traces({"x": [1.0, np.nan]}, spec, automata.translate(spec))


def test_model_and_policy_shape_errors():
    class Wrong:
        def act(self, cells, q):
            return np.zeros((cells.shape[0], 3), dtype=np.int64)

    with pytest.raises(PolicyError, match="shape"):
        simulate(corridor(), Wrong(), 4, np.random.default_rng(0))
    with pytest.raises(PolicyError, match="action 3 for agent 1, outside \\[0, 2\\)"):
        two = Team((grid_agent("A", 2, 1, 0), AgentMDP.deterministic("B", np.array([[0, 1], [0, 1]]), start=0)),
                   ("a",), (np.array([[-0.5, 0.5]]), np.array([[-np.inf, -np.inf]])))
        simulate(TeamModel(two, 2, automata.translate("F a"), parse("F a")), Right(), 4, np.random.default_rng(0))


def test_sprt_extends_the_rollouts_until_decided():
    model = corridor(slip=0.3, horizon=3)
    settings = Settings(episodes=10, min_probability=0.5, max_episodes=5000, batch=64)
    verdict = verify_policy(model, Right(), np.random.default_rng(0), settings)
    assert verdict.sprt.decision == "holds" and verdict.episodes >= verdict.sprt.samples > 10
    assert verdict.episodes < 5000  # it stopped once decided
    capped = verify_policy(model, Right(), np.random.default_rng(0), Settings(episodes=10, min_probability=0.5))
    assert capped.episodes == 100 and capped.sprt.decision == "undecided"  # default cap: 10 x episodes


def test_seeds_and_aggregate_in_the_table():
    model = corridor(slip=0.3, horizon=3)
    verdicts = tuple(verify_policy(model, Right(), np.random.default_rng(s), Settings(episodes=400), label=f"seed {s}")
                     for s in range(2))
    report = make_report("F a", "run", verdicts, Settings(), {})
    table = format_table(report)
    assert "seed 0" in table and "seed 1" in table and "aggregate" in table
    assert report.aggregate.episodes == 800
    assert report.aggregate.satisfied == sum(v.satisfied for v in verdicts)


def test_figure_of_a_trace_is_drawn_headless():
    from verify.figure import draw_trace

    model = corridor(slip=0.0)
    verdict = verify_policy(model, Right(), np.random.default_rng(0), Settings(episodes=5))
    from learners.model.drawing import CELL
    from tests.test_svg import NS, parsed, points, texts

    root = parsed(draw_trace(verdict.worst, model.layout.width, model.layout.height, sites=model.layout.sites))
    shown = texts(root)
    assert {"column", "row", "a"} <= set(shown)
    assert "accepted" in shown[0]  # the title
    path = points(next(root.iter(f"{NS}polyline")))
    assert np.diff(path[:, 0]) == pytest.approx([CELL, CELL], abs=0.11)  # columns 0, 1, 2


@settings(max_examples=150, deadline=None)
@given(formulas(with_predicates=True, max_leaves=5), traces(batch=4, max_length=5))
def test_verify_traces_accepts_exactly_what_satisfies_says_ties_included(formula, trace):
    # Values come from a small set with zeros, so predicates such as x <= 0 or 2 x >= 1 sit on their
    # bound: there the automaton must read them as tlkit.satisfies does (x <= 0 holds at x = 0).
    fsa = automata.translate(formula)
    verdict = verify_traces(trace, formula, fsa, Settings(keep=1000))
    truth = np.asarray(satisfies(formula, trace))
    assert verdict.satisfied == int(truth.sum()) and verdict.disagreements == 0
    assert {r.index for r in verdict.failures if r.kind == "rejected"} == set(np.flatnonzero(~truth).tolist())


def test_a_trace_on_a_non_strict_bound_satisfies_it():
    fsa_le, fsa_lt = automata.translate("F(x <= 3)"), automata.translate("F(x < 3)")
    trace = {"x": np.array([5.0, 3.0])}
    assert verify_traces(trace, parse("F(x <= 3)"), fsa_le).satisfied == 1
    assert verify_traces(trace, parse("F(x < 3)"), fsa_lt).satisfied == 0


@pytest.mark.parametrize(("spec", "satisfied"), [("true", 3), ("false", 0)])
def test_a_spec_without_propositions_is_checked_on_any_trace(spec, satisfied):
    verdict = verify_traces({"x": np.zeros((3, 4))}, parse(spec), automata.translate(spec))
    assert verdict.episodes == 3 and verdict.satisfied == satisfied and verdict.disagreements == 0
