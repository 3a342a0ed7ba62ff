"""The exact optimal makespan of F-conjunctions by assignment search agrees with breadth-first search."""

from __future__ import annotations

from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from learners import GridGame, Product, load_scenario, parse_scenario
from learners.analysis.optimum import assignment_makespan, optimal_makespan


@st.composite
def scenarios(draw):
    width, height = draw(st.integers(2, 4)), draw(st.integers(1, 3))
    cells = [[r, c] for r in range(height) for c in range(width)]
    n_sites = draw(st.integers(1, 3))
    names = ["a", "b", "c"][:n_sites]
    sites = {name: draw(st.sampled_from(cells)) for name in names}
    agents = []
    for i in range(draw(st.integers(1, 2))):
        caps = draw(st.lists(st.sampled_from(names), min_size=1, max_size=n_sites, unique=True))
        agents.append({"name": f"R{i}", "start": draw(st.sampled_from(cells)), "capabilities": caps})
    assume(set(names) <= {c for a in agents for c in a["capabilities"]})
    return {"name": "random", "seeds": [0], "grid": {"width": width, "height": height}, "sites": sites,
            "agents": agents, "spec": {"formula": " & ".join(f"F {n}" for n in names)},
            "reward": {"mode": "sparse"}, "learning": {"horizon": 30}}


def _product(data):
    try:
        return Product(GridGame(parse_scenario(data)))
    except Exception as error:  # the start already accepting: nothing to compare
        assume("already at the start" not in str(error))
        raise


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(scenarios())
def test_assignment_search_matches_breadth_first_search(data):
    from learners.analysis.optimum import assignment_plan

    product = _product(data)
    assert assignment_makespan(product) == optimal_makespan(product)
    span, actions = assignment_plan(product)  # and its plan reaches that optimum
    assert span == optimal_makespan(product) and actions.shape == (span, product.team.n_agents)
    assert _plan_makespan(product, actions) == span


def test_three_agents_optimum_and_non_conjunctions():
    product = Product(GridGame(load_scenario("three-agents")))
    assert assignment_makespan(product) == optimal_makespan(product) == 7
    other = load_scenario("paper").with_changes(spec="F a & (F b | F c)")
    assert assignment_makespan(Product(GridGame(other))) is None


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(scenarios(), st.integers(0, 2**32 - 1))
def test_the_search_restricted_to_one_action_is_the_greedy_rollout(data, seed):
    # One rule for the makespan: a deterministic policy's search and its rollout agree, cap included.
    import numpy as np

    from learners.analysis.optimum import fewest_steps
    from learners.analysis.rollout import greedy_rollout

    product = _product(data)
    team = product.team
    table = np.random.default_rng(seed).integers(0, team.n_joint_actions, (product.n_states, team.n_joint_states))

    class Table:
        def act(self, cells, q):
            return team.joint_actions(table[q, team.joint_index(cells)])

    allowed = np.zeros(table.shape + (team.n_joint_actions,), dtype=bool)
    np.put_along_axis(allowed, table[:, :, None], True, axis=2)
    for cap in (3, product.game.scenario.horizon):
        assert fewest_steps(product, allowed, max_depth=cap) == greedy_rollout(Table(), product, cap).makespan
    assert fewest_steps(product) == optimal_makespan(product)


def _plan_makespan(product, actions):
    """Steps of ``actions`` (one joint action per step, nominal moves) to the first accepting state, or None."""
    cells, q = product.initial(1)
    for t in range(actions.shape[0]):
        cells = product.nominal_step(cells, actions[t:t + 1])
        q = product.advance(q, cells)
        if product.accepting[q[0]]:
            return t + 1
    return None


def test_every_shipped_team_has_its_optimum_and_the_method_named():
    from learners.analysis.optimum import assignment_plan, known_optimum
    from learners.model.game import make_game

    found = {name: known_optimum(Product(make_game(load_scenario(name))))
             for name in ("paper", "paper-slip", "three-agents", "four-agents", "eight-agents", "frozenlake-two")}
    assert found == {"paper": (9, "exact"), "paper-slip": (9, "exact"), "three-agents": (7, "exact"),
                     "four-agents": (10, "assignment"), "eight-agents": (5, "assignment"),
                     "frozenlake-two": (6, "exact")}
    for name in ("four-agents", "eight-agents"):  # a true optimum, not only a lower bound: a plan reaches it
        product = Product(GridGame(load_scenario(name)))
        span, actions = assignment_plan(product)
        assert _plan_makespan(product, actions) == span == found[name][0]
    other = load_scenario("paper").with_changes(spec="F a & (F b | F c)")
    assert assignment_plan(Product(GridGame(other))) is None


def test_train_prints_the_assignment_optimum_and_its_method(tmp_path, capsys):
    from tlkit.cli import main

    out = tmp_path / "run"
    assert main(["train", "eight-agents", "--seeds", "1", "--episodes", "2", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert ("  optimal makespan: 5 (exact assignment search over the agents' task sets; joint space too large to "
            "search)\n") in printed
    assert '"optimal_method": "assignment"' in (out / "summary.json").read_text()
