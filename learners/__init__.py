"""learners: the multi-agent grid world, its FSA-augmented product, and Q-learning on it (paper §III–V).

Example:
    >>> import learners
    >>> scenario = learners.load_scenario("paper")
    >>> game = learners.GridGame(scenario)
    >>> learners.CentralizedQ(game).table_entries, learners.SemiDecentralizedQ(game).table_entries
    (80000, 1600)
"""

from __future__ import annotations

from learners.analysis.measures import (
    Rollout,
    automaton_trajectory,
    greedy_rollout,
    optimal_makespan,
    run_metrics,
    stable_from,
)
from learners.envs.grid_env import GridEnv
from learners.envs.spaces import SpaceIndex, space_index
from learners.envs.spec_env import SpecEnv
from learners.envs.spec_parallel import SpecParallelEnv
from learners.model.grid import ACTIONS, GridGame
from learners.model.policy import Policy, load_policy, save_policy
from learners.model.scenario import Agent, Scenario, builtin_names, load_scenario, parse_scenario
from learners.model.settings import Hyperparameters, RewardSettings
from learners.qlearning.centralized import CentralizedQ
from learners.qlearning.on_env import (
    EnvTrainingResult,
    Evaluation,
    TablePolicy,
    evaluate_policy,
    train_centralized,
    train_q,
    train_semi,
)
from learners.qlearning.semi import SemiDecentralizedQ
from learners.qlearning.training import TrainingResult
from learners.spec.monitor import SpecMonitor
from learners.spec.product import Product, ProductStep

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
        from learners.runs.rundir import train_run

        return train_run
    raise AttributeError(f"module 'learners' has no attribute {name!r}")
