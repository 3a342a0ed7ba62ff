"""Cells of a study: one (scenario, learner, grid combination) each, named by a hash of its settings.

A cell's settings are everything that determines its results: the scenario with the grid's
changes, the seeds and episodes applied (in the scenario file's structure), the learner, the
verification settings and the tlkit version. Its id is the first 12 hex digits of the SHA-256
of their canonical JSON, so a changed setting is a new cell and an unchanged one is found again
however the sweep file is ordered. How the seeds are split into tasks is not a setting: it does
not change the results.

Example:
    >>> from learners.runs.sweep.sweepfile import parse_sweep
    >>> sweep = parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["semi", "centralized"], "seeds": 2},
    ...                      "grid": {"reward.mode": ["sparse", "dense"]}})
    >>> [cell.label for cell in expand(sweep)]  # doctest: +NORMALIZE_WHITESPACE
    ['paper semi reward.mode=sparse', 'paper semi reward.mode=dense',
     'paper centralized reward.mode=sparse', 'paper centralized reward.mode=dense']
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from learners.model.scenario import Scenario, ScenarioDocument, parse_scenario, parse_stored_scenario, scenario_document
from learners.runs.sweep.sweepfile import Sweep
from tlkit import __version__, jsonfile
from tlkit.errors import ScenarioError, SweepError

__all__ = ["Cell", "expand", "cell_id"]


@dataclass(frozen=True, slots=True)
class Cell:
    """One cell of a study.

    Attributes:
        id: short hash of the settings (:func:`cell_id`).
        scenario: the scenario as the sweep file names it (built-in name or path).
        algo: the learner.
        changes: the grid's ``(dotted key, value)`` pairs of this cell, in the file's order.
        settings_json: the canonical JSON of the full settings (what the id hashes).
    """

    id: str
    scenario: str
    algo: str
    changes: tuple[tuple[str, Any], ...]
    settings_json: str

    @property
    def settings(self) -> dict[str, Any]:
        return json.loads(self.settings_json)

    @property
    def seeds(self) -> tuple[int, ...]:
        return tuple(self.settings["scenario"]["seeds"])

    @property
    def scenario_name(self) -> str:
        return str(self.settings["scenario"]["name"])

    @property
    def label(self) -> str:
        """``paper semi reward.mode=sparse``: what the cell is, for people."""
        return " ".join([self.scenario_name, self.algo] + [f"{k}={_show(v)}" for k, v in self.changes])

    def build_scenario(self) -> Scenario:
        """The cell's scenario, validated again from its settings (as a worker does)."""
        return parse_stored_scenario(self.settings["scenario"], source=f"cell {self.id}")


def _show(value: Any) -> str:
    return jsonfile.dumps(value, sort_keys=True) if not isinstance(value, str) else value


def cell_id(settings: dict[str, Any]) -> str:
    """The first 12 hex digits of the SHA-256 of ``settings`` as canonical JSON."""
    return hashlib.sha256(_canonical(settings).encode("utf-8")).hexdigest()[:12]


def _canonical(settings: dict[str, Any]) -> str:
    return jsonfile.dumps(settings, sort_keys=True, separators=(",", ":"))


def expand(sweep: Sweep) -> list[Cell]:
    """Every cell of ``sweep``: scenarios, then learners, then the grid's cross product (last key fastest).

    Raises:
        SweepError: a grid value the scenario refuses (the message names the grid key and value).
    """
    cells = []
    keys = sweep.grid_keys
    for reference in sweep.scenarios:
        base = _base(sweep, reference)
        # each value alone first, so an error names exactly one; beside a single "defaults", which says what the
        # keys left out take (a schedule's key means something only beside the schedule it changes)
        fixed = tuple((key, values[0]) for key, values in sweep.grid if key == "defaults" and len(values) == 1)
        for key, values in sweep.grid:
            context = tuple(change for change in fixed if change[0] != key)
            for value in values:
                _scenario(sweep, base, context + ((key, value),), named=1)
        for algo in sweep.algos:
            for combination in itertools.product(*(values for _, values in sweep.grid)):
                changes = tuple(zip(keys, combination, strict=True))
                scenario = _scenario(sweep, base, changes)
                settings = {"format": "tlkit-sweep-cell", "version": 1, "algo": algo, "scenario": scenario.to_dict(),
                            "changes": dict(changes), "verify": sweep.verify.to_dict() if sweep.verify else None,
                            "tlkit": __version__}
                if scenario.spec_file:
                    settings["spec_file_sha256"] = hashlib.sha256(Path(scenario.spec_file).read_bytes()).hexdigest()
                cells.append(Cell(cell_id(settings), reference, algo, changes, _canonical(settings)))
    return cells


def _base(sweep: Sweep, reference: str) -> ScenarioDocument:
    """The scenario file's document as written (a grid change is applied to it, so it means what the same key
    in the file means), checked as it is and with the sweep's episodes and seeds."""
    try:
        document = scenario_document(reference)
        scenario = parse_scenario(document.data, source=document.source, base=document.base)
    except ScenarioError as error:
        raise SweepError(f"{sweep.source}: sweep.scenarios: {error}") from None
    try:
        _sized(sweep, scenario)
    except ScenarioError as error:
        raise SweepError(f"{sweep.source}: sweep.{error} (scenario {reference})") from None
    return document


def _sized(sweep: Sweep, scenario: Scenario) -> Scenario:
    """``scenario`` with the sweep's episodes and seeds (a count is checked against its budgets before it is
    listed)."""
    if sweep.episodes is not None:
        scenario = scenario.with_changes(episodes=sweep.episodes)
    if sweep.seeds is not None:
        scenario = scenario.with_changes(seeds=sweep.seeds)
    return scenario


def _scenario(sweep: Sweep, base: ScenarioDocument, changes: tuple[tuple[str, Any], ...], named: int = 0) -> Scenario:
    """The base scenario with ``changes``; an error names the last ``named`` of them (0: all)."""
    try:
        document = base.changed(changes)
    except ScenarioError as error:
        raise SweepError(f'{sweep.source}: grid.{error}') from None
    try:
        # the sweep's episodes and seeds override the scenario's, whatever the grid set for learning.episodes
        return _sized(sweep, parse_scenario(document.data, source=document.source, base=document.base))
    except ScenarioError as error:
        where = ", ".join(f'grid."{k}" = {_show(v)}' for k, v in changes[-named:])
        raise SweepError(f"{sweep.source}: {where}: {error}") from None


