"""The sweep file: which scenarios, learners, seeds and grid of scenario settings a study covers.

A sweep file is TOML, validated in full like a scenario file; every
:class:`~tlkit.errors.SweepError` names the key at fault::

    [sweep]
    scenarios = ["paper", "paper-slip"]          # built-in names or scenario TOML paths
    algos = ["semi", "centralized"]
    seeds = 20                                   # a count (0..N-1) or a list
    episodes = 6000                              # optional: overrides every scenario's
    seeds_per_task = 5                           # optional: split each cell's seeds into tasks
    verify = { episodes = 5000, exact = true }   # optional: verify every trained cell

    [grid]                                       # dotted scenario keys -> the values to try
    "reward.mode" = ["sparse", "dense"]
    "learning.alpha" = [0.1, 0.5]

Each ``[grid]`` key is a dotted path into the scenario file's structure (``reward.mode``,
``learning.epsilon.end``, ``learning.semi.alpha``, ``grid.slip``); the study covers the cross
product of the lists, at most :data:`MAX_CELLS` cells. Scenario paths are relative to the sweep
file; a folder stands for every ``*.toml`` scenario in it (a set of layouts), in name order.

Instead of a grid, a ``[search]`` table asks Optuna for the settings to try
(:mod:`learners.runs.sweep.search`)::

    [search]
    trials = 20                                  # trials to finish (complete or pruned)
    objective = "ratio"                          # see OBJECTIVES
    direction = "minimize"                       # optional: the objective's natural one
    algo = "semi"                                # the learner of a steps_to_* objective
    seed = 0                                     # the TPE sampler's seed
    startup_trials = 5                           # random trials before TPE, and before pruning
    warmup_scenarios = 0                         # scenarios a trial completes before it can be pruned

    [search.space]                               # dotted scenario keys -> a range or choices
    "learning.alpha" = { low = 0.05, high = 1.0, log = true }
    "learning.epsilon.decay_episodes" = { low = 100, high = 2000, step = 100 }   # integers
    "learning.crm" = { choices = [false, true] }

Example:
    >>> sweep = parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["semi"], "seeds": 2},
    ...                      "grid": {"reward.mode": ["sparse", "dense"]}})
    >>> sweep.seeds, sweep.grid
    (range(0, 2), (('reward.mode', ('sparse', 'dense')),))
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from learners.model.scenario import builtin_names
from learners.model.tomlcheck import Table, check_keys, integer, number
from tlkit.errors import ScenarioError, SweepError
from verify.stats import DEFAULT_EPSILON, okamoto_sample_size

__all__ = ["Sweep", "VerifySettings", "Search", "Param", "load_sweep", "parse_sweep", "ALGOS", "OBJECTIVES",
           "MAX_CELLS"]

#: The learners a sweep can train.
ALGOS = ("centralized", "semi")

_SWEEP_KEYS = ("scenarios", "algos", "seeds", "episodes", "seeds_per_task", "verify")
_VERIFY_KEYS = ("episodes", "exact", "confidence", "min_probability", "seed")
#: The most cells a sweep may have: more is refused before any scenario is parsed.
MAX_CELLS = 100_000
#: What a search optimizes, and its natural direction. ``optimal_share``: the share of (layout, seed,
#: learner) whose final greedy policy is optimal; ``steps_to_optimal[_k]``: the interquartile mean over
#: (layout, seed) of ``algo``'s env steps to optimality (stable / K-rule; never-converged seeds as inf);
#: ``ratio[_k]``: the median over layouts of the ratio of the two learners' median env steps to
#: optimality (the first in ``algos`` over the second).
OBJECTIVES = {"optimal_share": "maximize", "steps_to_optimal": "minimize", "steps_to_optimal_k": "minimize",
              "ratio": "minimize", "ratio_k": "minimize"}
_SEARCH_KEYS = ("trials", "objective", "direction", "algo", "seed", "startup_trials", "warmup_scenarios", "space")
#: Scenario keys the grid may change (seeds belong to ``[sweep]``; names identify the scenario).
_GRID_TOP = ("defaults", "grid", "sites", "spec", "reward", "learning", "description")


@dataclass(frozen=True, slots=True)
class VerifySettings:
    """How each trained cell is verified (the options of ``tlkit verify`` of the same names).

    Attributes:
        episodes: rollouts per seed (None: ``tlkit verify``'s default, the Okamoto bound).
        exact: also the exact and optimal probability on the induced chain.
        confidence: level of the Clopper-Pearson interval.
        min_probability: the probability the spec must hold with (None: on every rollout).
        seed: seed of the rollouts.
    """

    episodes: int | None = None
    exact: bool = False
    confidence: float = 0.95
    min_probability: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.episodes is not None and self.episodes < 1:
            raise SweepError(f"sweep.verify.episodes: must be >= 1, found {self.episodes}")
        for name in ("confidence", "min_probability"):
            value = getattr(self, name)
            if value is not None and not 0.0 < value < 1.0:
                raise SweepError(f"sweep.verify.{name}: must be strictly between 0 and 1, found {value}")
        if self.min_probability is not None:
            from verify.stats import DEFAULT_INDIFFERENCE as d

            p = self.min_probability
            if not (p - d >= -1e-12 and p + d <= 1.0 + 1e-12):  # Wald's test compares p + d with p - d
                raise SweepError(f"sweep.verify.min_probability: must be within [{d:g}, {1 - d:g}] (the SPRT's "
                                 f"indifference region of {d:g} stays within [0, 1]), found {p:g}")

    def to_dict(self) -> dict[str, Any]:
        return {"episodes": self.episodes, "exact": self.exact, "confidence": self.confidence,
                "min_probability": self.min_probability, "seed": self.seed}

    def settings(self) -> Any:
        """The :class:`verify.Settings` of ``tlkit verify`` with these options (its other options at their defaults).

        Without ``episodes``, the Okamoto bound for half-width ``DEFAULT_EPSILON`` at this confidence,
        as ``tlkit verify`` computes it.
        """
        from verify.verifier import Settings

        episodes = self.episodes if self.episodes is not None else \
            okamoto_sample_size(DEFAULT_EPSILON, 1 - self.confidence)
        return Settings(episodes=episodes, confidence=self.confidence, min_probability=self.min_probability,
                        exact=self.exact)


@dataclass(frozen=True, slots=True)
class Param:
    """One searched setting: a float or integer range (``log``: sampled on a log scale) or choices.

    Attributes:
        key: the dotted scenario key.
        low, high: the range (None for choices); integers when both are integers.
        log: sample the range on a log scale.
        step: integer ranges only: the spacing of the values (None: 1).
        choices: the values to choose among (None for a range): numbers, strings, booleans, or tables of
            them (an epsilon schedule, say), which Optuna, whose choices are plain values, is given as their
            JSON text (:meth:`encode`, :meth:`decode`).
    """

    key: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    step: int | None = None
    choices: tuple[Any, ...] | None = None

    @property
    def integer(self) -> bool:
        return self.choices is None and all(isinstance(v, int) and not isinstance(v, bool)
                                            for v in (self.low, self.high))

    def encode(self, value: Any) -> Any:
        """``value`` as Optuna stores it: a table as its JSON text (sorted keys), anything else as it is."""
        return json.dumps(value, sort_keys=True) if isinstance(value, dict) else value

    def decode(self, value: Any) -> Any:
        """The choice that Optuna's ``value`` stands for (:meth:`encode`'s inverse); a decoded value as it is."""
        for choice in self.choices or ():
            if isinstance(choice, dict) and value == self.encode(choice):
                return choice
        return value

    def to_dict(self) -> dict[str, Any]:
        if self.choices is not None:
            return {"choices": list(self.choices)}
        out: dict[str, Any] = {"low": self.low, "high": self.high, "log": self.log}
        if self.step is not None:
            out["step"] = self.step
        return out


@dataclass(frozen=True, slots=True)
class Search:
    """A ``[search]`` table: what Optuna optimizes over the sweep's scenarios, learners and seeds.

    Attributes:
        trials: trials to finish (complete or pruned); a re-run continues the stored study up to it.
        objective: one of :data:`OBJECTIVES`.
        direction: ``minimize`` or ``maximize``.
        algo: the learner of a ``steps_to_*`` objective (None: every learner for ``optimal_share``).
        seed: the TPE sampler's seed.
        startup_trials: random trials before TPE starts, and trials before the median pruner prunes.
        warmup_scenarios: scenarios a trial reports on before the median pruner may stop it (its curve is
            over scenarios, and the first few of a set can be unlike the rest).
        space: the searched settings, in the file's order.
    """

    trials: int
    objective: str
    direction: str
    space: tuple[Param, ...]
    algo: str | None = None
    seed: int = 0
    startup_trials: int = 5
    warmup_scenarios: int = 0

    def to_dict(self) -> dict[str, Any]:
        out = {"trials": self.trials, "objective": self.objective, "direction": self.direction, "algo": self.algo,
               "seed": self.seed, "startup_trials": self.startup_trials,
               "space": {p.key: p.to_dict() for p in self.space}}
        if self.warmup_scenarios:  # absent when 0: a study stored before the key existed is still the same search
            out["warmup_scenarios"] = self.warmup_scenarios
        return out


@dataclass(frozen=True, slots=True)
class Sweep:
    """A validated sweep file (build one with :func:`load_sweep` or :func:`parse_sweep`).

    Attributes:
        scenarios: built-in names or resolved scenario file paths, in the file's order.
        algos: learners, in the file's order (ratios are taken between them in this order).
        seeds: the seeds of every cell, or None for each scenario's own.
        episodes: episodes per seed overriding the scenarios', or None.
        seeds_per_task: seeds trained by one task, or None to split by the number of workers.
        verify: verification of each cell, or None.
        grid: ``(dotted key, values)`` pairs; the cells cover their cross product.
        source: where the sweep came from.
        search: the ``[search]`` table, or None (a grid study).
    """

    scenarios: tuple[str, ...]
    algos: tuple[str, ...]
    seeds: Sequence[int] | None = None
    episodes: int | None = None
    seeds_per_task: int | None = None
    verify: VerifySettings | None = None
    grid: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    source: str = "<dict>"
    search: Search | None = None

    def __post_init__(self) -> None:
        if not self.scenarios:
            raise SweepError("sweep.scenarios: at least one scenario is needed")
        if not self.algos:
            raise SweepError("sweep.algos: at least one learner is needed")
        for algo in self.algos:
            if algo not in ALGOS:
                raise SweepError(f"sweep.algos: must be among {', '.join(ALGOS)}, found {algo!r}")

    @property
    def grid_keys(self) -> tuple[str, ...]:
        return tuple(key for key, _ in self.grid)

    def with_verify(self, verify: VerifySettings | None) -> Sweep:
        """A copy that verifies each cell with ``verify`` (None: no verification)."""
        from dataclasses import replace

        return replace(self, verify=verify)


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file.

    Raises:
        SweepError: unreadable file, bad TOML, or a key with a wrong value (the message names it).
    """
    path = Path(path)
    try:
        body = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise SweepError(f"{path}: cannot read the sweep file: {error}") from error
    try:
        data = tomllib.loads(body)
    except tomllib.TOMLDecodeError as error:
        raise SweepError(f"{path}: not valid TOML: {error}") from error
    return parse_sweep(data, source=str(path), base=path.parent)


def parse_sweep(data: Mapping[str, Any], *, source: str = "<dict>", base: Path | None = None) -> Sweep:
    """Validate a sweep given as a mapping (the parsed TOML); scenario paths resolve against ``base``.

    Raises:
        SweepError: the message starts with ``source`` and names the key at fault.
    """
    try:
        top = Table(data, "")
        check_keys(top, ("sweep", "grid", "search"), required=("sweep",))
        if "grid" in top and "search" in top:
            raise SweepError("search: a sweep has a [grid] or a [search] table, not both (found both)")
        table = top.table("sweep")
        check_keys(table, _SWEEP_KEYS, required=("scenarios", "algos"))
        grid = _grid(top.table("grid")) if "grid" in top else ()
        scenarios, algos = _scenarios(table, base), _names(table, "algos")
        cells = len(scenarios) * len(algos) * math.prod(len(values) for _, values in grid)
        if cells > MAX_CELLS:
            sizes = " x ".join(str(len(values)) for _, values in grid)
            raise SweepError(f"grid: {sizes} values over {len(scenarios)} scenario(s) and {len(algos)} learner(s) "
                             f"make {cells:,} cells; at most {MAX_CELLS:,} are allowed (use a [search] table)")
        search = _search(top.table("search"), algos) if "search" in top else None
        return Sweep(
            scenarios=scenarios, algos=algos, seeds=_seeds(table),
            episodes=integer(table, "episodes", low=1) if "episodes" in table else None,
            seeds_per_task=integer(table, "seeds_per_task", low=1) if "seeds_per_task" in table else None,
            verify=_verify(table.table("verify")) if "verify" in table else None,
            grid=grid, source=source, search=search,
        )
    except (ScenarioError, SweepError) as error:
        raise SweepError(f"{source}: {error}") from None


def _names(table: Table, key: str) -> tuple[str, ...]:
    value = table[key]
    if not (isinstance(value, list) and value and all(isinstance(v, str) and v for v in value)):
        raise SweepError(f"{table.path(key)}: a non-empty list of names is expected, found {value!r}")
    if len(set(value)) != len(value):
        raise SweepError(f"{table.path(key)}: each name must appear once, found {value!r}")
    return tuple(value)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _search(table: Table, algos: tuple[str, ...]) -> Search:
    check_keys(table, _SEARCH_KEYS, required=("trials", "objective", "space"))
    objective = table["objective"]
    if objective not in OBJECTIVES:
        raise SweepError(f"{table.path('objective')}: one of {', '.join(OBJECTIVES)} is expected, found {objective!r}")
    direction = table.data.get("direction", OBJECTIVES[objective])
    if direction not in ("minimize", "maximize"):
        raise SweepError(f"{table.path('direction')}: minimize or maximize is expected, found {direction!r}")
    algo = table.data.get("algo")
    if algo is not None and algo not in algos:
        raise SweepError(f"{table.path('algo')}: one of the sweep's learners ({', '.join(algos)}) is expected, "
                         f"found {algo!r}")
    if objective.startswith("steps_to") and algo is None:
        if len(algos) != 1:
            raise SweepError(f"{table.path('algo')}: missing (the learner whose steps {objective} counts, one of "
                             f"{', '.join(algos)})")
        algo = algos[0]
    if objective.startswith("ratio") and len(algos) != 2:
        raise SweepError(f"{table.path('objective')}: {objective} needs two learners in sweep.algos, found "
                         f"{len(algos)}")
    space = table.table("space")
    params = tuple(_param(Table(value, f'{space.prefix}."{key}"') if isinstance(value, Mapping) else value, key)
                   for key, value in _flatten_space(space.data))
    if not params:
        raise SweepError(f"{space.prefix}: at least one setting to search is needed, found none")
    return Search(trials=integer(table, "trials", low=1), objective=objective, direction=direction, space=params,
                  algo=algo, seed=integer(table, "seed", default=0, low=0),
                  startup_trials=integer(table, "startup_trials", default=5, low=0),
                  warmup_scenarios=integer(table, "warmup_scenarios", default=0, low=0))


def _flatten_space(data: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Dotted keys down to the tables that hold ``low``/``high`` or ``choices`` (TOML's unquoted keys nest)."""
    out = []
    for key, value in data.items():
        if isinstance(value, Mapping) and not ({"low", "high", "choices"} & set(value)):
            out += _flatten_space(value, f"{prefix}{key}.")
        else:
            out.append((prefix + key, value))
    return out


def _param(table: Any, key: str) -> Param:
    where = f'search.space."{key}"'
    parts = key.split(".")
    if not all(parts) or parts[0] not in _GRID_TOP:
        raise SweepError(f"{where}: a dotted scenario key starting with one of {', '.join(_GRID_TOP)} is "
                         f"expected, found {key!r}")
    if not isinstance(table, Table):
        raise SweepError(f"{where}: a table {{ low = .., high = .. }} or {{ choices = [..] }} is expected, "
                         f"found {table!r}")
    if "choices" in table:
        check_keys(table, ("choices",), required=())
        choices = table["choices"]
        if not (isinstance(choices, list) and choices):
            raise SweepError(f"{where}.choices: a non-empty list of values is expected, found {choices!r}")
        choices = [dict(c.items()) if isinstance(c, Table) else c for c in choices]
        scalars = [v for c in choices for v in (c.values() if isinstance(c, dict) else (c,))]
        if any(not isinstance(v, bool | int | float | str) for v in scalars) or any(isinstance(c, dict) and not c
                                                                                    for c in choices):
            raise SweepError(f"{where}.choices: numbers, strings, booleans or tables of them are expected, found "
                             f"{choices!r}")
        if any(isinstance(v, float) and not math.isfinite(v) for v in scalars):
            raise SweepError(f"{where}.choices: finite numbers are expected, found {choices!r}")
        if any(choices[i] == choices[j] and type(choices[i]) is type(choices[j])
               for i in range(len(choices)) for j in range(i)):
            raise SweepError(f"{where}.choices: each value must appear once, found {choices!r}")
        return Param(key, choices=tuple(choices))
    check_keys(table, ("low", "high", "log", "step"), required=("low", "high"))
    low, high = table["low"], table["high"]
    for name, value in (("low", low), ("high", high)):
        if not (_is_number(value) and math.isfinite(value)):
            raise SweepError(f"{where}.{name}: a finite number is expected, found {value!r}")
    if not low < high:
        raise SweepError(f"{where}: low must be below high, found low = {low!r}, high = {high!r}")
    log = table.data.get("log", False)
    if not isinstance(log, bool):
        raise SweepError(f"{where}.log: true or false is expected, found {log!r}")
    if log and low <= 0:
        raise SweepError(f"{where}.low: a log range needs low > 0, found {low!r}")
    step = None
    if "step" in table:
        step = table["step"]
        both = all(isinstance(v, int) and not isinstance(v, bool) for v in (low, high))
        if not (both and isinstance(step, int) and not isinstance(step, bool) and step >= 1):
            raise SweepError(f"{where}.step: an integer >= 1 on an integer range is expected, found {step!r}")
        if log and step != 1:
            raise SweepError(f"{where}.step: a log range takes no step, found {step!r}")
    return Param(key, low=low, high=high, log=log, step=step)


def _scenarios(table: Table, base: Path | None) -> tuple[str, ...]:
    builtin = builtin_names()
    out = []
    for name in _names(table, "scenarios"):
        path = Path(name) if base is None or Path(name).is_absolute() else base / name
        if path.is_file():
            out.append(str(path.resolve()))
        elif path.is_dir():
            found = sorted(path.glob("*.toml"))
            if not found:
                raise SweepError(f"sweep.scenarios: the folder {str(path)!r} holds no *.toml scenario file")
            out.extend(str(p.resolve()) for p in found)
        elif name in builtin:
            out.append(name)
        else:
            raise SweepError(f"sweep.scenarios: no scenario file {str(path)!r} and no built-in scenario {name!r} "
                             f"(built-in: {', '.join(builtin)})")
    return tuple(out)


def _seeds(table: Table) -> Sequence[int] | None:
    if "seeds" not in table:
        return None
    value = table["seeds"]
    if isinstance(value, int) and not isinstance(value, bool):  # listed once each scenario's budget allows them
        return range(integer(table, "seeds", low=1))
    if (isinstance(value, list) and value and len(set(value)) == len(value)
            and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in value)):
        return tuple(value)
    raise SweepError(f"sweep.seeds: a count >= 1 or a list of distinct non-negative integers is expected, "
                     f"found {value!r}")


def _verify(table: Table) -> VerifySettings:
    check_keys(table, _VERIFY_KEYS, required=())
    exact = table.data.get("exact", False)
    if not isinstance(exact, bool):
        raise SweepError(f"{table.path('exact')}: true or false is expected, found {exact!r}")
    return VerifySettings(
        episodes=integer(table, "episodes", low=1) if "episodes" in table else None, exact=exact,
        confidence=number(table, "confidence", default=0.95, low=0.0, high=1.0, low_open=True, high_open=True),
        min_probability=number(table, "min_probability", low=0.0, high=1.0, low_open=True, high_open=True)
        if "min_probability" in table else None,
        seed=integer(table, "seed", default=0, low=0),
    )


def _flatten(data: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """``{"reward": {"mode": [...]}}`` (TOML's unquoted ``reward.mode = [...]``) -> ``[("reward.mode", [...])]``."""
    out = []
    for key, value in data.items():
        if isinstance(value, Mapping):
            out += _flatten(value, f"{prefix}{key}.")
        else:
            out.append((prefix + key, value))
    return out


def _grid(table: Table) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    out = []
    for key, values in _flatten(table.data):
        where = f'grid."{key}"'
        parts = key.split(".")
        if not all(parts) or parts[0] not in _GRID_TOP:
            raise SweepError(f"{where}: a dotted scenario key starting with one of {', '.join(_GRID_TOP)} is "
                             f"expected, found {key!r}")
        if not (isinstance(values, list) and values):
            raise SweepError(f"{where}: a non-empty list of values is expected, found {values!r}")
        bad = [v for v in values if isinstance(v, float) and not math.isfinite(v)]
        if bad:
            raise SweepError(f"{where}: a finite number is expected, found {bad[0]!r}")
        if any(values[i] == values[j] for i in range(len(values)) for j in range(i)):
            raise SweepError(f"{where}: each value must appear once, found {values!r}")
        out.append((key, tuple(values)))
    return tuple(out)
