"""The update rules for independent learners (``[learning] update``): each replayed in plain Python against the
kernels, their settings refused with the field named, and an example of the miscoordination each one remedies."""

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import learners
from learners.analysis.convergence import run_metrics
from learners.model.scenario import load_scenario, parse_scenario
from learners.model.settings import Hyperparameters
from learners.qlearning import kernels
from tests.test_learners_learning import SplitMix
from tlkit.errors import ScenarioError


def reference_update(hp: Hyperparameters, old: float, target: float, temperature: np.ndarray, entry: int,
                     rng: SplitMix, alpha: float) -> float:
    """One entry's update under ``hp.update`` (learners/model/settings.py's module docstring) at the episode's
    learning rate ``alpha``, in plain Python."""
    p = hp.update_parameters()
    if hp.update == "plain":
        return old + alpha * (target - old)
    if hp.update == "optimistic":
        return max(old, target)
    delta = target - old
    if hp.update == "hysteretic":
        return old + (alpha if delta >= 0 else min(p["alpha_negative"], alpha)) * delta
    t = temperature[entry]
    temperature[entry] = t * p["leniency_decay"]
    if delta >= 0 or rng.uniform() >= 1.0 - math.exp(-p["leniency"] * t):
        return old + alpha * delta
    return old


def one_step(Q: np.ndarray, step: list[tuple], hp: Hyperparameters, temperature: np.ndarray, rng: SplitMix,
             alpha: float) -> None:
    """Each table's entry of one step ``(entry, reward, successor's row, terminal)`` toward its one-step target."""
    for entry, reward, successor, done in step:
        target = reward + (0.0 if done else hp.gamma * Q[successor].max())
        Q[entry] = reference_update(hp, Q[entry], target, temperature, int(np.ravel_multi_index(entry, Q.shape)), rng,
                                    alpha)


def lambda_returns(Q: np.ndarray, path: list[list[tuple]], hp: Hyperparameters, temperature: np.ndarray,
                   rng: SplitMix, alpha: float) -> None:
    """``hp.trace_decay`` > 0: an episode's steps, per step one ``(entry, reward, successor's row, terminal)`` per
    table (agent), updated at the episode's end toward their lambda-returns, last step first
    (learners/model/settings.py's module docstring)."""
    lam = hp.trace_decay
    later = [0.0] * (len(path[0]) if path else 0)
    for t in range(len(path) - 1, -1, -1):
        for k, (entry, reward, successor, done) in enumerate(path[t]):
            if done:
                later[k] = reward
            elif t == len(path) - 1:
                later[k] = reward + hp.gamma * Q[successor].max()
            else:
                later[k] = reward + hp.gamma * ((1 - lam) * Q[successor].max() + lam * later[k])
            Q[entry] = reference_update(hp, Q[entry], later[k], temperature,
                                        int(np.ravel_multi_index(entry, Q.shape)), rng, alpha)


def reference_semi(product, hp: Hyperparameters, seed: int, episodes: int,
                   epsilons: np.ndarray | None = None) -> np.ndarray:
    """Algorithm 1 with ``hp.update`` in place of its line 13, one step at a time (CRM off), or with the
    lambda-returns of ``hp.trace_decay`` at each episode's end; ``epsilons`` ``(episodes, n)`` is each agent's
    exploration rate per episode (default: the schedule's, for every agent)."""
    team = product.team
    n, actions = team.n_agents, team.action_shape
    shape = (n, max(team.state_shape), product.n_states, max(actions))
    Q = np.full(shape, -np.inf if hp.update == "optimistic" else hp.q_init)
    temperature = np.ones(Q.size)
    rng = SplitMix(seed)
    if epsilons is None:
        epsilons = np.repeat(hp.epsilons(episodes)[:, None], n, axis=1)
    for eps, alpha in zip(epsilons, hp.alphas(len(epsilons)), strict=True):
        cells, q = team.start.copy(), product.q_start
        path: list[list[tuple]] = []
        for _ in range(hp.horizon):
            acts = [rng.choose(Q[i, cells[i], q, :actions[i]], eps[i]) for i in range(n)]
            new = rng.move(team, cells, acts)
            r_agents, _ = product.rewards(np.array([q]), cells[None], new[None])
            q2 = int(product.advance(np.array([q]), new[None])[0])
            done = product.terminal_states[q2]
            path.append([((i, cells[i], q, acts[i]), r_agents[0, i], (i, new[i], q2, slice(actions[i])), done)
                         for i in range(n)])
            if hp.trace_decay == 0:
                one_step(Q, path[-1], hp, temperature, rng, alpha)
            cells, q = new, q2
            if done:
                break
        if hp.trace_decay > 0:
            lambda_returns(Q, path, hp, temperature, rng, alpha)
    return Q


def reference_centralized(product, hp: Hyperparameters, seed: int, episodes: int) -> np.ndarray:
    """Eq. 4.13 with ``hp.update`` (CRM off), or with the lambda-returns of ``hp.trace_decay``."""
    team = product.team
    shape = (team.n_joint_states, product.n_states, team.n_joint_actions)
    Q = np.full(shape, -np.inf if hp.update == "optimistic" else hp.q_init)
    temperature = np.ones(Q.size)
    rng = SplitMix(seed)
    for eps, alpha in zip(hp.epsilons(episodes), hp.alphas(episodes), strict=True):
        cells, q = team.start.copy(), product.q_start
        path: list[list[tuple]] = []
        for _ in range(hp.horizon):
            here = np.ravel_multi_index(tuple(cells), team.state_shape)
            joint = rng.choose(Q[here, q], eps)
            new = rng.move(team, cells, list(np.unravel_index(joint, team.action_shape)))
            _, r_global = product.rewards(np.array([q]), cells[None], new[None])
            q2 = int(product.advance(np.array([q]), new[None])[0])
            done = product.terminal_states[q2]
            there = np.ravel_multi_index(tuple(new), team.state_shape)
            path.append([((here, q, joint), r_global[0], (there, q2), done)])
            if hp.trace_decay == 0:
                one_step(Q, path[-1], hp, temperature, rng, alpha)
            cells, q = new, q2
            if done:
                break
        if hp.trace_decay > 0:
            lambda_returns(Q, path, hp, temperature, rng, alpha)
    return Q


RULES = [("hysteretic", {"alpha_negative": 0.02}), ("lenient", {"leniency": 2.0, "leniency_decay": 0.9}),
         ("optimistic", {}), ("plain", {})]


@pytest.mark.parametrize(("rule", "keys"), RULES, ids=[r for r, _ in RULES])
@pytest.mark.parametrize("algo", ["semi", "centralized"])
def test_each_update_rule_is_its_reference(rule, keys, algo):
    # paper-slip for the rules that take slips; the optimistic rule is for deterministic moves (paper)
    name = "paper" if rule == "optimistic" else "paper-slip"
    changes = {"q_init": 0.0, "q_init_noise": 0.0} if rule == "optimistic" else {}
    episodes = 30 if rule == "optimistic" else 12  # until some episodes reach acceptance (values above -inf)
    scenario = load_scenario(name).with_changes(horizon=40, alpha=0.3, crm=False, update=rule, **keys, **changes)
    product = learners.Product(learners.GridGame(scenario))
    learner = (learners.SemiDecentralizedQ if algo == "semi" else learners.CentralizedQ)(product)
    hp = learner.hyperparameters
    assert hp.update == rule
    result = learner.train(seeds=[5], episodes=episodes)
    expected = (reference_semi if algo == "semi" else reference_centralized)(product, hp, 5, episodes)
    assert_allclose(result.tables[0], expected, rtol=0, atol=1e-12)
    assert np.isfinite(expected).sum() > 0


@pytest.mark.parametrize(("rule", "keys"), [RULES[1], RULES[3]], ids=["lenient", "plain"])
@pytest.mark.parametrize("trace_decay", [0.6, 1.0])
@pytest.mark.parametrize("algo", ["semi", "centralized"])
def test_lambda_returns_are_their_reference(rule, keys, trace_decay, algo):
    # slipping moves, and the lenient rule's draws, so the order of the updates at the episode's end matters
    scenario = load_scenario("paper-slip").with_changes(horizon=40, alpha=0.3, crm=False, update=rule, **keys,
                                                        trace_decay=trace_decay)
    product = learners.Product(learners.GridGame(scenario))
    learner = (learners.SemiDecentralizedQ if algo == "semi" else learners.CentralizedQ)(product)
    assert learner.hyperparameters.trace_decay == trace_decay
    result = learner.train(seeds=[3], episodes=12)
    expected = (reference_semi if algo == "semi" else reference_centralized)(product, learner.hyperparameters, 3, 12)
    assert_allclose(result.tables[0], expected, rtol=0, atol=1e-12)
    one_step = (reference_semi if algo == "semi" else reference_centralized)(
        product, replace(learner.hyperparameters, trace_decay=0.0), 3, 12)
    assert np.abs(expected - one_step).max() > 1e-3  # the returns are not the one-step targets


#: A learning rate falling from 0.5 to 0.05 over 8 episodes: below the hysteretic rule's alpha_negative (0.2) late on.
ALPHA_SCHEDULE = {"alpha": 0.5, "alpha_schedule": "linear", "alpha_end": 0.05, "alpha_decay_episodes": 8}


@pytest.mark.parametrize(("rule", "keys"), [("hysteretic", {"alpha_negative": 0.2}), RULES[3]],
                         ids=["hysteretic", "plain"])
@pytest.mark.parametrize("trace_decay", [0.0, 1.0])
@pytest.mark.parametrize("algo", ["semi", "centralized"])
def test_a_schedule_of_alpha_is_its_reference(rule, keys, trace_decay, algo):
    # each episode learns at its own rate; the hysteretic rule's negative rate never above the episode's alpha
    scenario = load_scenario("paper-slip").with_changes(horizon=40, crm=False, update=rule, **keys,
                                                        trace_decay=trace_decay, **ALPHA_SCHEDULE)
    product = learners.Product(learners.GridGame(scenario))
    learner = (learners.SemiDecentralizedQ if algo == "semi" else learners.CentralizedQ)(product)
    hp = learner.hyperparameters
    assert hp.alphas(12)[0] == 0.5 and hp.alphas(12)[-1] == pytest.approx(0.05)
    result = learner.train(seeds=[2], episodes=12)
    reference = reference_semi if algo == "semi" else reference_centralized
    expected = reference(product, hp, 2, 12)
    assert_allclose(result.tables[0], expected, rtol=0, atol=1e-12)
    constant = reference(product, replace(hp, alpha_schedule="constant", alpha_end=None, alpha_decay_episodes=None),
                         2, 12)
    assert np.abs(expected - constant).max() > 1e-3  # the schedule is not alpha throughout


@pytest.mark.parametrize("algo", ["semi", "centralized"])
def test_a_restarting_exploration_is_its_reference(algo):
    # epsilon from 1 to 0 over 3 episodes, again every 4: the kernels explore again after each restart
    scenario = load_scenario("paper-slip").with_changes(
        horizon=40, alpha=0.3, crm=False, epsilon_schedule="linear", epsilon_start=1.0, epsilon_end=0.0,
        epsilon_decay_episodes=3, epsilon_rate=None, epsilon_restart_episodes=4)
    product = learners.Product(learners.GridGame(scenario))
    learner = (learners.SemiDecentralizedQ if algo == "semi" else learners.CentralizedQ)(product)
    hp = learner.hyperparameters
    assert hp.epsilons(12)[[3, 4, 8]].tolist() == [0.0, 1.0, 1.0]
    result = learner.train(seeds=[5], episodes=12)
    reference = reference_semi if algo == "semi" else reference_centralized
    expected = reference(product, hp, 5, 12)
    assert_allclose(result.tables[0], expected, rtol=0, atol=1e-12)
    once = reference(product, replace(hp, epsilon_restart_episodes=None), 5, 12)
    assert np.abs(expected - once).max() > 1e-3  # the restarts explored


@pytest.mark.parametrize("algo", ["semi", "centralized"])
def test_a_learning_rate_that_falls_to_zero_freezes_the_tables(algo):
    # alpha 0.5 in episode 0, then 0: whatever the later episodes explore, the tables stay as episode 0 left them
    scenario = load_scenario("paper").with_changes(alpha=0.5, alpha_schedule="linear", alpha_end=0.0,
                                                   alpha_decay_episodes=1, crm=False, trace_decay=0.0)
    make = learners.SemiDecentralizedQ if algo == "semi" else learners.CentralizedQ
    one = make(learners.GridGame(scenario)).train(seeds=[7], episodes=1)
    many = make(learners.GridGame(scenario)).train(seeds=[7], episodes=40)
    assert_array_equal(one.tables[0], many.tables[0])
    assert int(many.episode_steps.sum()) > int(one.episode_steps.sum())  # the later episodes did run
    assert np.abs(one.tables[0]).max() > 0  # and the first one learned


def test_lambda_target_by_hand():
    m = kernels.kernel_model(learners.Product(learners.GridGame(load_scenario("paper"))), 10, trace_decay=0.25)
    # (m, reward, gamma, best value of the successor, the next step's return, step, steps, terminal)
    assert kernels._lambda_target(m, 1.0, 0.5, 8.0, 4.0, 2, 6, True) == 1.0  # terminal: the reward alone
    assert kernels._lambda_target(m, 1.0, 0.5, 8.0, 4.0, 5, 6, False) == 5.0  # truncated last step: one-step target
    assert kernels._lambda_target(m, 1.0, 0.5, 8.0, 4.0, 2, 6, False) == 1.0 + 0.5 * (0.75 * 8.0 + 0.25 * 4.0)


def test_lenient_update_draws_only_for_negative_errors_and_cools_the_entry():
    scenario = load_scenario("paper").with_changes(update="lenient", leniency=3.0, leniency_decay=0.5)
    m = kernels.kernel_model(learners.Product(learners.GridGame(scenario)), 10, temperature=np.ones((1, 4)),
                             **scenario.learning.update_parameters())
    rng = kernels.seed_states([1])
    before = rng.copy()
    assert kernels._learn(0.0, 1.0, 0.5, m, 2, rng, 0) == 0.5  # a positive error: no draw, the full step
    assert rng[0] == before[0] and m.temperature[0, 2] == 0.5
    reference = SplitMix(1)
    u = reference.uniform()
    kept = kernels._learn(0.0, -1.0, 0.5, m, 2, rng, 0)  # a negative one: one draw against 1 - exp(-3 * 0.5)
    assert kept == (-0.5 if u >= 1 - math.exp(-1.5) else 0.0)
    assert rng[0] != before[0] and m.temperature[0, 2] == 0.25


def test_hysteretic_and_optimistic_updates_by_hand():
    m = kernels.kernel_model(learners.Product(learners.GridGame(load_scenario("paper"))), 10, update="hysteretic",
                             alpha_negative=0.01)
    rng = kernels.seed_states([1])
    assert kernels._learn(1.0, 2.0, 0.5, m, 0, rng, 0) == 1.5
    assert kernels._learn(1.0, 0.0, 0.5, m, 0, rng, 0) == 0.99
    assert kernels._learn(1.0, 0.0, 0.005, m, 0, rng, 0) == 0.995  # alpha below alpha_negative: alpha both ways
    m = kernels.kernel_model(learners.Product(learners.GridGame(load_scenario("paper"))), 10, update="optimistic")
    assert kernels._learn(1.0, 0.0, 0.5, m, 0, rng, 0) == 1.0
    assert kernels._learn(-np.inf, -3.0, 0.5, m, 0, rng, 0) == -3.0


BAD = [
    ({"update": "greedy"}, r"learning.update: must be one of plain, hysteretic, lenient, optimistic, found 'greedy'"),
    ({"alpha_negative": 0.01}, r"learning.alpha_negative: a parameter of the hysteretic update, but update is 'plain'"),
    ({"update": "hysteretic", "alpha_negative": 0.5},
     r"learning.alpha_negative: must be in \(0.0, 0.1\], found 0.5"),
    ({"update": "hysteretic", "leniency": 2}, r"learning.leniency: a parameter of the lenient update, but update is "
                                              r"'hysteretic'"),
    ({"update": "lenient", "leniency_decay": 1.0}, r"learning.leniency_decay: must be in \(0.0, 1.0\), found 1.0"),
    ({"update": "lenient", "leniency": 0}, r"learning.leniency: must be in \(0.0, inf\], found 0"),
    ({"update": "optimistic", "q_init": 0.5}, r"q_init: the optimistic update starts every entry below every "
                                              r"return \(-inf\), so it takes no q_init"),
    ({"trace_decay": 1.5}, r"learning.trace_decay: must be in \[0.0, 1.0\], found 1.5"),
    ({"trace_decay": "full"}, r"learning.trace_decay: a finite number is expected, found 'full'"),
    ({"semi": {"trace_decay": -0.5}}, r"learning.semi.trace_decay: must be in \[0.0, 1.0\], found -0.5"),
]


@pytest.mark.parametrize(("learning", "message"), BAD)
def test_bad_update_settings_are_refused_naming_the_key(learning, message):
    data = load_scenario("paper").to_dict()
    data["learning"] = {"alpha": 0.1, **learning}
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(data)


def test_bad_update_settings_in_code_are_refused_too():
    with pytest.raises(ScenarioError, match=r"^alpha_negative: the plain update does not take it, found 0.01"):
        Hyperparameters(alpha_negative=0.01)
    with pytest.raises(ScenarioError, match=r"^update: must be one of plain, hysteretic, lenient, optimistic"):
        Hyperparameters(update="Hysteretic")


def test_bad_trace_decay_in_code_is_refused():
    with pytest.raises(ScenarioError, match=r"^trace_decay: must be a number in \[0, 1\], found 2"):
        Hyperparameters(trace_decay=2)
    with pytest.raises(ScenarioError, match=r"^trace_decay: must be a number in \[0, 1\], found nan"):
        Hyperparameters(trace_decay=float("nan"))


def test_trace_decay_is_written_only_when_used_and_read_per_learner():
    assert "trace_decay" not in Hyperparameters().to_dict()
    data = load_scenario("paper").to_dict()
    data["learning"] = {**data["learning"], "semi": {"trace_decay": 1.0, "alpha": 0.05}}
    scenario = parse_scenario(data)
    assert scenario.learning.trace_decay == 0.0
    assert scenario.learning_for("semi").trace_decay == 1.0
    assert scenario.learning_for("centralized").trace_decay == 0.0
    assert parse_scenario(scenario.to_dict()) == scenario


def test_optimistic_update_is_refused_on_slippery_moves():
    scenario = load_scenario("paper-slip").with_changes(update="optimistic", q_init=0.0, q_init_noise=0.0)
    with pytest.raises(ScenarioError, match=r"update: the optimistic update .* assumes deterministic moves, found a "
                                            r"team whose moves slip \(paper-slip\)"):
        learners.SemiDecentralizedQ(learners.GridGame(scenario))


def test_plain_settings_write_no_update_keys_and_others_round_trip():
    assert "update" not in Hyperparameters().to_dict()
    hp = Hyperparameters(update="lenient", leniency=2.0)
    assert hp.to_dict()["update"] == "lenient" and hp.to_dict()["leniency"] == 2.0
    assert "leniency_decay" not in hp.to_dict()
    data = load_scenario("paper").to_dict()
    data["learning"] = {**data["learning"], "update": "hysteretic", "alpha_negative": 0.01}
    scenario = parse_scenario(data)
    assert parse_scenario(scenario.to_dict()).learning == scenario.learning


def test_lenient_tables_count_their_temperatures_in_the_budget():
    game = learners.GridGame(load_scenario("paper").with_changes(update="lenient"))
    learner = learners.SemiDecentralizedQ(game)
    assert learner.table_bytes(3) == 2 * 3 * 8 * learner.table_entries
    assert_array_equal(learners.SemiDecentralizedQ(learners.GridGame(load_scenario("paper"))).table_bytes(3),
                       3 * 8 * learner.table_entries)


def test_tlkit_train_names_the_settings_that_depart_from_algorithm_1(tmp_path, capsys):
    from tlkit.cli import main

    paper = (Path(learners.__file__).parent / "scenarios" / "paper.toml").read_text()
    path = tmp_path / "departs.toml"
    path.write_text(paper + '\n[learning.semi]\nupdate = "hysteretic"\nexploration = "turns"\nturn_episodes = 20\n'
                    'trace_decay = 0.5\nkeep = "best"\n')
    assert main(["train", str(path), "--algo", "semi", "--seeds", "1", "--episodes", "30", "-o", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out.splitlines()
    settings = next(line for line in out if line.startswith("  settings: "))
    assert ", CRM on, update hysteretic, exploration in turns of 20 episodes, lambda-returns (lambda 0.5), " \
           "the best greedy policy kept, epsilon " in settings
    greedy = next(line for line in out if line.startswith("  greedy makespan: "))
    assert re.search(r"optimal in \d/1 \([01]/1 seeds return an earlier episode's policy, shorter than their last\)$",
                     greedy), greedy
    assert main(["train", "paper", "--algo", "semi", "--seeds", "1", "--episodes", "30", "-o", str(tmp_path / "b")]) == 0
    plain = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("  settings: "))
    assert "update" not in plain and "turns" not in plain and "lambda" not in plain and "kept" not in plain


@pytest.mark.parametrize("algo", ["semi", "centralized"])
def test_a_seed_stops_where_no_later_episode_learns_with_the_full_runs_tables(algo):
    # alpha 0 from episode 60 on: with stop="converged" each seed stops there (no 200-episode window fits before),
    # and its tables and greedy checks are those of the run that trains all 400 episodes
    scenario = load_scenario("paper").with_changes(alpha=0.5, alpha_schedule="linear", alpha_end=0.0,
                                                   alpha_decay_episodes=60)
    learner = (learners.SemiDecentralizedQ if algo == "semi" else learners.CentralizedQ)(learners.GridGame(scenario))
    assert learner.hyperparameters.learning_until(400) == 60
    stopped = learner.train([3, 4], episodes=400, stop="converged")
    full = learner.train([3, 4], episodes=400, stop="never")
    assert stopped.stopped_after == (60, 60) and full.stopped_after == (None, None)
    assert_array_equal(stopped.tables, full.tables)
    assert_array_equal(stopped.greedy_makespan, full.greedy_makespan[:, :60])  # the history ends where all stopped
    assert (full.greedy_makespan[:, 60:] == full.greedy_makespan[:, 59:60]).all()  # the full run's checks, frozen
    assert stopped.env_steps == int(full.episode_steps[:, :60].sum()) < full.env_steps
    assert run_metrics(stopped, 9) == run_metrics(full, 9)  # what the summary reports of convergence


def test_no_stop_for_a_learning_rate_at_zero_under_the_optimistic_update_or_a_constant_rate():
    falling = Hyperparameters(alpha=0.5, alpha_schedule="linear", alpha_end=0.0, alpha_decay_episodes=60,
                              episodes=400)
    assert falling.learning_until() == 60
    assert replace(falling, update="optimistic").learning_until() == -1  # max(Q, target): no rate to freeze it
    assert replace(falling, alpha_decay_episodes=399).learning_until() == 399  # only the last one does not
    assert replace(falling, alpha_decay_episodes=400).learning_until() == -1  # the last episode learns
    assert Hyperparameters().learning_until() == -1
