"""The table of a study: one row per cell from its ``summary.json`` (and verification report).

Convergence figures are read from the summary by name: every per-seed list whose key (dotted
when nested) ends in ``episodes_to_*`` or ``steps_to_*`` under whatever rules ``tlkit train``
reports (:func:`convergence_keys`). For each such key a row has the seeds that got there
(``*_reached``) and the median and quartiles over all seeds with a seed that never got there
counted as later than every other (censored, not dropped): a quantile that falls on such a
seed is empty ("not reached").

Ratios between learners (:func:`ratios`) use :func:`learners.analysis.statistics.median_ratio_interval`,
per scenario and grid combination, for each ``steps_to_*`` key; none where either learner's
censored median is not reached (more than half of its seeds never got there).

Example:
    >>> censored_quantiles([3, None, 1, 2], (0.25, 0.5, 0.75))
    [1.75, 2.5, None]
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

from learners.analysis import statistics
from learners.runs.sweep.cells import Cell
from tlkit import jsonfile

__all__ = ["convergence_keys", "censored_quantiles", "cell_row", "ratios", "pooled", "POOLED_KEYS", "write_csv",
           "results_document"]

#: The convergence lists pooled across scenarios (:func:`pooled`): env steps to optimality, stable and K-rule.
POOLED_KEYS = ("steps_to_optimal", "steps_to_optimal_k")

_CONVERGENCE = re.compile(r"(^|_)(episodes|steps)_to_")


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def _per_seed(value: Any, n: int) -> bool:
    return isinstance(value, list) and len(value) == n and all(
        v is None or (isinstance(v, int | float) and not isinstance(v, bool)) for v in value)


def convergence_keys(summary: Mapping[str, Any]) -> list[str]:
    """The summary's per-seed convergence lists (dotted keys), in the summary's order."""
    n = len(summary.get("seeds", []))
    return [key for key, value in _flatten(summary).items()
            if _CONVERGENCE.search(key.rsplit(".", 1)[-1]) and _per_seed(value, n)]


def censored_quantiles(values: Sequence[float | None], quantiles: Sequence[float]) -> list[float | None]:
    """:func:`learners.analysis.statistics.censored_quantiles` for the table: "not reached" (inf) as None, no seeds None."""
    if not values:
        return [None] * len(quantiles)
    return [None if math.isinf(x) else x for x in statistics.censored_quantiles(values, quantiles)]


def _optimal_flags(summary: Mapping[str, Any]) -> list[bool] | None:
    """Per seed, whether its final greedy policy is optimal (None: the makespans or the optimum unknown)."""
    greedy, optimal = summary.get("greedy_makespan"), summary.get("optimal_makespan")
    if not isinstance(greedy, list) or optimal is None:
        return None
    return [g == optimal for g in greedy]


def _count(summary: Mapping[str, Any]) -> tuple[int | None, int | None]:
    """Seeds whose final greedy policy satisfies the spec, and that are optimal (None: unknown)."""
    greedy = summary.get("greedy_makespan")
    if not isinstance(greedy, list):
        return None, None
    flags = _optimal_flags(summary)
    return sum(1 for g in greedy if g is not None), (None if flags is None else sum(flags))


def _aligned(summary: Mapping[str, Any]) -> bool | None:
    """Whether the run's reward design is aligned with the spec (``summary.json`` ``alignment``; None: unchecked)."""
    record = summary.get("alignment")
    if not isinstance(record, Mapping) or not record.get("checked"):
        return None
    return bool(record.get("aligned"))


def cell_row(cell: Cell, summary: Mapping[str, Any], report: Mapping[str, Any] | None) -> dict[str, Any]:
    """The results row of a cell: settings, seeds satisfied / optimal, convergence, verification."""
    satisfied, optimal = _count(summary)
    flat = _flatten(summary)
    row: dict[str, Any] = {"cell": cell.id, "scenario": cell.scenario_name, "algo": cell.algo}
    row.update({key: value for key, value in cell.changes})
    row.update({"seeds": len(summary.get("seeds", [])), "episodes": summary.get("episodes"),
                "optimal_makespan": summary.get("optimal_makespan"), "seeds_satisfied": satisfied,
                "seeds_optimal": optimal, "reward_aligned": _aligned(summary)})
    for key in convergence_keys(summary):
        values = flat[key]
        q25, q50, q75 = censored_quantiles(values, (0.25, 0.5, 0.75))
        row.update({f"{key}_reached": sum(v is not None for v in values), f"{key}_median": q50,
                    f"{key}_q25": q25, f"{key}_q75": q75})
    row.update({"env_steps": summary.get("env_steps"), "train_seconds": summary.get("train_seconds")})
    if report is not None:
        ci = report.get("ci") or [None, None]
        row.update({"verify_probability": report.get("probability"), "verify_ci_low": ci[0],
                    "verify_ci_high": ci[1], "verify_exact": report.get("exact_probability"),
                    "verify_optimal": report.get("optimal_probability"),
                    "verify_disagreements": report.get("disagreements"), "verify_holds": report.get("holds")})
    return row


def _finite(value: Any) -> float | None:
    return None if value is None or not math.isfinite(float(value)) else float(value)


def _interval(value: Any) -> tuple[float | None, float | None, float | None]:
    """``(ratio, low, high)`` from what :func:`median_ratio_interval` returns (a tuple, or named fields).

    An infinite or missing value becomes None: no ratio, or an interval unbounded on that side.

    Example:
        >>> _interval((2.0, 1.5, float("inf")))
        (2.0, 1.5, None)
    """
    if isinstance(value, Mapping):
        ratio, low, high = value.get("ratio"), value.get("low"), value.get("high")
    elif hasattr(value, "ratio"):
        ratio, low, high = value.ratio, getattr(value, "low", None), getattr(value, "high", None)
    else:
        ratio, low, high = tuple(value)[:3]
    ratio = _finite(ratio)
    return (ratio, _finite(low), _finite(high)) if ratio is not None and ratio > 0 else (None, None, None)


def ratios(cells: Sequence[Cell], summaries: Mapping[str, Mapping[str, Any]], algos: Sequence[str], *,
           cache: dict[tuple[str, str], list[dict[str, Any]]] | None = None) -> list[dict[str, Any]]:
    """For each scenario and grid combination, each ordered pair of learners and each ``steps_to_*`` key:
    ``median(first) / median(second)`` with its bootstrap interval (None when a side never got there).

    ``cache`` keeps each pair of cells' entries (a cell's summary does not change once complete), so a
    study that rewrites its tables as each cell completes bootstraps each pair once.
    """

    by_setting: dict[tuple, dict[str, Cell]] = {}
    for cell in cells:
        by_setting.setdefault((cell.scenario, jsonfile.dumps(cell.changes)), {})[cell.algo] = cell
    out = []
    for group in by_setting.values():
        pairs = [(a, b) for i, a in enumerate(algos) for b in algos[i + 1:] if a in group and b in group]
        for a, b in pairs:
            first, second = summaries.get(group[a].id), summaries.get(group[b].id)
            if first is None or second is None:
                continue
            key_pair = (group[a].id, group[b].id)
            if cache is not None and key_pair in cache:
                out += cache[key_pair]
                continue
            entries = _pair_ratios(group[a], group[b], first, second)
            if cache is not None:
                cache[key_pair] = entries
            out += entries
    return out


def _pair_ratios(cell_a: Cell, cell_b: Cell, first: Mapping[str, Any], second: Mapping[str, Any],
                 ) -> list[dict[str, Any]]:
    flat_a, flat_b = _flatten(first), _flatten(second)
    out = []
    for key in convergence_keys(first):
        if not key.rsplit(".", 1)[-1].startswith("steps_to") or key not in flat_b:
            continue
        entry = {"scenario": cell_a.scenario_name, **dict(cell_a.changes), "numerator": cell_a.algo,
                 "denominator": cell_b.algo, "key": key, "numerator_cell": cell_a.id,
                 "denominator_cell": cell_b.id,
                 "numerator_reached": sum(v is not None for v in flat_a[key]),
                 "denominator_reached": sum(v is not None for v in flat_b[key]), "seeds": len(flat_a[key])}
        entry["ratio"] = entry["low"] = entry["high"] = None
        # a side whose censored median is not reached has no ratio, whatever the seeds that got there say
        if all(censored_quantiles(flat[key], (0.5,))[0] is not None for flat in (flat_a, flat_b)):
            entry["ratio"], entry["low"], entry["high"] = _interval(
                statistics.median_ratio_interval(flat_a[key], flat_b[key]))
        out.append(entry)
    return out


def pooled(cells: Sequence[Cell], summaries: Mapping[str, Mapping[str, Any]], algos: Sequence[str], *,
           intervals: bool = True) -> dict[str, list[dict[str, Any]]]:
    """Each grid combination across the study's scenarios (layouts), from the complete cells.

    ``learners``: one row per combination and learner: the scenarios and (scenario, seed) pairs,
    the scenarios whose reward design the alignment check found aligned (of those it checked),
    those whose final greedy policy is optimal and their share, with its bootstrap interval
    (:func:`~learners.analysis.statistics.share_interval`, over the scenarios whose optimum is known),
    and for each of :data:`POOLED_KEYS`
    the interquartile mean over (scenario, seed) with its bootstrap interval (scenarios, then seeds
    resampled; never-converged seeds as inf, an IQM or bound that is not reached as None).
    ``ratios``: one row per combination, ordered pair of learners and key: the median over scenarios
    of the ratio of the two learners' censored medians, with its bootstrap interval over scenarios;
    a scenario where neither median is reached has no ratio and is counted in ``left_out``.
    With ``intervals`` False only the estimates are computed (the bounds are None).
    """
    groups: dict[str, dict[str, Any]] = {}
    for cell in cells:
        summary = summaries.get(cell.id)
        if summary is None:
            continue
        group = groups.setdefault(jsonfile.dumps(cell.changes), {"changes": dict(cell.changes), "by": {}})
        group["by"].setdefault(cell.algo, {})[cell.scenario] = summary
    learners, ratio_rows = [], []
    for group in groups.values():
        for algo in algos:
            by_scenario = group["by"].get(algo)
            if not by_scenario:
                continue
            seeds = optimal = 0
            flags = []  # per scenario whose optimum is known: each seed optimal or not
            for summary in by_scenario.values():
                satisfied, good = _count(summary)
                seeds += len(summary.get("seeds", []))
                optimal += good or 0
                mine = _optimal_flags(summary)
                if mine:
                    flags.append(mine)
            share = statistics.share_interval(flags) if intervals and flags else None
            verdicts = [_aligned(summary) for summary in by_scenario.values()]
            row: dict[str, Any] = {**group["changes"], "algo": algo, "scenarios": len(by_scenario), "seeds": seeds,
                                   "scenarios_aligned": sum(v is True for v in verdicts),
                                   "scenarios_checked": sum(v is not None for v in verdicts),
                                   "seeds_optimal": optimal, "share_optimal": optimal / seeds if seeds else None,
                                   "share_optimal_low": None if share is None else share.low,
                                   "share_optimal_high": None if share is None else share.high}
            for key in POOLED_KEYS:
                lists = [summary[key] for summary in by_scenario.values() if _per_seed(summary.get(key), len(
                    summary.get("seeds", []))) and summary[key]]
                estimate = _pooled_iqm(lists, intervals)
                row.update({f"{key}_iqm": estimate[0], f"{key}_iqm_low": estimate[1],
                            f"{key}_iqm_high": estimate[2]})
            learners.append(row)
        present = [a for a in algos if group["by"].get(a)]
        for i, a in enumerate(present):
            for b in present[i + 1:]:
                shared = [s for s in group["by"][a] if s in group["by"][b]]
                for key in POOLED_KEYS:
                    values = []
                    for scenario in shared:
                        first, second = group["by"][a][scenario].get(key), group["by"][b][scenario].get(key)
                        if isinstance(first, list) and isinstance(second, list) and first and second:
                            ratio = statistics.ratio_of_medians(first, second)
                            if ratio is not None:
                                values.append(ratio)
                    entry: dict[str, Any] = {**group["changes"], "numerator": a, "denominator": b, "key": key,
                                             "scenarios": len(values), "left_out": len(shared) - len(values),
                                             "median": None, "low": None, "high": None}
                    if values:
                        if intervals:
                            interval = statistics.median_interval(values).to_dict()
                            entry.update(median=interval["value"], low=interval["low"], high=interval["high"])
                        else:
                            entry["median"] = _finite(statistics.median_interval(values, resamples=1).value)
                    ratio_rows.append(entry)
    return {"learners": learners, "ratios": ratio_rows}


def _pooled_iqm(lists: list[list[Any]], intervals: bool) -> tuple[float | None, float | None, float | None]:
    if not lists:
        return None, None, None
    if not intervals:
        return _finite(statistics.iqm([v for values in lists for v in values])), None, None
    interval = statistics.iqm_interval(lists).to_dict()
    return interval["value"], interval["low"], interval["high"]


def _cell_text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, str | int):
        return str(value)
    return jsonfile.dumps(value, sort_keys=True)


def write_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    """``results.csv``: the union of the rows' columns in order of first appearance; empty = none."""
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell_text(row.get(column)) for column in columns])
    return out.getvalue()


def results_document(source: str, cells: Sequence[Cell], rows: Sequence[Mapping[str, Any]],
                     summaries: Mapping[str, Mapping[str, Any]], ratio_rows: Sequence[Mapping[str, Any]],
                     grid_keys: Sequence[str], total: int,
                     across: Mapping[str, list[dict[str, Any]]] | None = None) -> dict[str, Any]:
    """``results.json``: the rows, each cell's per-seed convergence lists, the ratios, and :func:`pooled`."""
    per_seed = {}
    for cell in cells:
        summary = summaries.get(cell.id)
        if summary is not None:
            flat = _flatten(summary)
            per_seed[cell.id] = {"seeds": summary.get("seeds"), "greedy_makespan": summary.get("greedy_makespan"),
                                 **{key: flat[key] for key in convergence_keys(summary)}}
    return {"format": "tlkit-sweep-results", "version": 1, "sweep": source, "grid": list(grid_keys),
            "cells_total": total, "cells_complete": len(rows), "cells": list(rows), "per_seed": per_seed,
            "ratios": list(ratio_rows), "across_scenarios": across or {"learners": [], "ratios": []}}
