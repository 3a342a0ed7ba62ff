"""verify_env: a user's policy in a Gymnasium or PettingZoo environment, judged as tlkit's own policies are."""

import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from numpy.testing import assert_allclose

from tlkit import parse, robustness
from verify import storm
from verify.chain import induced_chain
from verify.env.blackbox import verify_env
from verify.env.environment import env_source, labelling_of, stepper
from verify.env.exact import exact_setup
from verify.env.policies import as_policy, bind

LAKE = {"goal": [15], "hole": [5, 7, 11, 12]}
LAKE8_HOLES = [19, 29, 35, 41, 42, 46, 49, 52, 54, 59]
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _oracle(P, goal, holes, horizon, start, actions=None):
    """P(reach goal within `horizon` moves, avoiding holes) from gymnasium's P directly (optimal if actions is None)."""
    n = len(P)
    v = np.array([1.0 if s == goal else 0.0 for s in range(n)])
    for _ in range(horizon):
        new = np.zeros(n)
        for s in range(n):
            if s == goal:
                new[s] = 1.0
                continue
            if s in holes:
                continue
            values = [sum(p * v[t] for p, t, _r, _d in P[s][a]) for a in range(len(P[s]))]
            new[s] = max(values) if actions is None else values[actions[s]]
        v = new
    return v[start]


def _greedy(P, goal, holes, horizon):
    """Greedy in discounted value iteration (a good, not necessarily optimal, table; the discount breaks ties)."""
    n = len(P)
    v = np.array([1.0 if s == goal else 0.0 for s in range(n)])
    table = np.zeros(n, dtype=np.int64)
    for _ in range(horizon):
        q = np.array([[sum(0.95 * p * v[t] for p, t, _r, _d in P[s][a]) for a in range(4)] for s in range(n)])
        table = q.argmax(axis=1)
        v = np.where(np.isin(np.arange(n), holes), 0.0, q.max(axis=1))
        v[goal] = 1.0
    return table


@pytest.mark.parametrize("slippery", [True, False])
def test_frozen_lake_exact_matches_gymnasium_and_lies_in_the_interval(slippery):
    env = gymnasium.make("FrozenLake-v1", is_slippery=slippery)
    P = env.unwrapped.P
    table = _greedy(P, 15, LAKE["hole"], 30)
    report = verify_env("gymnasium:FrozenLake-v1", table, "F goal & G !hole", LAKE, episodes=800, seed=3,
                        horizon=30, exact=True, env_args={"is_slippery": slippery})
    v = report.aggregate
    assert v.episodes == 800 and v.disagreements == 0
    assert_allclose(v.exact_probability, _oracle(P, 15, LAKE["hole"], 30, 0, table), atol=1e-12)
    assert_allclose(v.optimal_probability, _oracle(P, 15, LAKE["hole"], 30, 0), atol=1e-12)
    assert v.ci.low <= v.exact_probability <= v.ci.high
    assert v.exact_probability <= v.optimal_probability + 1e-12
    if not slippery:
        assert v.exact_probability == 1.0 and v.satisfied == 800


def test_frozen_lake_8x8_chain_agrees_with_storm():
    env_args = {"map_name": "8x8", "is_slippery": True}
    source = env_source("gymnasium:FrozenLake-v1", env_args)
    P = source.instance.unwrapped.P
    table = _greedy(P, 63, LAKE8_HOLES, 60)
    labels = {"goal": [63], "hole": LAKE8_HOLES}
    report = verify_env("gymnasium:FrozenLake-v1", table, "F goal & G !hole", labels, episodes=1000, seed=1,
                        horizon=60, exact=True, env_args=env_args)
    v = report.aggregate
    assert v.ci.low <= v.exact_probability <= v.ci.high
    # the same chain, exported, checked by Storm
    import automata

    fsa = automata.translate("F goal & G !hole")
    step = stepper(source, 0)
    policy = bind(as_policy(table), step.observation_spaces, step.action_spaces, fsa.n_states)
    setup = exact_setup(source, policy, labelling_of(labels, fsa, step), fsa, parse("F goal & G !hole"), 60)
    chain = induced_chain(setup.models[0], setup.policy)
    dtmc = storm.build_dtmc(chain.matrix, chain.accepting, chain.initial)
    assert abs(storm.check_bounded(dtmc, 60) - v.exact_probability) < 1e-9
    assert_allclose(v.exact_probability, _oracle(P, 63, LAKE8_HOLES, 60, 0, table), atol=1e-12)


def test_a_random_start_is_weighted_by_the_initial_distribution():
    env = gymnasium.make("FrozenLake-v1", is_slippery=True)
    start = np.zeros(16)
    start[[0, 2, 8]] = [0.5, 0.3, 0.2]
    env.unwrapped.initial_state_distrib = start  # the environment samples its start from this
    P = env.unwrapped.P
    table = _greedy(P, 15, LAKE["hole"], 20)
    report = verify_env(env, table, "F goal & G !hole", LAKE, episodes=600, seed=2, horizon=20, exact=True)
    v = report.aggregate
    assert "3 start states" in v.exact_note
    each = [_oracle(P, 15, LAKE["hole"], 20, s, table) for s in (0, 2, 8)]
    best = [_oracle(P, 15, LAKE["hole"], 20, s) for s in (0, 2, 8)]
    assert_allclose(v.exact_probability, np.dot([0.5, 0.3, 0.2], each), atol=1e-12)
    assert_allclose(v.optimal_probability, np.dot([0.5, 0.3, 0.2], best), atol=1e-12)
    assert v.ci.low <= v.exact_probability <= v.ci.high
    starts = v.worst.positions[0, 0] if v.worst is not None else 0
    assert starts in (0, 2, 8)


def test_cliff_walking_with_a_labelling_function():
    def labelling(observation, info):
        row, col = divmod(int(observation), 12)
        return {"goal": 1.0 if observation == 47 else -1.0, "col": float(col), "row": float(row)}

    right_then_down = np.where(np.arange(48) % 12 == 11, 2, 1)  # 1 right, 2 down (CliffWalking numbers them so)
    right_then_down[36] = 0  # up from the start, then along row 2
    report = verify_env("gymnasium:CliffWalking-v1", right_then_down, "F goal & G(row < 2.5 | col > 10.5 | col < 0.5)",
                        labelling, episodes=50, horizon=20, exact=True, env_args={"is_slippery": False})
    v = report.aggregate
    assert v.satisfied == 50 and v.exact_probability == 1.0 and v.optimal_probability == 1.0


def test_policies_may_read_the_automaton_state():
    seen = []

    path = {0: 1, 4: 1, 8: 2, 9: 2, 10: 1, 14: 2}  # down, down, right, right, down, right

    def policy(observation, q):
        seen.append(q)
        return path.get(observation, 0)

    report = verify_env("gymnasium:FrozenLake-v1", policy, "F goal & G !hole", LAKE, episodes=20, horizon=10,
                        env_args={"is_slippery": False})
    assert report.aggregate.satisfied == 20 and set(seen) == {0}  # q0: not yet accepted
    two_columns = np.zeros((16, 3), dtype=np.int64)  # column q0 follows the path; the others are never used
    for o, a in path.items():
        two_columns[o, 0] = a
    again = verify_env("gymnasium:FrozenLake-v1", two_columns, "F goal & G !hole", LAKE, episodes=20, horizon=10,
                       env_args={"is_slippery": False}, exact=True)
    assert again.aggregate.satisfied == 20 and again.aggregate.exact_probability == 1.0


def test_same_seed_same_traces_whatever_the_copies():
    kwargs = dict(episodes=120, seed=7, horizon=25, env_args={"is_slippery": True})
    table = np.array([1, 2, 1, 0, 1, 0, 1, 0, 2, 1, 1, 0, 0, 2, 2, 0])
    one = verify_env("gymnasium:FrozenLake-v1", table, "F goal & G !hole", LAKE, copies=1, **kwargs)
    many = verify_env("gymnasium:FrozenLake-v1", table, "F goal & G !hole", LAKE, copies=13, **kwargs)
    for name in ("accepted", "robustness", "lengths"):
        assert np.array_equal(getattr(one.aggregate.traces, name), getattr(many.aggregate.traces, name))
    other = verify_env("gymnasium:FrozenLake-v1", table, "F goal & G !hole", LAKE, copies=4,
                       **dict(kwargs, seed=8))
    assert not np.array_equal(one.aggregate.traces.lengths, other.aggregate.traces.lengths)


def test_terminal_states_hold_and_time_limits_are_raised_to_the_horizon():
    # FrozenLake's own limit is 100 moves; a horizon of 150 must not be cut at 100
    stay = np.zeros(16, dtype=np.int64)  # left from the start: never moves, never terminates
    report = verify_env("gymnasium:FrozenLake-v1", stay, "G !hole", LAKE, episodes=3, horizon=150,
                        env_args={"is_slippery": False})
    assert report.aggregate.traces.lengths.tolist() == [151] * 3 and report.settings["truncated_early"] == 0
    down = np.full(16, 1)  # down: 0 -> 4 -> 8 -> 12 (a hole: terminated, held)
    held = verify_env("gymnasium:FrozenLake-v1", down, "F goal", LAKE, episodes=2, horizon=10,
                      env_args={"is_slippery": False})
    assert held.aggregate.traces.lengths.tolist() == [11, 11] and held.settings["terminated_early"] == 2
    worst = held.aggregate.worst
    assert worst.positions[:, 0].tolist() == [0, 4, 8, 12] + [12] * 7


def _spread():
    sys.path.insert(0, str(EXAMPLES))
    try:
        import spread
    finally:
        sys.path.remove(str(EXAMPLES))
    return spread


def test_simple_spread_robustness_per_trace_is_tlkits():
    spread = _spread()
    spec = "F(d0 < 0.1) & F(d1 < 0.1) & G(dmin > 0.05)"
    env_args = {"N": 2, "max_cycles": 25}
    report = verify_env("pettingzoo:mpe2.simple_spread_v4", spread.policy, spec, spread.labelling, episodes=6,
                        seed=5, horizon=25, env_args=env_args, copies=3)
    v = report.aggregate
    assert v.episodes == 6 and v.disagreements == 0 and report.settings["agents"] == ["agent_0", "agent_1"]
    seeds = np.random.default_rng(5).integers(0, 2**31 - 1, size=6)
    from mpe2 import simple_spread_v4

    formula = parse(spec)
    for k, seed in enumerate(seeds):  # the same episodes, stepped here by hand
        env = simple_spread_v4.parallel_env(**env_args)
        observations, infos = env.reset(seed=int(seed))
        rows = [spread.labelling(observations, infos)]
        while env.agents and len(rows) <= 25:
            observations, _r, _te, _tr, infos = env.step({a: spread.policy(observations[a]) for a in env.agents})
            rows.append(spread.labelling(observations, infos))
        length = int(v.traces.lengths[k])
        trace = {name: np.array([r[name] for r in rows[:length]]) for name in ("d0", "d1", "dmin")}
        assert_allclose(v.traces.robustness[k], robustness(formula, trace), atol=1e-6)
        dmin = np.array([r["dmin"] for r in rows])
        if length < 26:  # cut where the automaton fell into its trap: the first dmin <= 0.05
            assert dmin[length - 1] <= 0.05 and (dmin[:length - 1] > 0.05).all()
        assert bool(v.traces.accepted[k]) == (v.traces.robustness[k] > 0)


def test_per_agent_policies_for_pettingzoo():
    spread = _spread()
    calls = {"agent_0": 0, "agent_1": 0}

    def counting(agent):
        def act(observation):
            calls[agent] += 1
            return spread.policy(observation)
        return act

    report = verify_env("pettingzoo:mpe2.simple_spread_v4", {a: counting(a) for a in calls}, "F(d0 < 0.2)",
                        spread.labelling, episodes=2, horizon=10, env_args={"N": 2, "max_cycles": 10})
    assert report.aggregate.episodes == 2 and calls["agent_0"] == calls["agent_1"] > 0
