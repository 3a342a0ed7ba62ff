"""Greedy policies of trained tables, and their files (``.npz`` tables + JSON metadata).

A policy file holds the tables of every seed of a run: ``tables`` ``(n_seeds, *table_shape)``
float64 and ``seeds``; it is read with ``allow_pickle=False``. Beside it, a JSON file of the same
stem holds the metadata: format and version, algorithm, the table axis order, the scenario (as
in its TOML file), the automaton's content hash, the seeds, the hyper-parameters, the episodes
trained and the versions of the software.

Example:
    >>> import numpy as np
    >>> from learners import GridGame, SemiDecentralizedQ, load_scenario
    >>> result = SemiDecentralizedQ(GridGame(load_scenario("paper"))).train(seeds=[0], episodes=3)
    >>> policy = result.policy(0)
    >>> policy.act(np.array([[20, 4]]), np.array([0])).shape, policy.team.state_shape
    ((1, 2), (25, 25))
"""

from __future__ import annotations

import json
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from learners.scenario import Scenario, parse_scenario
from tlkit.errors import PolicyError, ScenarioError, ShapeError
from tlkit.files import atomic_write

__all__ = ["Policy", "save_policy", "load_policy", "POLICY_FORMAT", "POLICY_VERSION", "AXES"]

POLICY_FORMAT = "tlkit-policy"
POLICY_VERSION = 1
#: Axis order of one seed's table, by algorithm (semi: padded to the largest agent's states and
#: actions; joint indices: agent 0 most significant, mixed radix, :meth:`learners.team.Team.joint_index`).
AXES = {
    "semi": ["agent", "cell", "automaton_state", "action"],
    "centralized": ["joint_cell", "automaton_state", "joint_action"],
}


@dataclass(frozen=True, slots=True)
class Policy:
    """The deterministic greedy policy of one seed's table (ties: the lowest action index).

    Attributes:
        algo: ``centralized`` or ``semi``.
        table: that seed's table (axis order :data:`AXES`).
        scenario: the scenario it was trained on.
        fsa_hash: content hash of the automaton it was trained with.
        seed: this policy's seed; ``seeds``: every seed of the run it comes from.
        seed_index: position of ``seed`` in ``seeds``.
        metadata: the policy file's metadata (empty for a policy not read from a file).
        team: the :class:`~learners.team.Team` it acts in (built from ``scenario`` if not given);
            its states and actions index the table.
    """

    algo: str
    table: np.ndarray = field(repr=False)
    scenario: Scenario = field(repr=False)
    fsa_hash: str
    seed: int
    seeds: tuple[int, ...]
    seed_index: int = 0
    metadata: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}), repr=False)
    team: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.team is None:
            from learners.game import scenario_team

            try:
                object.__setattr__(self, "team", scenario_team(self.scenario))
            except ScenarioError as error:
                raise PolicyError(str(error)) from error
        expected = _table_shape(self.algo, self.team, self.table.shape[-2] if self.table.ndim >= 2 else 0)
        if self.table.shape != expected:
            raise PolicyError(f"a {self.algo} table for this team has shape {expected}, found {self.table.shape}")

    @property
    def n_seeds(self) -> int:
        return len(self.seeds)

    @property
    def n_agents(self) -> int:
        return self.scenario.n_agents

    @classmethod
    def from_result(cls, result: Any, seed_index: int = 0) -> Policy:
        """Seed ``seed_index`` of a :class:`~learners.TrainingResult`."""
        if not 0 <= seed_index < len(result.seeds):
            raise PolicyError(f"seed_index {seed_index} is outside [0, {len(result.seeds)})")
        return cls(result.algo, result.tables[seed_index], result.product.game.scenario,
                   result.product.fsa.content_hash, result.seeds[seed_index], tuple(result.seeds), seed_index,
                   team=result.product.team)

    def act(self, cells: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Greedy actions ``(B, n)`` int64 for joint states ``(B, n)`` and automaton states ``(B,)``.

        Raises:
            ShapeError: shapes that do not match ``(B, n_agents)`` and ``(B,)``.
            ValueError: a state or automaton state outside the table.
        """
        cells, q = self._check(cells, q)
        team = self.team
        if self.algo == "semi":
            agents = np.arange(cells.shape[1])
            values = self.table[agents[None, :], cells, q[:, None]]  # (B, n, max A_i)
            padded = np.arange(values.shape[-1])[None, :] >= np.array(team.action_shape)[:, None]  # (n, max A_i)
            return np.argmax(np.where(padded[None], -np.inf, values), axis=-1).astype(np.int64)
        best = np.argmax(self.table[team.joint_index(cells), q], axis=-1)
        return team.joint_actions(best)

    def _check(self, cells: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cells, q = np.asarray(cells), np.asarray(q)
        n = self.n_agents
        if cells.ndim != 2 or cells.shape[1] != n:
            raise ShapeError(f"cells must have shape (B, {n}), found {cells.shape}")
        if q.shape != (cells.shape[0],):
            raise ShapeError(f"q must have shape ({cells.shape[0]},) to match cells {cells.shape}, found {q.shape}")
        cells = self.team.check_states(cells)
        n_states = self.table.shape[-2]
        if q.size and (q.min() < 0 or q.max() >= n_states):
            raise ValueError(f"automaton states must be in [0, {n_states}), found {q.min()}..{q.max()}")
        return cells.astype(np.int64, copy=False), q.astype(np.int64, copy=False)


def save_policy(result: Any, path: str | Path, *, extra: Mapping[str, Any] | None = None) -> Path:
    """Write a training result's tables to ``path`` (``.npz``) and its metadata beside it (``.json``).

    Returns:
        The ``.npz`` path.
    """
    import io

    path = Path(path)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, tables=result.tables, seeds=np.asarray(result.seeds, dtype=np.int64))
    atomic_write(path, buffer.getvalue())
    scenario = result.product.game.scenario
    meta = {
        "format": POLICY_FORMAT, "version": POLICY_VERSION, "algo": result.algo, "axes": AXES[result.algo],
        "table_shape": list(result.tables.shape[1:]), "scenario": scenario.to_dict(),
        "fsa_hash": result.product.fsa.content_hash, "seeds": list(result.seeds),
        "episodes": result.episodes, "interrupted": result.interrupted,
        "hyperparameters": result.hyperparameters.to_dict(), "versions": versions(),
        **dict(extra or {}),
    }
    atomic_write(path.with_suffix(".json"), json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return path


def versions() -> dict[str, str]:
    """Versions of the software a result depends on."""
    import numba

    import tlkit

    out = {"tlkit": tlkit.__version__, "numpy": np.__version__, "numba": numba.__version__,
           "python": platform.python_version()}
    try:
        import spot

        out["spot"] = spot.version()
    except ImportError:  # pragma: no cover - spot is a dependency
        pass
    return out


def load_policy(path: str | Path, seed_index: int = 0) -> Policy:
    """Read the greedy policy of seed ``seed_index`` from a run directory or a policy ``.npz`` file.

    Raises:
        PolicyError: missing or malformed files, a table that does not fit the scenario, or a
            seed index out of range.
    """
    npz = Path(path) / "policy.npz" if Path(path).is_dir() else Path(path)
    meta = _read_metadata(npz)
    try:
        with np.load(npz, allow_pickle=False) as data:
            tables, seeds = np.asarray(data["tables"], dtype=np.float64), tuple(int(s) for s in data["seeds"])
    except (OSError, ValueError, KeyError) as error:
        raise PolicyError(f"{npz}: not a readable policy file ({error})") from error
    if not 0 <= seed_index < len(seeds):
        raise PolicyError(f"{npz}: seed_index {seed_index} is outside [0, {len(seeds)})")
    scenario = _scenario(meta, npz)
    _check_fsa(meta, npz)
    if list(tables.shape[1:]) != list(meta.get("table_shape", [])) or tables.shape[0] != len(seeds):
        raise PolicyError(f"{npz}: tables of shape {tables.shape} do not match the metadata's "
                          f"{meta.get('table_shape')} for {len(seeds)} seeds")
    return Policy(meta["algo"], tables[seed_index], scenario, str(meta["fsa_hash"]), seeds[seed_index], seeds,
                  seed_index, MappingProxyType(meta))


def _table_shape(algo: str, team: Any, n_q: int) -> tuple[int, ...]:
    if algo == "semi":
        return (team.n_agents, max(team.state_shape), n_q, max(team.action_shape))
    return (team.n_joint_states, n_q, team.n_joint_actions)


def _read_metadata(npz: Path) -> dict[str, Any]:
    meta_path = npz.with_suffix(".json")
    if not npz.is_file():
        raise PolicyError(f"no policy file at {str(npz)!r}")
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PolicyError(f"{npz}: its metadata file {meta_path.name} is missing") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise PolicyError(f"{meta_path}: not readable JSON ({error})") from error
    if not isinstance(meta, dict) or meta.get("format") != POLICY_FORMAT:
        raise PolicyError(f"{meta_path}: not a tlkit policy metadata file (format must be {POLICY_FORMAT!r})")
    if meta.get("version") != POLICY_VERSION:
        raise PolicyError(f"{meta_path}: version {meta.get('version')!r} is not supported (expected {POLICY_VERSION})")
    for key in ("algo", "scenario", "fsa_hash", "table_shape"):
        if key not in meta:
            raise PolicyError(f"{meta_path}: missing field {key!r}")
    if meta["algo"] not in AXES:
        raise PolicyError(f"{meta_path}: algo must be one of {', '.join(AXES)}, found {meta['algo']!r}")
    return meta


def _scenario(meta: Mapping[str, Any], npz: Path) -> Scenario:
    data = dict(meta["scenario"])
    spec = dict(data.get("spec", {}))
    if "file" in spec and (npz.parent / "fsa.json").is_file():
        spec["file"] = str(npz.parent / "fsa.json")  # the automaton copied into the run directory
        data["spec"] = spec
    try:
        return parse_scenario(data, source=f"{npz.with_suffix('.json')}:scenario")
    except ScenarioError as error:
        raise PolicyError(str(error)) from error


def _check_fsa(meta: Mapping[str, Any], npz: Path) -> None:
    fsa_path = npz.parent / "fsa.json"
    if not fsa_path.is_file():
        return
    import automata
    from tlkit.errors import InvalidAutomatonError

    try:
        found = automata.load(fsa_path).content_hash
    except (InvalidAutomatonError, OSError, ValueError) as error:
        raise PolicyError(f"{fsa_path}: {error}") from error
    if found != meta["fsa_hash"]:
        raise PolicyError(f"{npz}: trained for automaton {str(meta['fsa_hash'])[:12]}, but {fsa_path.name} "
                          f"holds {found[:12]}")
