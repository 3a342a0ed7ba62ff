"""``[learning] keep``: which tables a seed's training returns, the last episode's or the best greedy policy's."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import learners
from learners.analysis.convergence import run_metrics
from learners.analysis.rollout import greedy_rollout
from learners.model.policy import Policy
from learners.model.scenario import load_scenario, parse_scenario
from learners.model.settings import Hyperparameters
from learners.runs.rundir import train_run
from tlkit.errors import BudgetExceededError, ScenarioError

#: Settings under which some seeds' last greedy policy is worse than one they had: a constant, high epsilon and
#: a step of 1, so the last episode's exploration moves the greedy choice. (algo, alpha, epsilon, episodes)
UNSETTLED = {"semi": (1.0, 0.5, 100), "centralized": (0.5, 0.3, 150)}
SEEDS = [0, 1, 2, 3]


def _learner(algo: str, keep: str):
    game = learners.GridGame(load_scenario("paper"))
    cls = learners.SemiDecentralizedQ if algo == "semi" else learners.CentralizedQ
    alpha, eps, _ = UNSETTLED[algo]
    hp = dataclasses.replace(cls(game).hyperparameters, keep=keep, alpha=alpha, crm=False,
                             epsilon_schedule="constant", epsilon_start=eps, epsilon_end=None,
                             epsilon_decay_episodes=None)
    return cls(game, hp)


def _train(algo: str, keep: str):
    return _learner(algo, keep).train(SEEDS, episodes=UNSETTLED[algo][2], stop="never")


def _shortest(greedy: np.ndarray) -> np.ndarray:
    """Per seed the shortest satisfying makespan of its history (-1: none)."""
    g = np.where(greedy < 0, np.iinfo(np.int64).max, greedy).min(axis=1)
    return np.where(g == np.iinfo(np.int64).max, -1, g)


@pytest.mark.parametrize("algo", ["semi", "centralized"])
def test_keep_best_returns_the_tables_of_the_shortest_greedy_policy_found(algo):
    last, best = _train(algo, "last"), _train(algo, "best")
    # learning is the same: the same episodes, the same greedy checks
    np.testing.assert_array_equal(last.greedy_makespan, best.greedy_makespan)
    np.testing.assert_array_equal(last.episode_steps, best.episode_steps)
    assert last.kept_after == ()
    np.testing.assert_array_equal(last.final_makespan, last.greedy_makespan[:, -1])
    kept = [k for k, episode in enumerate(best.kept_after) if episode is not None]
    assert kept, "the settings must leave some seed with a last policy worse than an earlier one"
    np.testing.assert_array_equal(best.final_makespan, _shortest(best.greedy_makespan))
    for k, episode in enumerate(best.kept_after):
        history = best.greedy_makespan[k]
        rolled = greedy_rollout(Policy.from_result(best, k), best.product).makespan
        assert (-1 if rolled is None else rolled) == best.final_makespan[k]  # the tables returned are that policy's
        if episode is None:
            np.testing.assert_array_equal(best.tables[k], last.tables[k])
            assert 0 <= history[-1] == best.final_makespan[k] or _shortest(history[None])[0] == -1
        else:
            # the first episode with the shortest makespan, and strictly shorter than the last check
            assert history[episode - 1] == best.final_makespan[k]
            assert (history[: episode - 1] < 0).all() or history[: episode - 1][history[: episode - 1] >= 0].min() > \
                history[episode - 1]
            assert history[-1] < 0 or history[-1] > history[episode - 1]
            assert not np.array_equal(best.tables[k], last.tables[k])
    assert run_metrics(best, 9)["greedy_makespan"] == [None if g < 0 else int(g) for g in best.final_makespan]


def test_a_stopped_seed_keeps_its_last_tables(tmp_path):
    learner = learners.SemiDecentralizedQ(learners.GridGame(load_scenario("paper")))
    learner = type(learner)(learner.product, dataclasses.replace(learner.hyperparameters, keep="best"))
    result = learner.train([0, 1], stop="converged", optimum=9)
    assert all(s is not None for s in result.stopped_after)
    assert result.kept_after == (None, None)
    assert result.final_makespan.tolist() == [9, 9]


def test_keep_is_read_written_only_when_best_and_refused_when_unknown():
    base = load_scenario("paper").to_dict()
    assert "keep" not in base["learning"]
    data = json.loads(json.dumps(base))
    data["learning"]["semi"] = {"keep": "best"}
    scenario = parse_scenario(data)
    assert scenario.learning_for("semi").keep == "best"
    assert scenario.learning_for("centralized").keep == "last"
    assert scenario.to_dict()["learning"]["semi"]["keep"] == "best"
    data["learning"]["keep"] = "first"
    with pytest.raises(ScenarioError, match=r"learning\.keep: must be one of last, best, found 'first'$"):
        parse_scenario(data)
    with pytest.raises(ScenarioError, match=r"^keep: must be one of last, best, found 'all'$"):
        Hyperparameters(keep="all")


def test_the_memory_budget_counts_the_best_tables():
    last, best = _learner("centralized", "last"), _learner("centralized", "best")
    assert best.table_bytes(3) == 2 * last.table_bytes(3) == 2 * 3 * 8 * last.table_entries
    budget = last.table_bytes(1) + last.product.model_bytes + 1000  # room for the history of 10 episodes
    fits = type(last)(last.product, last.hyperparameters, memory_budget=budget)
    fits.check_budget(1, 10)
    refused = type(best)(best.product, best.hyperparameters, memory_budget=budget)
    with pytest.raises(BudgetExceededError, match=r"x 2 for the best tables kept\)"):
        refused.check_budget(1, 10)


def test_a_run_directory_records_the_episode_each_seed_was_kept_after(tmp_path):
    scenario = load_scenario("paper")
    alpha, eps, episodes = UNSETTLED["semi"]
    data = scenario.to_dict()
    data["learning"].update(keep="best", alpha=alpha, crm=False, episodes=episodes,
                            epsilon={"schedule": "constant", "start": eps})
    data["learning"].pop("centralized", None)
    summary = train_run(parse_scenario(data), "semi", tmp_path / "run", seeds=tuple(SEEDS), full=True)
    expected = _train("semi", "best")
    assert summary["kept_after"] == list(expected.kept_after)
    assert summary["greedy_makespan"] == [None if g < 0 else int(g) for g in expected.final_makespan]
    assert summary["hyperparameters"]["keep"] == "best"
    plain = train_run(scenario, "semi", tmp_path / "plain", seeds=(0,))
    assert "kept_after" not in plain
