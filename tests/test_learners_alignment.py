"""The reward-alignment check: exact value iteration on the centralized product against the spec's optimum."""

from __future__ import annotations

import json
import re
import tomllib
from importlib import resources

import numpy as np
import pytest

from learners import GridGame, Product, load_scenario, parse_scenario
from learners.analysis.alignment import Alignment, CentralizedModel, alignment_for, check_alignment
from learners.analysis.optimum import optimal_makespan
from learners.model.settings import RewardSettings
from tlkit.cli import main


def _product(name="paper", mode="dense", **changes):
    return Product(GridGame(load_scenario(name).with_changes(reward=RewardSettings(mode), **changes)))


def test_the_dense_reward_is_misaligned_on_the_paper_layout_at_gamma_095_not_at_08():
    model = CentralizedModel.from_product(_product())
    high = check_alignment(model, gamma=0.95)
    assert (high.aligned, high.reward_optimal_makespan, high.optimal_makespan) == (False, 10, 9)
    assert high.greedy_makespan == 10
    assert high.text() == "misaligned: reward-optimal makespan 10, optimal 9 (dense reward, gamma 0.95)"
    low = check_alignment(model, gamma=0.8)
    assert (low.aligned, low.reward_optimal_makespan, low.greedy_makespan) == (True, 9, 9)


def test_the_sparse_reward_is_aligned_and_the_optimum_matches_breadth_first_search():
    product = _product(mode="sparse")
    result = alignment_for(product, 0.95)
    assert result.aligned and result.optimal_makespan == optimal_makespan(product) == 9
    assert result.satisfaction_probability is None  # no slip: no probability to compare


#: A random layout (``benchmarks/make_layouts.py``, seed 200) on which the level reward is misaligned.
EARLY_PROGRESS_TOML = """
name = "layout-0200"
seeds = [0]
grid = { width = 5, height = 5, slip = 0.0, obstacles = { d = [[0, 4]] } }
sites = { a = [4, 0], b = [1, 4], c = [0, 0] }
agents = [{ name = "A1", start = [4, 3], capabilities = ["a", "c"] },
          { name = "A2", start = [3, 0], capabilities = ["b", "c"] }]
spec = { formula = "F a & F b & F c" }
reward = { mode = "sparse", step_cost = 0.05 }
"""
EARLY_PROGRESS = tomllib.loads(EARLY_PROGRESS_TOML)


def test_the_sparse_reward_pays_early_progress_and_can_prefer_a_longer_plan():
    # A level paid at step t is worth gamma**t: a plan that passes two levels early and ends a step later
    # can return more than the shortest one. At gamma 0.99 (or a larger step cost) the makespan wins here.
    product = Product(GridGame(parse_scenario(EARLY_PROGRESS)))
    high = alignment_for(product, 0.95)
    assert (high.aligned, high.reward_optimal_makespan, high.optimal_makespan) == (False, 8, 7)
    assert alignment_for(product, 0.99).aligned
    costly = dict(EARLY_PROGRESS, reward={"mode": "sparse", "step_cost": 0.2})
    assert alignment_for(Product(GridGame(parse_scenario(costly))), 0.95).aligned


def test_joint_index_has_agent_0_most_significant():
    product = _product()
    model = CentralizedModel.from_product(product)
    nxt, prob, intended = model.joint_transitions()
    game = product.game
    rng = np.random.default_rng(1)
    for _ in range(20):
        cells = rng.choice(np.flatnonzero(~np.isin(np.arange(game.n_cells), list(game.scenario.obstacle_cells))), 2)
        actions = rng.integers(0, 4, 2)
        joint = cells[0] * game.n_cells + cells[1]
        moved = game.moves[cells, actions]
        assert intended[joint, actions[0] * 4 + actions[1]] == moved[0] * game.n_cells + moved[1]
        assert nxt[joint, actions[0] * 4 + actions[1], 0] == moved[0] * game.n_cells + moved[1]
    assert np.allclose(prob.sum(axis=2), 1.0)


CORRIDOR = {
    "name": "corridor", "seeds": [0],
    "grid": {"width": 3, "height": 1, "slip": 0.5},
    "sites": {"a": [0, 2]},
    "agents": [{"name": "R", "start": [0, 0], "capabilities": ["a"]}],
    "spec": {"formula": "F a"},
    "reward": {"mode": "sparse"},
    "learning": {"horizon": 2},
}


def test_satisfaction_probability_with_slip_by_hand():
    # Two moves right are needed within the cap of 2; each succeeds with 1 - 0.5 + 0.5 / 4 = 0.625.
    result = alignment_for(Product(GridGame(parse_scenario(CORRIDOR))), 0.9)
    assert result.max_satisfaction_probability == pytest.approx(0.625 ** 2)
    assert result.satisfaction_probability == pytest.approx(0.625 ** 2)
    assert result.aligned and result.optimal_makespan == 2


def test_too_large_a_product_is_not_checked():
    result = alignment_for(_product(), 0.95, max_entries=1000)
    assert not result.checked and result.aligned is None
    assert result.text() == "not checked (centralized product larger than 1,000 entries)"


def test_train_warns_and_records_a_misaligned_reward(tmp_path, capsys):
    paper = (resources.files("learners") / "scenarios" / "paper.toml").read_text()
    path = tmp_path / "dense.toml"
    path.write_text(re.sub(r'(?m)^step_cost = .*$', '', re.sub(r'(?m)^mode = "\w+"', 'mode = "dense"', paper)))
    out = tmp_path / "run"
    assert main(["train", str(path), "--algo", "centralized", "--seeds", "1", "--episodes", "50", "-o", str(out)]) == 0
    captured = capsys.readouterr()
    assert "warning: the reward design is misaligned with the spec: misaligned: reward-optimal makespan 10, " \
           "optimal 9 (dense reward, gamma 0.95)" in captured.err
    assert "reward alignment (exact, centralized product): misaligned" in captured.out
    record = json.loads((out / "summary.json").read_text())["alignment"]
    assert record["checked"] and record["aligned"] is False and record["reward_optimal_makespan"] == 10


def test_check_reward_prints_the_verdict_trains_nothing_and_exits_by_it(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["train", "paper", "--check-reward"]) == 0
    assert capsys.readouterr().out == (
        "reward alignment of paper (F a & F b & F c) for the semi learner, exact on the centralized product: aligned: "
        "a reward-optimal policy reaches the optimal makespan 9 (sparse + step 0.05 reward, gamma 0.95)\n")
    # the options that change the design change what is checked: the dense reading is misaligned here
    assert main(["train", "paper", "--algo", "centralized", "--reward", "dense", "--check-reward"]) == 1
    assert capsys.readouterr().out.endswith(
        "for the centralized learner, exact on the centralized product: misaligned: reward-optimal makespan 10, "
        "optimal 9 (dense reward, gamma 0.95)\n")
    path = tmp_path / "early.toml"
    path.write_text(EARLY_PROGRESS_TOML)
    assert main(["train", str(path), "--check-reward"]) == 1
    assert "misaligned: reward-optimal makespan 8, optimal 7 (sparse + step 0.05 reward" in capsys.readouterr().out
    assert main(["train", str(path), "--step-cost", "0.2", "--check-reward"]) == 0
    assert "aligned: a reward-optimal policy reaches the optimal makespan 7 (sparse + step 0.2" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["early.toml"]  # nothing written


def test_check_reward_of_a_product_too_large_to_check_exits_1(capsys):
    assert main(["train", "eight-agents", "--check-reward"]) == 1
    assert capsys.readouterr().out.endswith(
        "not checked (centralized product larger than 20,000,000 entries)\n")


def test_check_reward_and_an_output_folder_are_refused_together_and_one_is_needed(tmp_path, capsys):
    assert main(["train", "paper", "--check-reward", "-o", str(tmp_path / "run")]) == 2
    assert capsys.readouterr().err == (
        f"tlkit train: error: --check-reward trains nothing and writes nothing, found -o {tmp_path / 'run'}\n")
    assert main(["train", "paper"]) == 2
    assert capsys.readouterr().err == ("tlkit train: error: -o RUNDIR is required: the run directory to write "
                                       "(or --check-reward, which writes none)\n")
    assert not (tmp_path / "run").exists()


def test_train_reward_option_overrides_the_scenario(tmp_path, capsys):
    out = tmp_path / "dense"
    assert main(["train", "paper", "--algo", "semi", "--reward", "dense", "--seeds", "1", "--episodes", "20",
                 "-o", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["reward"]["mode"] == "dense"
    assert "misaligned" in capsys.readouterr().err
    assert main(["train", "paper", "--reward", "bogus", "-o", str(tmp_path / "x")]) == 2
    assert "--reward: must be one of dense, sparse, indicator, found 'bogus'" in capsys.readouterr().err
    assert main(["train", "paper", "--shaping", "bogus", "-o", str(tmp_path / "x")]) == 2
    assert "--shaping: must be one of none, automaton, found 'bogus'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["train", "paper", "--step-cost", "-1", "-o", str(tmp_path / "x")])
    assert "argument --step-cost: expected a step cost >= 0 and at most 1e+06, found '-1'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    # 0 turns off the step cost of a scenario (tlkit's defaults have one)
    layout = resources.files("learners") / "layouts" / "train" / "layout-0000.toml"
    free = tmp_path / "no-step-cost"
    assert main(["train", str(layout), "--step-cost", "0", "--seeds", "1", "--episodes", "5", "-o", str(free)]) == 0
    reward = json.loads((free / "summary.json").read_text())["reward"]
    assert reward["mode"] == "sparse" and "step_cost" not in reward


def test_train_reward_option_is_a_whole_design(tmp_path):
    out = tmp_path / "d"
    assert main(["train", "paper", "--reward", "sparse", "--shaping", "automaton", "--crm", "--seeds", "1",
                 "--episodes", "10", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reward"] == {"mode": "sparse", "shaping": "automaton"}
    assert summary["hyperparameters"]["crm"] is True


def _lake():
    from learners.model.game import make_game

    return Product(make_game(load_scenario("frozenlake-two")))


def test_with_slip_the_probability_decides_not_the_makespan_without_slip():
    # On slippery FrozenLake the intended moves alone never reach both goals safely, yet the
    # reward-optimal policy satisfies the spec almost as often as any policy can.
    product = _lake()
    result = alignment_for(product, product.game.scenario.learning.gamma)
    assert result.criterion == "probability" and result.reward_optimal_makespan is None
    gap = result.max_satisfaction_probability - result.satisfaction_probability
    assert 0.0 <= gap <= result.tolerance == 0.01
    assert result.aligned and result.text().startswith("aligned: the reward-optimal policy satisfies the spec with "
                                                       f"probability {result.satisfaction_probability:.4f}")


@pytest.mark.parametrize("step_cost", [0.05, 0.2])
def test_a_step_cost_does_not_make_falling_into_a_hole_pay(step_cost):
    # The holes end the episode in the trap. Were the step cost to end with it, the reward-optimal policy
    # would jump in (it satisfied the spec with probability 0.0041 at 0.05); the step into the trap pays the
    # cost for ever, so at tlkit's default design the reward-optimal policy is among the safest.
    from learners.model.game import make_game

    scenario = load_scenario("frozenlake-two").with_changes(reward=RewardSettings("sparse", step_cost=step_cost),
                                                            gamma=0.95, horizon=50)
    result = alignment_for(Product(make_game(scenario)), 0.95)
    assert result.criterion == "probability" and result.aligned
    assert result.satisfaction_probability > 0.29 and result.max_satisfaction_probability == pytest.approx(0.298, abs=1e-3)


def test_the_largest_satisfaction_probability_matches_verify_value_iteration():
    from verify.optimal import optimal_probability
    from verify.sources import scenario_model

    product = _lake()
    scenario = product.game.scenario
    result = alignment_for(product, scenario.learning.gamma)
    model = scenario_model(scenario)
    assert result.max_satisfaction_probability == optimal_probability(model)  # one engine: the same number


def test_a_shortfall_beyond_the_tolerance_is_misaligned():
    product = _lake()
    model = CentralizedModel.from_product(product)
    loose = check_alignment(model, product.game.scenario.learning.gamma)
    gap = loose.max_satisfaction_probability - loose.satisfaction_probability
    tight = check_alignment(model, product.game.scenario.learning.gamma, tolerance=gap / 2)
    assert gap > 0 and not tight.aligned and tight.text().startswith("misaligned: ")
    assert Alignment(**json.loads(json.dumps(tight.to_dict()))) == tight


@pytest.mark.parametrize("algo", ["semi", "centralized"])
def test_greedy_satisfaction_matches_verify_on_the_induced_chain(algo):
    from learners import CentralizedQ, SemiDecentralizedQ
    from learners.analysis.alignment import greedy_satisfaction
    from learners.model.game import make_game
    from learners.model.policy import Policy
    from verify.chain import induced_chain
    from verify.reach import bounded_reachability
    from verify.sources import scenario_model

    scenario = load_scenario("frozenlake-two").with_changes(episodes=300, seeds=[0, 1])
    learner = {"semi": SemiDecentralizedQ, "centralized": CentralizedQ}[algo](make_game(scenario))
    result = learner.train(scenario.seeds)
    policies = [Policy.from_result(result, i) for i in range(2)]
    achieved, best = greedy_satisfaction(result.product, policies)
    model = scenario_model(scenario)
    for policy, value in zip(policies, achieved, strict=True):
        chain = induced_chain(model, policy)
        exact = bounded_reachability(chain.matrix, chain.accepting, scenario.horizon, initial=chain.initial)
        assert value == exact.probability  # one engine: verify's number, bit for bit
        assert 0.0 <= value <= best + 1e-12
    assert best == alignment_for(result.product, 0.99).max_satisfaction_probability


def test_greedy_satisfaction_is_none_without_slip():
    from learners.analysis.alignment import greedy_satisfaction

    assert greedy_satisfaction(_product("paper", "sparse"), []) is None


def test_a_run_with_slip_records_and_prints_each_greedy_policys_exact_satisfaction(tmp_path, capsys):
    from learners.analysis.alignment import greedy_satisfaction
    from learners.model.policy import load_policy

    out = tmp_path / "lake"
    assert main(["train", "frozenlake-two", "--algo", "centralized", "--seeds", "2", "--episodes", "300",
                 "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    policies = [load_policy(out / "policy.npz", i) for i in range(2)]
    achieved, best = greedy_satisfaction(_lake(), policies)
    assert summary["greedy_satisfaction_probability"] == pytest.approx(achieved, abs=1e-12)
    assert summary["max_satisfaction_probability"] == pytest.approx(best, abs=1e-12)
    printed = capsys.readouterr().out
    assert "greedy makespan without slip: " in printed
    assert (f"exact probability of satisfying the spec within the step cap: median {np.median(achieved):.4f}"
            in printed) and f"the best any policy reaches: {best:.4f}" in printed


def test_a_run_without_slip_records_no_satisfaction_probability(tmp_path):
    out = tmp_path / "paper"
    assert main(["train", "paper", "--algo", "semi", "--seeds", "1", "--episodes", "50", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["greedy_satisfaction_probability"] is None and summary["max_satisfaction_probability"] is None


@pytest.mark.parametrize("mode", ["dense", "sparse", "indicator"])
def test_without_slip_the_value_iteration_gathers_the_products_a_sparse_matrix_would_sum(mode):
    """The gather (no slip: one outcome per row) gives the action values of the sparse matrix product, bit for
    bit."""
    from scipy import sparse

    from learners.analysis.alignment import _q_values

    model = CentralizedModel.from_product(_product(mode=mode))
    nxt, prob, _ = model.joint_transitions()
    assert nxt.shape[2] == 1
    n_q, n_j, n_a = model.n_states, model.n_joint, nxt.shape[1]
    nq = model.next_q[:, nxt]
    weight = np.broadcast_to(prob[None], nq.shape)
    matrix = sparse.csr_matrix(((weight * ~model.terminal[nq]).ravel(),
                                (np.arange(n_q * n_j * n_a), (nxt[None] * n_q + nq).ravel())),
                               shape=(n_q * n_j * n_a, n_j * n_q))
    reward = (weight * model.reward(0.95)[:, nxt]).sum(axis=3).ravel()
    v = np.zeros(n_j * n_q)
    for _ in range(100_000):
        qv = reward + 0.95 * (matrix @ v)
        new = qv.reshape(n_q, n_j, n_a).max(axis=2).T.ravel()
        if np.abs(new - v).max() <= 1e-12:
            break
        v = new
    np.testing.assert_array_equal(_q_values(model, nxt, prob, 0.95), qv.reshape(n_q, n_j, n_a))


def test_the_check_without_slip_does_not_import_scipys_sparse_module():
    import subprocess
    import sys

    script = ("import sys; from learners import GridGame, Product, load_scenario; "
              "from learners.analysis.alignment import alignment_for; "
              "print(alignment_for(Product(GridGame(load_scenario('paper'))), 0.95).aligned, "
              "'scipy.sparse' in sys.modules)")
    child = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert child.stdout.split() == ["True", "False"]
