"""learners: the multi-agent grid world, its FSA-augmented product, and Q-learning on it (paper §III–V).

The subpackages, in the order they build on each other: :mod:`learners.model` (the team,
scenarios, labellings, policy files), :mod:`learners.spec` (the product and its rewards),
:mod:`learners.envs` (Gymnasium / PettingZoo faces), :mod:`learners.qlearning`,
:mod:`learners.analysis` and :mod:`learners.runs`. The names below load on first use, so
``import learners`` does not import numba, Gymnasium or matplotlib.

Example:
    >>> import learners
    >>> scenario = learners.load_scenario("paper")
    >>> game = learners.GridGame(scenario)
    >>> learners.CentralizedQ(game).table_entries, learners.SemiDecentralizedQ(game).table_entries
    (80000, 1600)
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "Scenario", "Agent", "RewardSettings", "SiteRobustness", "Hyperparameters", "load_scenario", "parse_scenario", "builtin_names",
    "GridGame", "ACTIONS", "Product", "ProductStep", "GridEnv",
    "CentralizedQ", "SemiDecentralizedQ", "TrainingResult",
    "Policy", "save_policy", "load_policy",
    "Rollout", "optimal_makespan", "greedy_rollout", "automaton_trajectory", "stable_from", "run_metrics",
    "train_run",
    "SpecMonitor", "SpecEnv", "SpecParallelEnv",
    "train_q", "train_semi", "train_centralized", "evaluate_policy", "EnvTrainingResult", "TablePolicy", "Evaluation",
    "SpaceIndex", "space_index",
]

_HOME = {
    "Scenario": "learners.model.scenario", "Agent": "learners.model.scenario",
    "load_scenario": "learners.model.scenario", "parse_scenario": "learners.model.scenario",
    "builtin_names": "learners.model.scenario",
    "RewardSettings": "learners.model.settings", "Hyperparameters": "learners.model.settings",
    "SiteRobustness": "learners.model.settings",
    "GridGame": "learners.model.grid", "ACTIONS": "learners.model.grid",
    "Policy": "learners.model.policy", "save_policy": "learners.model.policy", "load_policy": "learners.model.policy",
    "Product": "learners.spec.product", "ProductStep": "learners.spec.product",
    "SpecMonitor": "learners.spec.monitor",
    "GridEnv": "learners.envs.grid_env", "SpecEnv": "learners.envs.spec_env",
    "SpecParallelEnv": "learners.envs.spec_parallel",
    "SpaceIndex": "learners.envs.spaces", "space_index": "learners.envs.spaces",
    "CentralizedQ": "learners.qlearning.centralized", "SemiDecentralizedQ": "learners.qlearning.semi",
    "TrainingResult": "learners.qlearning.training",
    "train_q": "learners.qlearning.on_env", "train_semi": "learners.qlearning.on_env",
    "train_centralized": "learners.qlearning.on_env", "evaluate_policy": "learners.qlearning.on_env",
    "EnvTrainingResult": "learners.qlearning.on_env", "TablePolicy": "learners.qlearning.on_env",
    "Evaluation": "learners.qlearning.on_env",
    "Rollout": "learners.analysis.rollout", "optimal_makespan": "learners.analysis.optimum",
    "greedy_rollout": "learners.analysis.rollout", "automaton_trajectory": "learners.analysis.rollout",
    "stable_from": "learners.analysis.convergence", "run_metrics": "learners.analysis.convergence",
    "train_run": "learners.runs.rundir",
}


def __getattr__(name: str) -> Any:
    if name in _HOME:
        value = getattr(importlib.import_module(_HOME[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'learners' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
