"""learners: the multi-agent grid world, its FSA-augmented product, and Q-learning on it (paper §III–V).

Example:
    >>> import learners
    >>> scenario = learners.load_scenario("paper")
    >>> game = learners.GridGame(scenario)
    >>> learners.CentralizedQ(game).table_entries, learners.SemiDecentralizedQ(game).table_entries
    (80000, 1600)
"""

from __future__ import annotations

from learners.analysis import (
    Rollout,
    automaton_trajectory,
    greedy_rollout,
    optimal_makespan,
    run_metrics,
    stable_from,
)
from learners.centralized import CentralizedQ
from learners.env import GridEnv
from learners.envlearning import (
    EnvTrainingResult,
    Evaluation,
    TablePolicy,
    evaluate_policy,
    train_centralized,
    train_q,
    train_semi,
)
from learners.grid import ACTIONS, GridGame
from learners.indexing import SpaceIndex, space_index
from learners.policy import Policy, load_policy, save_policy
from learners.product import Product, ProductStep
from learners.scenario import Agent, Scenario, builtin_names, load_scenario, parse_scenario
from learners.semi import SemiDecentralizedQ
from learners.settings import Hyperparameters, RewardSettings
from learners.spec_env import SpecEnv
from learners.spec_monitor import SpecMonitor
from learners.spec_parallel import SpecParallelEnv
from learners.training import TrainingResult

__all__ = [
    "Scenario", "Agent", "RewardSettings", "Hyperparameters", "load_scenario", "parse_scenario", "builtin_names",
    "GridGame", "ACTIONS", "Product", "ProductStep", "GridEnv",
    "CentralizedQ", "SemiDecentralizedQ", "TrainingResult",
    "Policy", "save_policy", "load_policy",
    "Rollout", "optimal_makespan", "greedy_rollout", "automaton_trajectory", "stable_from", "run_metrics",
    "train_run",
    "SpecMonitor", "SpecEnv", "SpecParallelEnv",
    "train_q", "train_semi", "train_centralized", "evaluate_policy", "EnvTrainingResult", "TablePolicy", "Evaluation",
    "SpaceIndex", "space_index",
]


def __getattr__(name: str):
    if name == "train_run":  # the run-directory writer pulls in matplotlib; load it on first use
        from learners.run import train_run

        return train_run
    raise AttributeError(f"module 'learners' has no attribute {name!r}")
