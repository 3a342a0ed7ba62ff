"""Hyper-parameter search: Optuna picks each trial's settings, the sweep's executor trains its cells.

A ``[search]`` table (:class:`~learners.runs.sweep.sweepfile.Search`) replaces the grid: each trial
is one combination of the searched settings, suggested by Optuna's TPE sampler, and trains the
cells of that combination (every scenario x learner, the sweep's seeds and episodes) on the same
backend, through the same scheduling loop and store as a grid's cells
(:func:`~learners.runs.sweep.schedule.run_cells`, :class:`~learners.runs.sweep.store.Store`). A
trial's scenarios run in batches (as many as the workers can take at once); after each batch the
objective over the scenarios done so far is reported to Optuna as the trial's curve (step = scenarios
done), and the median pruner stops a trial whose curve is worse than the median of earlier trials at
the same step. Objectives are computed by :func:`learners.runs.sweep.results.pooled`, the rule every
study's report uses.

The study lives in ``DIR/search.db`` (SQLite, Optuna's RDB storage). Running the same command
again continues it: trials finished (complete or pruned) count towards ``trials``, a trial that
was running when the sweep stopped is marked failed and its settings are tried again first, and
its cells already complete are found again by id and not retrained. A search file changed in any
setting other than ``trials`` is refused on the stored study.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from learners.runs.sweep import results as tables
from learners.runs.sweep.cells import Cell, expand
from learners.runs.sweep.schedule import run_cells
from learners.runs.sweep.sweepfile import Param, Search, Sweep
from tlkit import jsonfile
from tlkit.errors import DependencyNotInstalled, SweepError
from tlkit.files import atomic_write

__all__ = ["STUDY_FILE", "STUDY_NAME", "REFUSED", "objective_value", "trial_cells", "run_search", "SearchState",
           "trial_rows"]

#: The study's storage inside the sweep folder, and the study's name in it.
STUDY_FILE = "search.db"
STUDY_NAME = "tlkit-search"


def _optuna() -> Any:
    try:
        import optuna
    except ImportError as error:
        raise DependencyNotInstalled("a [search] table needs Optuna: pip install 'tlkit[optuna]'") from error
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def objective_value(search: Search, algos: Sequence[str], cells: Sequence[Cell],
                    summaries: Mapping[str, Mapping[str, Any]], *, intervals: bool = False) -> float:
    """The search's objective over the complete cells of one combination (inf: not reached, for a minimum).

    Example:
        >>> from learners.runs.sweep.sweepfile import Param, Search
        >>> search = Search(trials=1, objective="optimal_share", direction="maximize", space=(Param("x", 0, 1),))
        >>> objective_value(search, ["semi"], [], {})
        0.0
    """
    pooled = tables.pooled(cells, summaries, algos, intervals=intervals)
    if search.objective == "optimal_share":
        rows = [r for r in pooled["learners"] if search.algo is None or r["algo"] == search.algo]
        seeds = sum(r["seeds"] for r in rows)
        return sum(r["seeds_optimal"] for r in rows) / seeds if seeds else 0.0
    if search.objective.startswith("steps_to"):
        rows = [r for r in pooled["learners"] if r["algo"] == search.algo]
        value = rows[0][f"{search.objective}_iqm"] if rows else None
    else:
        key = "steps_to_optimal" + ("_k" if search.objective.endswith("_k") else "")
        rows = [r for r in pooled["ratios"] if r["key"] == key and r["numerator"] == algos[0]]
        value = rows[0]["median"] if rows else None
    return math.inf if value is None else float(value)


def trial_cells(sweep: Sweep, params: Mapping[str, Any]) -> list[Cell]:
    """The cells of one trial: the sweep with the trial's settings as a one-value grid."""
    grid = tuple((p.key, (p.decode(params[p.key]),)) for p in sweep.search.space) if sweep.search else ()
    return expand(replace(sweep, grid=grid, search=None))


def _suggest(trial: Any, param: Param) -> Any:
    if param.choices is not None:
        return param.decode(trial.suggest_categorical(param.key, [param.encode(c) for c in param.choices]))
    assert param.low is not None and param.high is not None  # a range, checked on parsing
    if param.integer:
        return trial.suggest_int(param.key, int(param.low), int(param.high), step=param.step or 1, log=param.log)
    return trial.suggest_float(param.key, float(param.low), float(param.high), log=param.log)


@dataclass
class SearchState:
    """What a search did: the study, the cells of its trials (in order) and the trials this run finished."""

    study: Any
    cells: list[Cell]
    finished: int
    interrupted: bool = False


def _settings_json(sweep: Sweep) -> str:
    assert sweep.search is not None
    described = sweep.search.to_dict()
    del described["trials"]  # more trials continue the same study
    described.update(scenarios=list(sweep.scenarios), algos=list(sweep.algos),
                     seeds=list(sweep.seeds) if sweep.seeds is not None else None, episodes=sweep.episodes)
    return jsonfile.dumps(described, sort_keys=True)


def open_study(sweep: Sweep, folder: Path) -> Any:
    """Create the study in ``folder``, or load the one stored there (refused if made by another search)."""
    optuna = _optuna()
    search = sweep.search
    assert search is not None
    storage = optuna.storages.RDBStorage(f"sqlite:///{(folder / STUDY_FILE).resolve()}")
    sampler = optuna.samplers.TPESampler(seed=search.seed, n_startup_trials=search.startup_trials)
    # a trial's step is the number of scenarios it has reported on: pruning starts past warmup_scenarios
    pruner = optuna.pruners.MedianPruner(n_startup_trials=search.startup_trials, n_warmup_steps=search.warmup_scenarios)
    study = optuna.create_study(storage=storage, study_name=STUDY_NAME, sampler=sampler, pruner=pruner,
                                direction=search.direction, load_if_exists=True)
    mine = _settings_json(sweep)
    stored = study.user_attrs.get("search")
    if stored is None:
        study.set_user_attr("search", mine)
    elif stored != mine:
        raise SweepError(f"{sweep.source}: {folder / STUDY_FILE} holds a study of another search (only "
                         f"search.trials may change between runs); use another -o folder")
    states = optuna.trial.TrialState
    for trial in study.get_trials(deepcopy=False, states=(states.RUNNING,)):  # stopped mid-trial: try it again
        if REFUSED in trial.user_attrs:
            continue
        storage.set_trial_state_values(trial._trial_id, state=states.FAIL)
        study.enqueue_trial(trial.params, skip_if_exists=False)
    return study


#: The user attribute of a trial whose settings the scenario refused (it failed, and counts as finished).
REFUSED = "refused"


def finished_trials(study: Any) -> list[Any]:
    """Trials that count towards ``trials``: complete, pruned, or refused by the scenario (a combination of
    settings it does not take, e.g. an initial value with the optimistic update)."""
    states = _optuna().trial.TrialState
    return [t for t in study.get_trials(deepcopy=False)
            if t.state in (states.COMPLETE, states.PRUNED) or (t.state == states.FAIL and REFUSED in t.user_attrs)]


def all_trial_cells(sweep: Sweep, study: Any) -> list[Cell]:
    """The cells of every trial of the study that has settings (in trial order, each cell once)."""
    assert sweep.search is not None
    out: dict[str, Cell] = {}
    for trial in study.get_trials(deepcopy=False):
        if all(p.key in trial.params for p in sweep.search.space) and REFUSED not in trial.user_attrs:
            for cell in trial_cells(sweep, trial.params):
                out.setdefault(cell.id, cell)
    return list(out.values())


def _batches(cells: list[Cell], workers: int, n_algos: int) -> list[list[Cell]]:
    """The trial's cells in batches of whole scenarios, as many scenarios as the workers can take at once."""
    by_scenario: dict[str, list[Cell]] = {}
    for cell in cells:
        by_scenario.setdefault(cell.scenario, []).append(cell)
    groups = list(by_scenario.values())
    size = max(1, math.ceil(workers / max(1, n_algos)))
    return [[c for group in groups[i:i + size] for c in group] for i in range(0, len(groups), size)]


def check_space(sweep: Sweep) -> None:
    """Refuse, before anything runs, a range end or choice the (first) scenario refuses (the error names it)."""
    assert sweep.search is not None
    fixed = tuple((p.key, tuple(p.choices)) for p in sweep.search.space  # as expand's check, beside one "defaults"
                  if p.key == "defaults" and p.choices is not None and len(p.choices) == 1)
    for param in sweep.search.space:
        values = param.choices if param.choices is not None else (param.low, param.high)
        grid = tuple(entry for entry in fixed if entry[0] != param.key) + ((param.key, tuple(values)),)
        expand(replace(sweep, scenarios=sweep.scenarios[:1], algos=sweep.algos[:1], grid=grid, search=None))


def run_search(sweep: Sweep, folder: Path, *, study: Any, runner: Any, store: Any,
               on_done: Callable[[Cell, Any], None], summaries: Mapping[str, Mapping[str, Any]],
               workers: int, cells: list[Cell]) -> SearchState:
    """Ask, train and tell trials until ``search.trials`` are finished; Ctrl-C leaves the trial to run again.

    ``runner`` is the backend; ``summaries`` the complete cells' summaries (kept up to date by
    ``on_done``, which also stores each cell); the cells complete in ``store`` are not trained again.
    """
    optuna = _optuna()
    search = sweep.search
    assert search is not None
    state = SearchState(study, cells, 0)
    while len(finished_trials(study)) < search.trials:
        trial = study.ask()
        params = {p.key: _suggest(trial, p) for p in search.space}
        try:
            mine = trial_cells(sweep, params)
        except SweepError as error:  # a combination the scenario refuses: the trial fails, the search goes on
            trial.set_user_attr(REFUSED, str(error).split(": ", 1)[-1])
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            state.finished += 1
            continue
        known = {c.id for c in state.cells}
        state.cells.extend(c for c in mine if c.id not in known)
        done_cells: list[Cell] = []
        pruned = False
        try:
            for batch in _batches(mine, workers, len(sweep.algos)):
                todo = [c for c in batch if c.id not in summaries]
                if todo:
                    run_cells(runner, todo, on_done, seeds_per_task=sweep.seeds_per_task)
                done_cells += batch
                trial.report(objective_value(search, sweep.algos, done_cells, summaries),
                             len({c.scenario for c in done_cells}))
                if trial.should_prune():
                    pruned = True
                    break
        except KeyboardInterrupt:
            study.tell(trial, state=optuna.trial.TrialState.FAIL)
            study.enqueue_trial({p.key: p.encode(params[p.key]) for p in search.space}, skip_if_exists=False)
            state.interrupted = True
            return state
        if pruned:
            study.tell(trial, state=optuna.trial.TrialState.PRUNED)
        else:
            study.tell(trial, objective_value(search, sweep.algos, mine, summaries))
        state.finished += 1
    return state


def trial_rows(sweep: Sweep, study: Any) -> list[dict[str, Any]]:
    """One row per trial with settings: number, state, value, settings, and the scenarios it reported on."""
    assert sweep.search is not None
    rows = []
    for trial in study.get_trials(deepcopy=False):
        if not all(p.key in trial.params for p in sweep.search.space):
            continue
        state = "refused" if REFUSED in trial.user_attrs else trial.state.name.lower()
        row: dict[str, Any] = {"trial": trial.number, "state": state,
                               "value": None if trial.value is None or not math.isfinite(trial.value)
                               else trial.value}
        row.update({p.key: p.decode(trial.params[p.key]) for p in sweep.search.space})
        steps = sorted(trial.intermediate_values)
        row["scenarios_done"] = steps[-1] if steps else 0
        if REFUSED in trial.user_attrs:
            row["refused"] = trial.user_attrs[REFUSED]
        rows.append(row)
    return rows


def _text(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return value if isinstance(value, str) else jsonfile.dumps(value)


def write_search(folder: Path, sweep: Sweep, study: Any, cells: Sequence[Cell],
                 summaries: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """``search.csv``, ``search.json`` and ``search.md``: every trial, the best one and its results across scenarios."""
    from learners.runs.sweep.report import pooled_tables

    search = sweep.search
    assert search is not None
    rows = trial_rows(sweep, study)
    complete = [t for t in study.get_trials(deepcopy=False) if t.state.name == "COMPLETE"]
    best = None
    if complete:
        pick = min if search.direction == "minimize" else max
        best_trial = pick(complete, key=lambda t: (t.value, -t.number) if search.direction == "maximize"
                          else (t.value, t.number))
        chosen = trial_cells(sweep, best_trial.params)
        best = {"trial": best_trial.number, "value": None if not math.isfinite(best_trial.value) else best_trial.value,
                "params": {p.key: p.decode(best_trial.params[p.key]) for p in search.space},
                "across_scenarios": tables.pooled(chosen, summaries, sweep.algos)}
    document = {"format": "tlkit-search", "version": 1, "sweep": sweep.source, "search": search.to_dict(),
                "study": STUDY_FILE, "trials": rows, "best": best}
    atomic_write(folder / "search.json", jsonfile.dumps(document, indent=1) + "\n")
    atomic_write(folder / "search.csv", tables.write_csv(rows))
    keys = [p.key for p in search.space]
    head = ["trial", "state", search.objective, *keys, "scenarios done"]
    lines = [f"# Search: {Path(sweep.source).name}", "",
             f"{len(rows)} trial(s) ({sum(r['state'] == 'complete' for r in rows)} complete, "
             f"{sum(r['state'] == 'pruned' for r in rows)} pruned) of {search.trials}; objective: "
             f"{search.direction} {search.objective}" + (f" of {search.algo}" if search.algo else "")
             + f" over {len(sweep.scenarios)} scenario(s); TPE sampler (seed {search.seed}), median pruner on "
             f"each trial's objective as its scenarios complete. The study is `{STUDY_FILE}`: run the same "
             f"command again to continue it.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append("| " + " | ".join(_text(r.get(k)) for k in ("trial", "state", "value", *keys,
                                                                    "scenarios_done")) + " |")
    if best is not None:
        lines += ["", f"## Best: trial {best['trial']}", "",
                  ", ".join(f"`{k} = {_text(v)}`" for k, v in best["params"].items()), "",
                  *pooled_tables(best["across_scenarios"], []), ""]
    atomic_write(folder / "search.md", "\n".join(lines) + "\n")
    return document
