"""What runs show, each concern in its module:

* :mod:`learners.analysis.optimum`: the exact optimal makespan (breadth-first, or by assignment);
* :mod:`learners.analysis.rollout`: the greedy rollout without slip and its automaton trajectory;
* :mod:`learners.analysis.convergence`: when a seed's greedy policy satisfies the spec for good (two rules);
* :mod:`learners.analysis.statistics`: statistics over seeds, never-converged seeds censored (one rule);
* :mod:`learners.analysis.alignment`: whether the reward design's optimum solves the spec fastest;
* :mod:`learners.analysis.figures`: the figures of a run (SVG, written without matplotlib).

The public names of the first five are re-exported here; they load on first use, so importing one module
(the figures, in the process that draws them) does not import the others.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOME = {
    **dict.fromkeys(("DEFAULT_MAX_ENTRIES", "DEFAULT_TOLERANCE", "Alignment", "CentralizedModel", "alignment_for",
                     "check_alignment", "greedy_satisfaction"), "learners.analysis.alignment"),
    **dict.fromkeys(("DEFAULT_CONVERGENCE_K", "RULES", "first_run_of", "run_metrics", "stable_from"),
                    "learners.analysis.convergence"),
    **dict.fromkeys(("DEFAULT_MAX_BFS_STATES", "assignment_makespan", "optimal_makespan"), "learners.analysis.optimum"),
    **dict.fromkeys(("Rollout", "automaton_trajectory", "greedy_rollout"), "learners.analysis.rollout"),
    **dict.fromkeys(("RatioEstimate", "censored", "censored_median", "censored_quantiles", "censored_summary",
                     "curve_bands", "median_ratio_interval"), "learners.analysis.statistics"),
}

__all__ = [
    "optimal_makespan", "assignment_makespan", "DEFAULT_MAX_BFS_STATES",
    "Rollout", "greedy_rollout", "automaton_trajectory",
    "stable_from", "first_run_of", "run_metrics", "DEFAULT_CONVERGENCE_K", "RULES",
    "curve_bands", "censored", "censored_quantiles", "censored_median", "censored_summary", "RatioEstimate",
    "median_ratio_interval",
    "CentralizedModel", "Alignment", "check_alignment", "alignment_for", "greedy_satisfaction",
    "DEFAULT_MAX_ENTRIES", "DEFAULT_TOLERANCE",
]


def __getattr__(name: str) -> Any:
    if name in _HOME:
        value = getattr(importlib.import_module(_HOME[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'learners.analysis' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
