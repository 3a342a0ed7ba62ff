"""The Q-learners: exactly the algorithm (replayed in plain Python), determinism, budget, policies, analysis."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

import learners
from learners.analysis.convergence import run_metrics
from learners.analysis.optimum import optimal_makespan
from learners.analysis.rollout import automaton_trajectory, greedy_rollout
from learners.model.scenario import load_scenario, parse_scenario
from learners.qlearning import kernels
from tlkit.errors import BudgetExceededError, PolicyError, ScenarioError, ShapeError

MASK = (1 << 64) - 1
LEARNERS = {"semi": learners.SemiDecentralizedQ, "centralized": learners.CentralizedQ}


class SplitMix:
    """The kernels' random stream, in plain Python."""

    def __init__(self, seed):
        self.state = int(kernels.seed_states([seed])[0])

    def uniform(self):
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
        return ((z ^ (z >> 31)) >> 11) * 2.0 ** -53

    def choose(self, row, eps):
        u, v = self.uniform(), self.uniform()
        if u < eps:
            return min(int(v * len(row)), len(row) - 1)
        best = np.flatnonzero(row == row.max())
        return int(best[min(int(v * len(best)), len(best) - 1)])

    def move(self, team, cells, actions):
        """The team's sampling rule: the first successor whose cumulative probability exceeds w."""
        out = []
        for agent, c, a in zip(team.agents, cells, actions, strict=True):
            w = self.uniform()
            succ, prob = agent.distribution(c, a)
            cumulative = 0.0
            for k, (t, p) in enumerate(zip(succ, prob, strict=True)):
                cumulative = 1.0 if k == len(succ) - 1 else cumulative + p
                if cumulative > w:
                    out.append(int(t))
                    break
        return np.array(out)


def reference(product, algo, seed, episodes):
    """Algorithm 1 (semi) or eq. 4.13 (centralized), one step at a time, with the product's numpy rewards."""
    team, hp = product.team, product.game.scenario.learning_for(algo)
    n, sizes, actions = team.n_agents, team.state_shape, team.action_shape
    shape = ((n, max(sizes), product.n_states, max(actions)) if algo == "semi"
             else (team.n_joint_states, product.n_states, team.n_joint_actions))
    Q, rng, returns = np.zeros(shape), SplitMix(seed), []
    for eps in hp.epsilons(episodes):
        cells, q, total = team.start.copy(), product.q_start, np.zeros(n if algo == "semi" else 1)
        for _ in range(hp.horizon):
            if algo == "semi":
                acts = [rng.choose(Q[i, cells[i], q, :actions[i]], eps) for i in range(n)]
            else:
                here = np.ravel_multi_index(tuple(cells), sizes)
                joint = rng.choose(Q[here, q], eps)
                acts = list(np.unravel_index(joint, actions))
            new = rng.move(team, cells, acts)
            r_agents, r_global = product.rewards(np.array([q]), cells[None], new[None])
            q2 = int(product.advance(np.array([q]), new[None])[0])
            done = product.terminal_states[q2]
            if algo == "semi":
                for i in range(n):
                    target = r_agents[0, i] + (0.0 if done else hp.gamma * Q[i, new[i], q2, :actions[i]].max())
                    Q[i, cells[i], q, acts[i]] += hp.alpha * (target - Q[i, cells[i], q, acts[i]])
                total += r_agents[0]
            else:
                there = np.ravel_multi_index(tuple(new), sizes)
                target = r_global[0] + (0.0 if done else hp.gamma * Q[there, q2].max())
                Q[here, q, joint] += hp.alpha * (target - Q[here, q, joint])
                total += r_global[0]
            cells, q = new, q2
            if done:
                break
        returns.append(total)
    return Q, np.array(returns)


@pytest.mark.parametrize(("algo", "mode"), [("semi", "dense"), ("semi", "sparse"), ("centralized", "dense")])
def test_kernels_are_exactly_the_algorithm(algo, mode):
    scenario = load_scenario("paper-slip").with_changes(horizon=25, reward=learners.RewardSettings(mode))
    product = learners.Product(learners.GridGame(scenario))
    learner = LEARNERS[algo](product)
    result = learner.train(seeds=[11], episodes=8)
    Q, returns = reference(product, algo, 11, 8)
    assert_allclose(result.tables[0], Q, rtol=0, atol=1e-12)
    assert_allclose(result.episode_rewards[0], returns, atol=1e-12)
    assert np.abs(Q).sum() > 0
    rollout = greedy_rollout(result.policy(0), product)
    assert result.greedy_makespan[0, -1] == (rollout.makespan if rollout.makespan is not None else -1)


def test_same_seed_same_tables_whatever_else_runs_beside_it():
    game = learners.GridGame(load_scenario("paper-slip"))
    for cls in (learners.SemiDecentralizedQ, learners.CentralizedQ):
        both = cls(game).train(seeds=[3, 8], episodes=40)
        alone = cls(game).train(seeds=[8], episodes=40)
        again = cls(game).train(seeds=[8], episodes=40)
        assert_array_equal(both.tables[1], alone.tables[0])
        assert_array_equal(alone.tables, again.tables)
        assert_array_equal(both.episode_steps[1], alone.episode_steps[0])
        assert not np.array_equal(both.tables[0], both.tables[1])


def test_the_number_of_threads_does_not_change_a_run():
    """Each thread works in its own scratch rows (kernels.workspace): one thread or two, the same tables."""
    import numba

    game = learners.GridGame(load_scenario("paper-slip"))
    for cls in (learners.SemiDecentralizedQ, learners.CentralizedQ):
        threads = cls(game).train(seeds=[0, 1, 2, 3, 4], episodes=60)
        numba.set_num_threads(1)
        try:
            one = cls(game).train(seeds=[0, 1, 2, 3, 4], episodes=60)
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        assert_array_equal(threads.tables, one.tables)
        assert_array_equal(threads.episode_rewards, one.episode_rewards)
        assert_array_equal(threads.greedy_makespan, one.greedy_makespan)


def test_each_threads_scratch_rows_end_a_cache_line_before_the_next_threads():
    """Two threads writing small rows of one array would share cache lines (a third of the throughput)."""
    learner = learners.SemiDecentralizedQ(learners.GridGame(load_scenario("paper")))
    model = learners.qlearning.training._RunState(learner, learner.initial_tables([0]), (0,), 5).model
    n, props, rows = model.agents.shape[1], model.agent_rho.shape[1], kernels._steps_kept(model)
    used = [n, n, n, n, n, props, model.depth + 1, (n + 1) * props, n + 1, 3 * n * rows, 2 * rows, n * rows, n]
    arrays = kernels.workspace(model, threads=2)
    assert len(arrays) == len(used)
    for array, elements in zip(arrays, used, strict=True):
        assert array.shape[0] == 2 and array.flags.c_contiguous
        assert array.strides[0] >= elements * array.itemsize + 64


def test_chunking_does_not_change_a_run():
    learner = learners.SemiDecentralizedQ(learners.GridGame(load_scenario("paper-slip")))
    state_a = learners.qlearning.training._RunState(learner, learner.initial_tables([4]), (4,), 30)
    state_b = learners.qlearning.training._RunState(learner, learner.initial_tables([4]), (4,), 30)
    hp = learner.hyperparameters
    args = (state_a.model, state_a.alphas, hp.gamma)
    kernels.semi_chunk(state_a.tables, state_a.rng, state_a.eps, 0, 30, *args, state_a.rewards, state_a.steps,
                       state_a.greedy, state_a.scratch)
    for lo, hi in ((0, 7), (7, 8), (8, 30)):
        kernels.semi_chunk(state_b.tables, state_b.rng, state_b.eps, lo, hi, *args, state_b.rewards, state_b.steps,
                           state_b.greedy, state_b.scratch)
    assert_array_equal(state_a.tables, state_b.tables)
    assert_array_equal(state_a.greedy, state_b.greedy)


def test_budget_refusal_gives_bytes_before_allocating():
    game = learners.GridGame(load_scenario("paper"))
    with pytest.raises(BudgetExceededError, match=r"need 1,280,000 bytes .* memory budget of 1,000,000 bytes"):
        learners.CentralizedQ(game, memory_budget=1_000_000).train(seeds=[0, 1], episodes=1)
    learners.CentralizedQ(game, memory_budget=1_000_000).train(seeds=[0], episodes=1)
    big = learners.CentralizedQ(learners.GridGame(load_scenario("four-agents")))
    assert big.table_entries == 32 * 256 ** 4
    with pytest.raises(BudgetExceededError, match="1,099,511,627,776 bytes"):
        big.train(seeds=[0])
    assert learners.CentralizedQ(learners.GridGame(load_scenario("eight-agents"))).table_entries == 64 * 400 ** 8


def test_interrupt_keeps_finished_episodes():
    learner = learners.SemiDecentralizedQ(learners.GridGame(load_scenario("paper")))

    def stop(done):
        raise KeyboardInterrupt

    result = learner.train(seeds=[0, 1], episodes=500, interruptible=True, on_chunk=stop)
    assert result.interrupted and 0 < result.episodes < 500 and result.episodes_planned == 500
    assert (result.episode_steps > 0).all() and result.episode_rewards.shape == (2, result.episodes, 2)
    with pytest.raises(KeyboardInterrupt):
        learner.train(seeds=[0], episodes=500, on_chunk=stop)


@st.composite
def small_scenarios(draw):
    width, height = draw(st.integers(2, 4)), draw(st.integers(2, 3))
    cells = draw(st.lists(st.integers(0, width * height - 1), min_size=3, max_size=3, unique=True))
    n = draw(st.integers(1, 2))
    rc = [[c // width, c % width] for c in cells]
    agents = [{"name": f"R{i}", "start": rc[0] if i == 0 else rc[2], "capabilities": ["a", "b"][: 2 - i] or ["b"],
               "weight": draw(st.floats(0.1, 1.0))} for i in range(n)]
    return parse_scenario({
        "name": "h", "grid": {"width": width, "height": height, "slip": draw(st.floats(0.0, 0.5))},
        "sites": {"a": rc[1], "b": rc[2]}, "agents": agents,
        "spec": {"formula": draw(st.sampled_from(["F a", "F a & F b", "!b U a", "F (a & X F b)"]))},
        "reward": {"mode": draw(st.sampled_from(["dense", "sparse"]))},
        "learning": {"horizon": draw(st.integers(1, 12)), "alpha": draw(st.floats(0.01, 1.0))}})


@settings(max_examples=25)
@given(small_scenarios(), st.sampled_from(["semi", "centralized"]), st.integers(1, 6))
def test_learner_updates_keep_shapes(scenario, algo, episodes):
    try:
        product = learners.Product(learners.GridGame(scenario))
    except ScenarioError:
        return  # the spec holds or fails at the start cells: refused, as tested elsewhere
    cls = LEARNERS[algo]
    result = cls(product).train(seeds=[0, 1], episodes=episodes)
    assert result.tables.shape == (2, *cls(product).table_shape) and result.tables.dtype == np.float64
    assert np.isfinite(result.tables).all()
    k = scenario.n_agents if algo == "semi" else 1
    assert result.episode_rewards.shape == (2, episodes, k)
    assert ((result.episode_steps >= 1) & (result.episode_steps <= scenario.horizon)).all()
    assert result.policy(1).act(product.initial(3)[0], product.initial(3)[1]).shape == (3, scenario.n_agents)


def _line(width, sites, agents, spec):
    return parse_scenario({"name": "line", "grid": {"width": width, "height": 1},
                           "sites": {k: [0, v] for k, v in sites.items()},
                           "agents": [{"name": f"R{i}", "start": [0, s], "capabilities": list(sites)}
                                      for i, s in enumerate(agents)], "spec": {"formula": spec}})


def test_optimal_makespan_by_hand():
    assert optimal_makespan(learners.Product(learners.GridGame(load_scenario("paper")))) == 9
    one = learners.Product(learners.GridGame(_line(4, {"a": 0, "b": 3}, [1], "F a & F b")))
    assert optimal_makespan(one) == 4  # left first: 1 + 3 (right first: 2 + 3)
    two = learners.Product(learners.GridGame(_line(4, {"a": 0, "b": 3}, [1, 2], "F a & F b")))
    assert optimal_makespan(two) == 1
    ordered = learners.Product(learners.GridGame(_line(4, {"a": 0, "b": 3}, [1], "!a U b")))
    assert optimal_makespan(ordered) == 2
    assert optimal_makespan(learners.Product(learners.GridGame(load_scenario("paper"))), max_states=100) is None


def test_trained_policy_reproduces_the_papers_trajectory():
    product = learners.Product(learners.GridGame(load_scenario("paper")))
    result = learners.SemiDecentralizedQ(product).train(seeds=[0])
    rollout = greedy_rollout(result.policy(0), product)
    assert rollout.makespan == 9
    assert automaton_trajectory(product, rollout) == "q0 -c/A1-> q3 -b/A2-> q6 -a/A1-> qf"
    metrics = run_metrics(result, 9)
    assert metrics["greedy_makespan"] == [9]
    assert metrics["episodes_to_satisfy"][0] <= metrics["episodes_to_optimal"][0] <= result.episodes
    assert (result.greedy_makespan[0, metrics["episodes_to_optimal"][0] - 1:] == 9).all()
    assert metrics["steps_to_optimal"][0] == result.episode_steps[0, : metrics["episodes_to_optimal"][0]].sum()


def test_policy_files_round_trip_and_refuse_bad_input(tmp_path):
    product = learners.Product(learners.GridGame(load_scenario("paper")))
    result = learners.CentralizedQ(product).train(seeds=[2, 5], episodes=50)
    learners.save_policy(result, tmp_path / "policy.npz")
    policy = learners.load_policy(tmp_path, seed_index=1)
    assert (policy.algo, policy.seed, policy.seeds, policy.n_seeds) == ("centralized", 5, (2, 5), 2)
    assert policy.fsa_hash == product.fsa.content_hash and policy.scenario.to_dict() == product.game.scenario.to_dict()
    cells = np.array([[20, 4], [0, 17], [3, 3]])
    q = np.array([0, 3, 6])
    assert_array_equal(policy.act(cells, q), result.policy(1).act(cells, q))
    with np.load(tmp_path / "policy.npz", allow_pickle=False) as data:
        assert_array_equal(data["tables"], result.tables)
    with pytest.raises(PolicyError, match="seed_index 2 is outside"):
        learners.load_policy(tmp_path, seed_index=2)
    with pytest.raises(PolicyError, match="no policy file"):
        learners.load_policy(tmp_path / "nothing.npz")
    meta = json.loads((tmp_path / "policy.json").read_text())
    (tmp_path / "policy.json").write_text(json.dumps({**meta, "format": "other"}))
    with pytest.raises(PolicyError, match="not a tlkit policy metadata file"):
        learners.load_policy(tmp_path)
    for bad, said in (('{"format": 1, "format": 2}', 'the key "format" is given twice'),
                      ("[" * 100_000 + "]" * 100_000, "nested 100,000 levels deep"),
                      ('{"version": NaN}', "NaN")):
        (tmp_path / "policy.json").write_text(bad)
        with pytest.raises(PolicyError, match="not readable JSON") as refused:
            learners.load_policy(tmp_path)
        assert said in str(refused.value) and "\n" not in str(refused.value)
    (tmp_path / "policy.json").write_text(json.dumps(meta))
    (tmp_path / "scenario.json").write_text('{"name": "a", "name": "b"}')
    with pytest.raises(PolicyError, match='scenario.json: not readable JSON .*the key "name" is given twice'):
        learners.load_policy(tmp_path)
    (tmp_path / "scenario.json").unlink()
    import automata

    automata.save(automata.translate("F a"), tmp_path / "fsa.json")
    with pytest.raises(PolicyError, match="trained for automaton"):
        learners.load_policy(tmp_path)
    with pytest.raises(ShapeError):
        policy.act(cells[:, :1], q)


#: The paper scenario's learning settings when the reference was written.
PAPER_BEFORE = {"gamma": 0.95, "epsilon_schedule": "linear", "epsilon_start": 1.0, "epsilon_end": 0.05,
                "epsilon_decay_episodes": 4800, "epsilon_rate": None, "q_init": 0.0, "crm": False}
PAPER_ALPHA_BEFORE = {"centralized": 0.5, "semi": 0.1}
REFERENCE = np.load(__import__("pathlib").Path(__file__).parent / "data" / "learners-before-team.npz")


@pytest.mark.parametrize(("algo", "mode"), [(a, m) for a in LEARNERS for m in ("sparse", "dense")])
def test_paper_tables_unchanged_by_the_team_model(algo, mode):
    """Same seeds, same tables, bit for bit, as the learners before they read the team model (slip 0).

    ``tests/data/learners-before-team.npz`` was written by the grid-only code (dense transition,
    slip drawn as ``floor(4 w / slip)``) before the move; with slip 0 the team's sampling rule
    draws as many uniforms and picks the only successor, so nothing may change. With slip the
    rule maps the same draws to other (equally distributed) moves: paper-slip tables differ.
    """
    key = f"{algo}_{mode}"  # the reference's sparse reward was the advance indicator
    now = {"sparse": "indicator"}.get(mode, mode)
    scenario = load_scenario("paper").with_changes(reward=learners.RewardSettings(now), alpha=PAPER_ALPHA_BEFORE[algo],
                                                   **PAPER_BEFORE)
    result = LEARNERS[algo](learners.GridGame(scenario)).train(
        seeds=REFERENCE[f"{key}_seeds"].tolist(), episodes=REFERENCE[f"{key}_steps"].shape[1])
    assert_array_equal(result.tables, REFERENCE[f"{key}_tables"])
    assert_array_equal(result.episode_rewards, REFERENCE[f"{key}_rewards"])
    assert_array_equal(result.episode_steps, REFERENCE[f"{key}_steps"])
    assert_array_equal(result.greedy_makespan, REFERENCE[f"{key}_greedy"])


def test_three_agent_tables_unchanged_by_the_team_model():
    three = load_scenario("three-agents")
    # The reference ran the advance indicator, and epsilon decayed over 80% of the 100 episodes trained.
    three = three.with_changes(reward=learners.RewardSettings("indicator"), epsilon_decay_episodes=80)
    result = learners.SemiDecentralizedQ(learners.GridGame(three)).train(seeds=[5], episodes=100)
    assert_array_equal(result.tables, REFERENCE["three_semi_tables"])
    assert_array_equal(result.episode_steps, REFERENCE["three_semi_steps"])
    assert_array_equal(result.greedy_makespan, REFERENCE["three_semi_greedy"])
