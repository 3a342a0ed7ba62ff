"""A training run end to end: train, analyse, and write the run directory.

Layout of ``RUNDIR`` (built in a hidden sibling folder and moved into place whole when every file
is written, so a reader finds the complete directory or none):

==================  ==================================================================
``summary.json``    what the run shows (algo, scenario, table entries, optimal and greedy
                    makespans, episodes and steps to satisfaction / optimality under both
                    convergence rules, the settings, the reward-alignment check, ...)
``policy.npz``      the tables of every seed (``tables``, ``seeds``); ``allow_pickle=False``
``policy.json``     the policy's metadata (scenario, automaton hash, seeds, hyper-parameters, versions)
``fsa.json``        the automaton of the spec (``tlkit-fsa`` file)
``scenario.json``   the scenario, in its TOML structure
``history.npz``     per seed and episode: ``episode_rewards``, ``episode_steps``, ``greedy_makespan``
``curves.csv``      per episode: median / quartiles over seeds of each reward curve, share satisfied / optimal
``curves.svg``      the learning curves (paper Figs. 5, 6)
``trajectory.svg``  the greedy trajectory of the first seed on the grid (Figs. 3b, 3c), or its states by step
==================  ==================================================================

The JSON files are strict JSON (:mod:`tlkit.jsonfile`): a number that is not finite is
written as ``null``, never as ``NaN`` or ``Infinity``.
"""

from __future__ import annotations

import csv
import io
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import automata
from learners.analysis import figures
from learners.analysis.alignment import alignment_for, greedy_satisfaction
from learners.analysis.convergence import DEFAULT_CONVERGENCE_K, run_metrics
from learners.analysis.optimum import known_optimum
from learners.analysis.rollout import automaton_trajectory, greedy_rollout
from learners.analysis.statistics import curve_bands
from learners.model.game import make_game
from learners.model.policy import Policy, save_policy, versions
from learners.model.scenario import Scenario
from learners.qlearning.centralized import CentralizedQ
from learners.qlearning.semi import SemiDecentralizedQ
from learners.qlearning.training import TrainingResult
from tlkit import jsonfile
from tlkit.files import atomic_write, staged_directory, write_npz
from tlkit.interrupts import caused_by_interrupt  # re-exported: callers of train_run use it

__all__ = ["train_run", "write_run", "summarize", "with_design", "caused_by_interrupt", "LEARNERS"]

LEARNERS = {"centralized": CentralizedQ, "semi": SemiDecentralizedQ}


def train_run(scenario: Scenario, algo: str, out_dir: str | Path, *, seeds: Sequence[int] | None = None,
              episodes: int | None = None, memory_budget: int | None = None, progress: Any = None,
              interruptible: bool = True, convergence_k: int = DEFAULT_CONVERGENCE_K,
              force: bool = False, full: bool = False) -> dict[str, Any]:
    """Train ``algo`` on ``scenario`` and write the run directory ``out_dir``; return the summary.

    Before training starts, the memory budget is checked (the tables, the per-episode history
    and the model) and an existing non-empty ``out_dir`` is refused unless ``force``. The
    directory is built aside and moved into place in one step when every file is written
    (:func:`tlkit.files.staged_directory`); with ``force`` it replaces the old one whole.

    With ``interruptible``, Ctrl-C stops training between chunks and the directory is written
    with what was learned so far (``summary["interrupted"]`` is then true). Ctrl-C after the
    training loop, while the files are written, abandons the run: ``KeyboardInterrupt`` is
    raised and ``out_dir`` is left as it was (absent, or the old directory untouched), never
    a directory without ``policy.npz``. ``convergence_k`` is the K of the K-rule
    (:func:`learners.analysis.convergence.run_metrics`).

    Each seed stops once its greedy policy has been optimal (the optimum known, :func:`known_optimum`), else
    satisfying with an unchanged makespan, for the settled window in a row (or once no later episode learns,
    ``summary["learning_until"]``: its tables are final), unless ``full`` or the
    scenario's ``[learning] stop = "never"``
    (:meth:`~learners.model.settings.Hyperparameters.command_stop`). A stopped seed's tables are frozen at that
    optimum, so its later checks all succeed: where a seed trained on would have drifted off it again, its
    figures under the settled-window rule are earlier than a full run's; the K-rule's are the same. The curves
    end where the last seed stopped (``summary["stopped_after"]``).

    Raises:
        BudgetExceededError: the tables and the history would exceed the memory budget.
        OutputExistsError: ``out_dir`` exists and is not empty, and ``force`` is false.
    """
    if episodes is not None:
        scenario = scenario.with_changes(episodes=int(episodes))
    learner = LEARNERS[algo](make_game(scenario, memory_budget=memory_budget), memory_budget=memory_budget)
    learner.check_budget(len(scenario.seeds if seeds is None else seeds))  # before a billion seeds are listed
    if seeds is not None:
        scenario = scenario.with_changes(seeds=seeds)
    stop = learner.hyperparameters.command_stop(full)
    optimum = known_optimum(learner.product)
    with staged_directory(out_dir, force=force) as stage:
        bar = progress(learner.hyperparameters.episodes, f"train {algo} ({len(scenario.seeds)} seeds)") \
            if callable(progress) else None
        if bar is not None:
            with bar:
                result = learner.train(scenario.seeds, progress=bar, interruptible=interruptible, stop=stop,
                                       optimum=optimum[0])
        else:
            result = learner.train(scenario.seeds, interruptible=interruptible, stop=stop, optimum=optimum[0])
        summary = write_run(result, stage, convergence_k=convergence_k, optimum=optimum)
    return summary


def with_design(scenario: Scenario, *, mode: str | None = None, step_cost: float | None = None,
                shaping: str | None = None, crm: bool | None = None) -> Scenario:
    """``scenario`` with another reward design or CRM setting (None keeps the scenario's).

    A ``mode`` is a whole design: the scenario's step cost and shaping are dropped (0, none)
    unless given too, as ``tlkit train --reward`` does.

    Raises:
        ScenarioError: a value the reward settings refuse; the message starts with the field
            (``mode``, ``step_cost``, ``shaping``).
    """
    from dataclasses import replace

    reward: dict[str, Any] = {k: v for k, v in (("step_cost", step_cost), ("shaping", shaping)) if v is not None}
    if mode is not None:
        reward = {"mode": mode, "step_cost": 0.0, "shaping": "none", **reward}
    if reward:
        scenario = scenario.with_changes(reward=replace(scenario.reward, **reward))
    if crm is not None:
        scenario = scenario.with_changes(crm=crm)
    return scenario


def summarize(result: TrainingResult, optimal: int | None, trajectory: str,
              convergence_k: int = DEFAULT_CONVERGENCE_K) -> dict[str, Any]:
    """The summary of a run (the keys of ``summary.json``)."""
    scenario = result.product.game.scenario
    metrics = run_metrics(result, optimal, convergence_k)
    greedy = metrics["greedy_makespan"]
    with_slip = greedy_satisfaction(result.product, [Policy.from_result(result, i) for i in range(len(result.seeds))])
    return {
        "format": "tlkit-run-summary", "version": 1, "algo": result.algo, "scenario": scenario.name,
        "spec": scenario.spec, "fsa_hash": result.product.fsa.content_hash, "table_entries": result.table_entries,
        "optimal_makespan": optimal, "seeds": list(result.seeds), **metrics,
        "share_satisfied": _share(greedy, lambda g: g is not None),
        "share_optimal": _share(greedy, lambda g: optimal is not None and g == optimal),
        "greedy_satisfaction_probability": None if with_slip is None else with_slip[0],
        "max_satisfaction_probability": None if with_slip is None else with_slip[1],
        "episodes": result.episodes, "episodes_planned": result.episodes_planned,
        "interrupted": result.interrupted, "env_steps": result.env_steps,
        "stop": "never" if result.stop_target is None else "converged",
        "stopped_after": list(result.stopped_after) if result.stopped_after else [None] * len(result.seeds),
        **_learning_until(result),
        **({"kept_after": list(result.kept_after)} if result.kept_after else {}),
        "env_steps_per_seed": [int(x) for x in result.episode_steps.sum(axis=1)],
        "env_steps_per_second": round(result.env_steps_per_second, 1), "train_seconds": round(result.seconds, 3),
        "automaton_trajectory": trajectory,
        "alignment": alignment_for(result.product, result.hyperparameters.gamma).to_dict(), "hyperparameters": result.hyperparameters.to_dict(),
        "epsilon_schedule": result.hyperparameters.epsilon_text(), "reward": scenario.reward.to_dict(),
        "versions": versions(),
    }


def _learning_until(result: TrainingResult) -> dict[str, int]:
    """``learning_until``, when a seed's training stops where no later episode learns (a schedule of alpha at 0,
    :meth:`~learners.model.settings.Hyperparameters.learning_until`); nothing otherwise."""
    until = result.hyperparameters.learning_until(result.episodes_planned)
    return {"learning_until": until} if result.stop_target is not None and until >= 0 else {}


def _share(values: list, keep) -> float:
    return sum(1 for v in values if keep(v)) / len(values) if values else 0.0


def write_run(result: TrainingResult, folder: Path, *, convergence_k: int = DEFAULT_CONVERGENCE_K,
              optimum: tuple[int | None, str | None] | None = None) -> dict[str, Any]:
    """Write every file of the run directory for ``result``; return the summary. ``optimum``: the optimal
    makespan and its method (:func:`known_optimum`), if already found."""
    began = time.perf_counter()
    product = result.product
    scenario = product.game.scenario
    optimal, method = known_optimum(product) if optimum is None else optimum
    rollout = greedy_rollout(result.policy(0), product)
    trajectory = automaton_trajectory(product, rollout)

    labels = list(scenario.agent_names) if result.algo == "semi" else ["global"]
    window = max(1, result.episodes // 100)
    bands = curve_bands(result.episode_rewards, window)
    figures.save_figure(figures.draw_learning_curves(
        bands, labels, title=f"{scenario.name}: {result.algo} Q-learning, {len(result.seeds)} seeds "
                             f"(moving average over {window})"), folder / "curves.svg")
    figures.save_figure(figures.draw_rollout(
        product.team.layout, rollout.cells, agent_names=scenario.agent_names,
        title=f"greedy policy, seed {result.seeds[0]}: {trajectory}"), folder / "trajectory.svg")
    automata.save(product.fsa, folder / "fsa.json")
    atomic_write(folder / "scenario.json", jsonfile.dumps(scenario.to_dict(), indent=2, sort_keys=True) + "\n")
    save_policy(result, folder / "policy.npz")
    _write_history(result, folder / "history.npz")
    _write_curves(result, bands, labels, optimal, folder / "curves.csv")
    summary = summarize(result, optimal, trajectory, convergence_k)
    summary["optimal_method"] = method
    summary["write_seconds"] = round(time.perf_counter() - began, 3)
    atomic_write(folder / "summary.json", jsonfile.dumps(summary, indent=2) + "\n")
    return summary


def _write_history(result: TrainingResult, path: Path) -> None:
    write_npz(path, seeds=np.asarray(result.seeds, dtype=np.int64), episode_rewards=result.episode_rewards,
              episode_steps=result.episode_steps, greedy_makespan=result.greedy_makespan)


def _write_curves(result: TrainingResult, bands: np.ndarray, labels: list[str], optimal: int | None,
                  path: Path) -> None:
    greedy = result.greedy_makespan
    satisfied = (greedy >= 0).mean(axis=0) if greedy.size else np.zeros(0)
    best = (greedy == optimal).mean(axis=0) if greedy.size and optimal is not None else np.zeros(greedy.shape[1])
    steps = np.median(np.cumsum(result.episode_steps, axis=1), axis=0) if greedy.size else np.zeros(0)
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["episode", "env_steps_median"] + [f"{label}_{stat}" for label in labels
                                                       for stat in ("median", "q25", "q75")]
                    + ["share_satisfied", "share_optimal"])
    # one row per episode of the file being written, each a single %-format of its numbers (none holds a
    # comma or a quote, so this is what csv.writer would write, in a third of the time)
    n = result.episodes
    columns = [np.arange(1, n + 1), steps[:n]] + [bands[b, :n, k] for k in range(len(labels)) for b in range(3)]
    row = ",".join(["%d", "%.1f"] + ["%.6g"] * (3 * len(labels)) + ["%.4g", "%.4g"])
    rows = zip(*(c.tolist() for c in columns + [satisfied[:n], best[:n]]), strict=True)
    out.writelines(row % values + "\n" for values in rows)
    atomic_write(path, out.getvalue())
