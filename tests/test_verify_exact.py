"""Exact analysis: the induced chain, bounded reachability, the optimum; Storm agrees to 1e-9."""

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from numpy.testing import assert_allclose

import automata
from tests.grid_policies import LEFT, RIGHT, Constant, Toward, dense, grid_model
from tlkit import parse
from tlkit.errors import AutomatonTooLargeError, PolicyError
from verify import storm
from verify.chain import induced_chain
from verify.optimal import optimal_probability
from verify.reach import bounded_reachability
from verify.verifier import Settings, verify_policy


def corridor(horizon=4, slip=0.2):
    return grid_model(3, 1, [0], {"a": (2,)}, {"a": (0,)}, slip=slip, horizon=horizon, fsa=automata.translate("F a"),
                      spec=parse("F a"))


def two_agents(slip=0.1, horizon=10, spec="F a & F b"):
    return grid_model(4, 4, [0, 3], {"a": (15,), "b": (12,)}, {"a": (0,), "b": (1,)}, slip=slip, obstacles=(5,),
                      horizon=horizon, fsa=automata.translate(spec), spec=parse(spec))


def test_corridor_exact_probability_by_hand():
    # Moving right succeeds w.p. 0.8 + 0.2/4 = 0.85; from the middle, left w.p. 0.05, stay 0.1.
    # f_k(c) = P(reach cell 2 within k moves): f_4(0) = 0.96815 (worked out in the docstring of verify).
    verdict = verify_policy(corridor(), Constant(RIGHT), np.random.default_rng(0), Settings(episodes=1000, exact=True))
    assert_allclose(verdict.exact_probability, 0.96815, atol=1e-14)
    # moving right is optimal here, so the optimum is the same number
    assert_allclose(verdict.optimal_probability, 0.96815, atol=1e-14)


def test_two_state_chain_by_hand():
    chain = sp.csr_matrix(np.array([[0.5, 0.5], [0.0, 1.0]]))
    for engine in ("numba", "scipy"):
        for h, expected in ((0, 0.0), (1, 0.5), (3, 0.875), (10, 1 - 0.5**10)):
            assert bounded_reachability(chain, np.array([False, True]), h, engine=engine).probability == expected


def test_policy_that_never_reaches_has_probability_zero():
    verdict = verify_policy(corridor(slip=0.0), Constant(LEFT), np.random.default_rng(0), Settings(episodes=200, exact=True))
    assert verdict.satisfied == 0 and verdict.exact_probability == 0.0
    assert verdict.optimal_probability == 1.0
    # with slip, going left still reaches by slipping right: 0.05 per move from cell 0 (then 0.85 / 0.05 ...)
    slipping = verify_policy(corridor(), Constant(LEFT), np.random.default_rng(0), Settings(episodes=200, exact=True))
    # f_k(0) = 0.05 f_{k-1}(1) + 0.95 f_{k-1}(0);  f_k(1) = 0.05 + 0.05 f_{k-1}(0)... (left 0.85, stay 0.1, right 0.05)
    f0, f1 = 0.0, 0.0
    for _ in range(4):
        f0, f1 = 0.05 * f1 + 0.95 * f0, 0.05 + 0.85 * f0 + 0.10 * f1
    assert slipping.exact_probability == pytest.approx(f0, abs=1e-15)


def _dense_reach(p, target, h, initial):
    x = target.astype(float)
    for _ in range(h):
        x = np.where(target, 1.0, p @ x)
    return x[initial]


@pytest.mark.parametrize("engine", ["numba", "scipy"])
def test_bounded_reachability_matches_dense_iteration(engine):
    rng = np.random.default_rng(3)
    for _ in range(30):
        size = int(rng.integers(2, 60))
        p = rng.random((size, size)) * (rng.random((size, size)) < 0.1)
        p[np.arange(size), rng.integers(0, size, size)] += 0.05
        p /= p.sum(axis=1, keepdims=True)
        target, h, start = rng.random(size) < 0.15, int(rng.integers(0, 40)), int(rng.integers(0, size))
        got = bounded_reachability(sp.csr_matrix(p), target, h, initial=start, engine=engine)
        assert abs(got.probability - _dense_reach(p, target, h, start)) < 1e-13


def test_the_threaded_iteration_gives_the_one_threaded_numbers_bit_for_bit(monkeypatch):
    import verify.reach

    rng = np.random.default_rng(5)
    size = 400
    p = rng.random((size, size)) * (rng.random((size, size)) < 0.05)
    p[np.arange(size), rng.integers(0, size, size)] += 0.05
    p /= p.sum(axis=1, keepdims=True)
    target = rng.random(size) < 0.05
    matrix = sp.csr_matrix(p)
    assert matrix.nnz < verify.reach.PARALLEL_MIN_ENTRIES  # so the default runs on one thread
    one = bounded_reachability(matrix, target, 60, engine="numba")
    monkeypatch.setattr(verify.reach, "PARALLEL_MIN_ENTRIES", 0)
    threaded = bounded_reachability(matrix, target, 60, engine="numba")
    assert threaded.probability == one.probability and threaded.iterations == one.iterations
    assert abs(one.probability - _dense_reach(p, target, 60, 0)) < 1e-13


def test_early_exit_is_exact():
    # a DAG: after 3 steps nothing changes, so 1000 steps stop early with the same value
    p = sp.csr_matrix(np.array([[0, 0.5, 0.5, 0], [0, 0, 0.3, 0.7], [0, 0, 0, 1.0], [0, 0, 0, 1.0]]))
    target = np.array([False, False, True, False])
    result = bounded_reachability(p, target, 1000)
    assert result.iterations < 10
    assert result.probability == pytest.approx(0.5 + 0.5 * 0.3, abs=1e-15)


def test_induced_chain_structure():
    model = two_agents()
    chain = induced_chain(model, Toward(4, [15, 12]))
    assert chain.initial == 0 and chain.cells[0].tolist() == [0, 3]
    assert_allclose(np.asarray(chain.matrix.sum(axis=1)).ravel(), 1.0, atol=1e-12)
    assert chain.accepting.sum() == 1 and chain.absorbing[chain.accepting].all()
    # every state's successors are joint moves of both agents with product probabilities
    rows = chain.matrix.tocsr()
    state = 0
    successors = rows.indices[rows.indptr[state]:rows.indptr[state + 1]]
    probs = rows.data[rows.indptr[state]:rows.indptr[state + 1]]
    t = dense(model.team.agents[0])
    for s, pr in zip(successors, probs, strict=True):
        c0, c1 = chain.cells[s]
        assert pr == pytest.approx(t[0, RIGHT, c0] * t[3, LEFT, c1], abs=1e-15)  # agent 0 goes right, agent 1 left


def test_induced_chain_size_limit():
    with pytest.raises(AutomatonTooLargeError, match="more than 10 states"):
        induced_chain(two_agents(), Toward(4, [15, 12]), max_states=10)


def test_induced_chain_rejects_bad_actions():
    class Bad:
        def act(self, cells, q):
            return np.full_like(cells, 7)

    with pytest.raises(PolicyError, match="outside"):
        induced_chain(two_agents(), Bad())


@pytest.mark.parametrize(("slip", "horizon", "spec"), [(0.1, 10, "F a & F b"), (0.3, 7, "F a & F b"),
                                                       (0.2, 12, "!b U a"), (0.0, 8, "F a & F b")])
def test_storm_agrees_to_1e9(slip, horizon, spec):
    model = two_agents(slip, horizon, spec)
    chain = induced_chain(model, Toward(4, [15, 12]))
    ours = bounded_reachability(chain.matrix, chain.accepting, horizon, initial=chain.initial).probability
    theirs = storm.check_bounded(storm.build_dtmc(chain.matrix, chain.accepting, chain.initial), horizon)
    assert abs(ours - theirs) <= 1e-9
    assert 0.0 < ours <= 1.0 or slip == 0.0


def test_storm_environment_precision_is_raised():
    env = storm.environment(1e-12)
    assert float(env.solver().native().precision) == pytest.approx(1e-12)
    assert float(env.solver().min_max().precision) == pytest.approx(1e-12)


def _product_mdp(model):
    """The full product MDP, row per (state, joint action), written out the slow, obvious way."""
    fsa, t = model.fsa, dense(model.team.agents[0])
    table = fsa.transition_table()
    n_cells, n_actions = t.shape[:2]
    joint = list(itertools.product(range(n_cells), repeat=2))
    index = {(c, q): i for i, (c, q) in enumerate(itertools.product(joint, range(fsa.n_states)))}
    rows, cols, vals, groups = [], [], [], []
    for (c, q), i in sorted(index.items(), key=lambda kv: kv[1]):
        groups.append(i * n_actions**2)
        for a in itertools.product(range(n_actions), repeat=2):
            row = groups[-1] + a[0] * n_actions + a[1]
            for c2 in itertools.product(range(n_cells), repeat=2):
                pr = t[c[0], a[0], c2[0]] * t[c[1], a[1], c2[1]]
                if pr > 0:
                    v = int(model.valuation(np.array([c2]))[0])
                    rows.append(row)
                    cols.append(index[(c2, int(table[q, v]))])
                    vals.append(pr)
    matrix = sp.csr_matrix((vals, (rows, cols)), shape=(len(index) * n_actions**2, len(index)))
    target = np.array([q in fsa.accepting for (_, q) in sorted(index, key=index.get)])
    start = tuple(int(s) for s in model.start)
    q0 = int(table[fsa.initial, int(model.valuation(np.array([start]))[0])])
    return matrix, np.array(groups), target, index[(start, q0)]


def test_optimal_probability_matches_storm_pmax():
    fsa = automata.translate("F a & F b")
    model = grid_model(3, 2, [0, 2], {"a": (5,), "b": (3,)}, {"a": (0, 1), "b": (1,)}, slip=0.25, horizon=5,
                       fsa=fsa, spec=parse("F a & F b"))
    matrix, groups, target, start = _product_mdp(model)
    mdp = storm.build_mdp(matrix, groups, target, start)
    expected = storm.check_bounded(mdp, model.horizon, maximize=True)
    assert abs(optimal_probability(model) - expected) <= 1e-9
    chain_value = verify_policy(model, Toward(3, [5, 3]), np.random.default_rng(1),
                                Settings(episodes=100, exact=True)).exact_probability
    assert chain_value <= optimal_probability(model) + 1e-12


def test_optimal_refuses_large_products():
    with pytest.raises(AutomatonTooLargeError, match="entries"):
        optimal_probability(two_agents(), max_entries=1000)


def test_statistical_interval_contains_exact_value():
    model = two_agents(slip=0.2, horizon=9)
    verdict = verify_policy(model, Toward(4, [15, 12]), np.random.default_rng(0),
                            Settings(episodes=20000, exact=True, confidence=0.99))
    assert 0.05 < verdict.exact_probability < 0.95  # a non-trivial case
    assert verdict.ci.low <= verdict.exact_probability <= verdict.ci.high
    assert verdict.optimal_probability >= verdict.exact_probability - 1e-12


def test_interval_coverage_over_many_seeds():
    # A 95% interval must contain the exact value in about 95% of independent runs; a biased
    # simulator (or an interval that is too narrow) fails this. P(<= 50 of 60 | 0.95) < 0.2%.
    model = two_agents(slip=0.2, horizon=9)
    policy = Toward(4, [15, 12])
    exact = verify_policy(model, policy, np.random.default_rng(0), Settings(episodes=10, exact=True)).exact_probability
    seeds = np.random.SeedSequence(99).spawn(60)
    covered = sum(exact in verify_policy(model, policy, np.random.default_rng(s), Settings(episodes=1000)).ci
                  for s in seeds)
    assert covered >= 51


def test_induced_chain_without_dense_tables_is_the_same_chain(monkeypatch):
    # the sorted-array index and per-layer valuations (for key spaces too large for tables)
    import verify.chain

    model = two_agents(slip=0.2, spec="(!b U a) & F b")
    dense = induced_chain(model, Toward(4, [15, 12]))
    monkeypatch.setattr(verify.chain, "_DENSE_KEYS", 0)
    monkeypatch.setattr(verify.chain, "_DENSE_JOINT", 0)
    sparse = induced_chain(model, Toward(4, [15, 12]))
    assert dense.n_states > 100 and dense.absorbing.sum() == 2  # both sinks reached
    assert (dense.matrix != sparse.matrix).nnz == 0 and dense.matrix.has_sorted_indices
    for name in ("cells", "automaton", "accepting", "absorbing"):
        assert np.array_equal(getattr(dense, name), getattr(sparse, name))


@pytest.mark.parametrize("engine", ["numba", "scipy"])
def test_bounded_reachability_with_many_distinct_probabilities(engine):
    # more than 256 distinct values: the kernel indexes its value table with 16 bits
    rng = np.random.default_rng(8)
    size = 300
    p = rng.random((size, size)) * (rng.random((size, size)) < 0.03)
    p[np.arange(size), (np.arange(size) + 1) % size] += 0.01
    p /= p.sum(axis=1, keepdims=True)
    target = np.zeros(size, dtype=bool)
    target[rng.choice(size, 5, replace=False)] = True
    target[0] = False
    assert np.unique(p[p > 0]).size > 256
    got = bounded_reachability(sp.csr_matrix(p), target, 25, engine=engine)
    assert abs(got.probability - _dense_reach(p, target, 25, 0)) < 1e-13


def _corner(n, horizon=6, slip=0.2):
    """Two agents near the top-left corner of an n x n grid, sites within reach: the horizon keeps them there."""
    spec = "F a & F b"
    return grid_model(n, n, [0, 1], {"a": (2 * n + 2,), "b": (3,)}, {"a": (0,), "b": (1,)}, slip=slip,
                      horizon=horizon, fsa=automata.translate(spec), spec=parse(spec))


def test_optimum_follows_the_reachable_part():
    # on 60x60 the product MDP has 3600^2 x 4 joint states; within 6 moves of the corner only a few
    # hundred are reachable, and the far walls make no difference: the same numbers as on 8x8
    from verify.optimal import product_entries

    big, small = _corner(60), _corner(8)
    assert product_entries(big.team, big.fsa.n_states) > 100 * 30_000_000
    assert optimal_probability(big) == optimal_probability(small) > 0.5
    # refused at once when the joint cells within the horizon pass the limit, else once the exploration does
    with pytest.raises(AutomatonTooLargeError, match=r"about [\d,]+ entries per iteration, over the limit of "
                                                     r"1,000 \(states reachable within the horizon"):
        optimal_probability(big, max_entries=1000)
    import verify.optimal

    spec = "F a & F b"  # sites next to the starts: a joint cell is reached in several automaton states
    big = grid_model(60, 60, [0, 1], {"a": (60,), "b": (2,)}, {"a": (0,), "b": (1,)}, slip=0.2, horizon=6,
                     fsa=automata.translate(spec), spec=parse(spec))
    start = np.asarray(big.team.start)[None, :]
    branching = verify.optimal._Branching.of(big.team)
    actions, successors = verify.optimal._width(branching, big.team)
    cells = verify.optimal._reachable_cells(branching, start, big.horizon) * actions * successors
    with pytest.raises(AutomatonTooLargeError, match=rf"more than [\d,]+ entries per iteration, over the limit of "
                                                     rf"{cells:,} "):
        optimal_probability(big, max_entries=cells)


def test_optimum_of_a_deterministic_grid_is_the_shortest_tour():
    # no slip: agent 0 needs 4 moves to a, agent 1 two to b; the best joint policy makes it exactly from H = 4
    assert optimal_probability(_corner(30, horizon=4, slip=0.0)) == 1.0
    assert optimal_probability(_corner(30, horizon=3, slip=0.0)) == 0.0


def test_optimum_on_every_core_is_the_same_number(monkeypatch):
    import verify.optimal

    model = two_agents(slip=0.2, horizon=9)
    one = optimal_probability(model)
    monkeypatch.setattr(verify.optimal, "PARALLEL_ENTRIES", 0)
    assert optimal_probability(model) == one
    single = grid_model(6, 6, [0], {"a": (35,)}, {"a": (0,)}, slip=0.2, horizon=12, fsa=automata.translate("F a"),
                        spec=parse("F a"))
    shared = optimal_probability(single)  # one agent: the kernel's unnested sums
    monkeypatch.setattr(verify.optimal, "PARALLEL_ENTRIES", 1 << 24)
    assert optimal_probability(single) == shared > 0


def test_kernel_calls_that_may_take_long_go_to_the_work_thread_and_the_others_do_not(monkeypatch):
    # the first call of a kind of arguments (a compilation), every whole iteration, every call over
    # WORK_THREAD_ENTRIES entries: on the work thread, where Ctrl-C does not wait for them; the rest directly
    import verify.reach as reach
    from verify.chain import _HashIndex

    routed: list[str] = []

    def counted(function, *args, stop):
        routed.append(function.__self__.dispatcher.py_func.__name__)  # a kernel's call (tlkit.jit.Kernel)
        return function(*args)

    monkeypatch.setattr(reach, "call_interruptibly", counted)
    monkeypatch.setattr(reach, "_KERNELS", {})  # a fresh process's kernels
    index = _HashIndex()
    index.add_new(np.array([5, 7, 9]))
    assert routed == ["_probe_python", "_insert_python"]
    index.add_new(np.array([9, 11]))
    assert index.lookup(np.array([11, 5])).tolist() == [3, 0]
    assert routed == ["_probe_python", "_insert_python"]  # the same kinds again: called directly
    index.lookup(np.arange(reach.WORK_THREAD_ENTRIES))
    assert routed[-1] == "_probe_python"
    chain = sp.csr_matrix(np.array([[0.5, 0.5], [0.0, 1.0]]))
    for _ in range(2):
        assert bounded_reachability(chain, np.array([False, True]), 3, engine="numba").probability == 0.875
    assert routed.count("_iterate_python") == 2
