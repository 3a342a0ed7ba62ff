"""The stable rule's settled window: a seed counts as converged only if its checks also succeed over the last
max(200, 5%) episodes planned; one that fails within them is censored (never converged)."""

import numpy as np
import pytest

import learners
from learners.analysis.convergence import run_metrics, settled_window, stable_from
from learners.model.scenario import load_scenario


def test_the_window_is_200_episodes_or_five_percent():
    assert [settled_window(e) for e in (1, 2000, 4000, 4001, 6000, 100_000)] == [200, 200, 200, 201, 300, 5000]


def test_a_failure_within_the_window_is_not_converged():
    flags = np.ones((4, 1000), dtype=bool)
    flags[0, 799] = False  # last failure just before the window of 200: converged at 800
    flags[1, 800] = False  # inside it: never
    flags[2, 993] = False  # seed 16 of paper before the rule: failed at 5,993 of 6,000, was "converged" at 5,994
    assert stable_from(flags, 200) == [800, None, None, 0]
    assert stable_from(flags) == [800, 801, 994, 0]  # window 1: every later check, as before


def test_a_run_shorter_than_the_window_never_settles():
    assert stable_from(np.ones((2, 150), dtype=bool), 200) == [None, None]
    with pytest.raises(ValueError, match="window must be >= 1, found 0"):
        stable_from(np.ones((1, 3), dtype=bool), 0)


class _Result:
    """What run_metrics reads of a training result."""

    def __init__(self, greedy, planned):
        self.greedy_makespan = np.asarray(greedy)
        self.episode_steps = np.ones_like(self.greedy_makespan)
        self.seeds = tuple(range(self.greedy_makespan.shape[0]))
        self.episodes_planned = planned
        self.final_makespan = self.greedy_makespan[:, -1]


def test_run_metrics_censor_a_seed_that_fails_in_the_window():
    greedy = np.full((2, 6000), 9)
    greedy[0, :50] = 12
    greedy[1, 5992] = 10  # fails 8 episodes before the end
    m = run_metrics(_Result(greedy, 6000), 9)
    assert m["settled_window"] == 300
    assert m["episodes_to_optimal"] == [51, None] and m["steps_to_optimal"] == [51, None]
    assert m["episodes_to_optimal_k"] == [51, 1]  # the K-rule is unchanged
    assert m["episodes_to_satisfy"] == [1, 1]


def test_the_window_of_a_real_run_follows_its_planned_episodes():
    result = learners.SemiDecentralizedQ(learners.GridGame(load_scenario("paper"))).train([0], episodes=250)
    m = run_metrics(result, 9)
    assert m["settled_window"] == 200
    flags = result.greedy_makespan[0] == 9
    expected = stable_from(flags[None], 200)[0]
    assert m["episodes_to_optimal"] == [None if expected is None else expected + 1]
