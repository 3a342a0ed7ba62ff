"""Greedy policies of trained tables, and their files (``.npz`` tables + JSON metadata).

A policy file holds the tables of every seed of a run: ``tables`` ``(n_seeds, *table_shape)``
float64 and ``seeds``; it is read with ``allow_pickle=False``. Beside it, a JSON file of the same
stem holds the metadata: format and version, algorithm, the table axis order, the scenario (as
in its TOML file), the automaton's content hash, the seeds, the hyper-parameters, the episodes
trained, the versions of the software, and ``tables``: the ``dtype``, ``shape`` and ``sha256`` of
the tables (:func:`tables_digest`: the SHA-256 of their little-endian float64 bytes in C order).

Loading checks the archive against its metadata and says which file is damaged and how: an
empty, truncated or foreign ``.npz``, missing arrays, a dtype or shape other than recorded,
NaN or infinite entries, or tables whose SHA-256 differs from the recorded one (changed after
training, or taken from another run). Files written before the digest was recorded load
without that last check.

Example:
    >>> import numpy as np
    >>> from learners import GridGame, SemiDecentralizedQ, load_scenario
    >>> result = SemiDecentralizedQ(GridGame(load_scenario("paper"))).train(seeds=[0], episodes=3)
    >>> policy = result.policy(0)
    >>> policy.act(np.array([[20, 4]]), np.array([0])).shape, policy.team.state_shape
    ((1, 2), (25, 25))
"""

from __future__ import annotations

import hashlib
import platform
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

import automata
import tlkit
from learners.model.game import scenario_team
from learners.model.scenario import Scenario, parse_stored_scenario
from tlkit import jsonfile
from tlkit.errors import InvalidAutomatonError, PolicyError, ScenarioError, ShapeError
from tlkit.files import atomic_write, write_npz

__all__ = ["Policy", "save_policy", "load_policy", "tables_digest", "POLICY_FORMAT", "POLICY_VERSION", "AXES"]

POLICY_FORMAT = "tlkit-policy"
POLICY_VERSION = 1
#: Axis order of one seed's table, by algorithm (semi: padded to the largest agent's states and
#: actions; joint indices: agent 0 most significant, mixed radix, :meth:`learners.model.team.Team.joint_index`).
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
        team: the :class:`~learners.model.team.Team` it acts in (built from ``scenario`` if not given);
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
    path = Path(path)
    tables = np.ascontiguousarray(result.tables, dtype="<f8")
    write_npz(path, tables=tables, seeds=np.asarray(result.seeds, dtype=np.int64))
    scenario = result.product.game.scenario
    meta = {
        "format": POLICY_FORMAT, "version": POLICY_VERSION, "algo": result.algo, "axes": AXES[result.algo],
        "table_shape": list(tables.shape[1:]), "scenario": scenario.to_dict(),
        "tables": {"dtype": "float64", "shape": list(tables.shape), "sha256": tables_digest(tables)},
        "fsa_hash": result.product.fsa.content_hash, "seeds": list(result.seeds),
        "episodes": result.episodes, "interrupted": result.interrupted,
        "hyperparameters": result.hyperparameters.to_dict(), "versions": versions(),
        **dict(extra or {}),
    }
    atomic_write(path.with_suffix(".json"), jsonfile.dumps(meta, indent=2, sort_keys=True) + "\n")
    return path


def tables_digest(tables: np.ndarray) -> str:
    """SHA-256 (hex) of ``tables`` as little-endian float64 bytes in C order (recorded in the metadata)."""
    return hashlib.sha256(np.ascontiguousarray(tables, dtype="<f8").tobytes()).hexdigest()


def versions() -> dict[str, str]:
    """Versions of the software a result depends on."""
    import numba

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
    tables, seeds = _read_tables(npz)
    _check_tables(tables, seeds, meta, npz)
    if not 0 <= seed_index < len(seeds):
        raise PolicyError(f"{npz}: seed_index {seed_index} is outside [0, {len(seeds)})")
    scenario = _scenario(meta, npz)
    _check_fsa(meta, npz)
    _check_run_scenario(meta, npz)
    return Policy(meta["algo"], tables[seed_index], scenario, str(meta["fsa_hash"]), seeds[seed_index], seeds,
                  seed_index, MappingProxyType(meta))


_ARCHIVE = "expected the NumPy .npz archive tlkit train writes"


def _read_tables(npz: Path) -> tuple[np.ndarray, tuple[int, ...]]:
    """The ``tables`` and ``seeds`` arrays of ``npz``, as stored (a damaged archive is a PolicyError)."""
    size = npz.stat().st_size
    if size == 0:
        raise PolicyError(f"{npz}: not a readable policy file: it is empty (0 bytes); {_ARCHIVE}")
    try:
        data = np.load(npz, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise PolicyError(f"{npz}: not a readable policy file: a single .npy array; {_ARCHIVE} "
                              "with arrays 'tables' and 'seeds'")
        with data:
            missing = [name for name in ("tables", "seeds") if name not in data.files]
            if missing:
                found = ", ".join(repr(name) for name in data.files) or "no arrays"
                raise PolicyError(f"{npz}: expected arrays 'tables' and 'seeds', found {found} "
                                  f"(missing {' and '.join(repr(m) for m in missing)})")
            tables, seeds = data["tables"], data["seeds"]
    except PolicyError:
        raise
    except Exception as error:  # noqa: BLE001 - foreign bytes: zipfile, zlib and numpy's header parser
        # raise BadZipFile, zlib.error, EOFError, ValueError, NotImplementedError (a zip version),
        # RuntimeError (an "encrypted" flag), SyntaxError or TokenError (a damaged .npy header), ...
        reason = "not a zip archive" if "pickle" in str(error) else (str(error).splitlines() or [""])[0][:80]
        raise PolicyError(f"{npz}: not a readable policy file ({size:,} bytes, damaged or truncated: "
                          f"{reason or type(error).__name__}); {_ARCHIVE}") from error
    if seeds.ndim != 1 or seeds.dtype.kind not in "iu":
        raise PolicyError(f"{npz}: array 'seeds' must be 1-D integers, found {seeds.dtype} of shape {seeds.shape}")
    return tables, tuple(int(s) for s in seeds)


def _check_tables(tables: np.ndarray, seeds: tuple[int, ...], meta: Mapping[str, Any], npz: Path) -> None:
    """The tables against the metadata: dtype, shape, finite entries, and the recorded SHA-256 if any."""
    json_name = npz.with_suffix(".json").name
    if tables.dtype != np.dtype("<f8") and tables.dtype != np.dtype(">f8"):
        raise PolicyError(f"{npz}: array 'tables' must be float64, found {tables.dtype}")
    expected = (len(seeds), *(meta.get("table_shape") or []))
    if tables.shape != tuple(expected):
        raise PolicyError(f"{npz}: array 'tables' has shape {tables.shape}, expected {tuple(expected)} "
                          f"({len(seeds)} seeds x table_shape {meta.get('table_shape')} of {json_name})")
    if "seeds" in meta and meta["seeds"] != list(seeds):
        raise PolicyError(f"{npz}: holds seeds {list(seeds)}, {json_name} records {meta['seeds']}")
    bad = ~np.isfinite(tables)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise PolicyError(f"{npz}: array 'tables' holds {int(bad.sum()):,} NaN or infinite entries (the first "
                          f"{tables[first]} at seed {seeds[first[0]]}, index {first[1:]}), expected finite values")
    record = meta.get("tables")
    if record is None:  # written before the digest was recorded
        return
    if not isinstance(record, dict) or not {"dtype", "shape", "sha256"} <= set(record) \
            or not isinstance(record["shape"], list):
        raise PolicyError(f"{npz.with_suffix('.json')}: 'tables' must give dtype, shape and sha256, found {str(record)[:60]!r}")
    if record["dtype"] != "float64" or list(record["shape"]) != list(tables.shape):
        raise PolicyError(f"{npz}: tables are float64 {tables.shape}, {json_name} records {record['dtype']} "
                          f"{tuple(record['shape'])}")
    found = tables_digest(tables)
    if found != record["sha256"]:
        raise PolicyError(f"{npz}: the tables' SHA-256 is {found[:16]}..., {json_name} records "
                          f"{str(record['sha256'])[:16]}...: the file was changed after training or comes from "
                          "another run")


def _table_shape(algo: str, team: Any, n_q: int) -> tuple[int, ...]:
    if algo == "semi":
        return (team.n_agents, max(team.state_shape), n_q, max(team.action_shape))
    return (team.n_joint_states, n_q, team.n_joint_actions)


def _read_metadata(npz: Path) -> dict[str, Any]:
    meta_path = npz.with_suffix(".json")
    if not npz.is_file():
        raise PolicyError(f"no policy file at {str(npz)!r}")
    try:
        meta = jsonfile.loads(meta_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PolicyError(f"{npz}: its metadata file {meta_path.name} is missing") from None
    except (OSError, UnicodeDecodeError, jsonfile.JSONError) as error:
        raise PolicyError(f"{meta_path}: not readable JSON ({error})") from error
    if not isinstance(meta, dict) or meta.get("format") != POLICY_FORMAT:
        raise PolicyError(f"{meta_path}: not a tlkit policy metadata file (format must be {POLICY_FORMAT!r})")
    if meta.get("version") != POLICY_VERSION:
        raise PolicyError(f"{meta_path}: version {meta.get('version')!r} is not supported (expected {POLICY_VERSION})")
    for key in ("algo", "scenario", "fsa_hash", "table_shape"):
        if key not in meta:
            raise PolicyError(f"{meta_path}: missing field {key!r}")
    shape = meta["table_shape"]
    if not isinstance(shape, list) or not all(type(n) is int and n >= 0 for n in shape):
        raise PolicyError(f"{meta_path}: table_shape must be a list of sizes, found {shape!r}")
    if not isinstance(meta["algo"], str) or meta["algo"] not in AXES:
        raise PolicyError(f"{meta_path}: algo must be one of {', '.join(AXES)}, found {meta['algo']!r}")
    return meta


def _scenario(meta: Mapping[str, Any], npz: Path) -> Scenario:
    if not isinstance(meta["scenario"], dict):
        raise PolicyError(f"{npz.with_suffix('.json')}: 'scenario' must be a table of the scenario's settings, "
                          f"found {type(meta['scenario']).__name__}")
    data = dict(meta["scenario"])
    spec = dict(data["spec"]) if isinstance(data.get("spec"), dict) else {}
    if "file" in spec and (npz.parent / "fsa.json").is_file():
        spec["file"] = str(npz.parent / "fsa.json")  # the automaton copied into the run directory
        data["spec"] = spec
    try:
        return parse_stored_scenario(data, source=f"{npz.with_suffix('.json')}:scenario")
    except ScenarioError as error:
        raise PolicyError(str(error)) from error


def _check_run_scenario(meta: Mapping[str, Any], npz: Path) -> None:
    """In a run directory, the policy's scenario must be the one its ``scenario.json`` records."""
    path = npz.parent / "scenario.json"
    if not path.is_file():
        return
    try:
        recorded = jsonfile.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, jsonfile.JSONError) as error:
        raise PolicyError(f"{path}: not readable JSON ({error})") from error
    if recorded != meta["scenario"]:
        keys = sorted(set(recorded) | set(meta["scenario"])) if isinstance(recorded, dict) else ["(the whole file)"]
        differ = [k for k in keys if not isinstance(recorded, dict) or recorded.get(k) != meta["scenario"].get(k)]
        raise PolicyError(f"{npz}: trained on a scenario other than the run's {path.name} (they differ in "
                          f"{', '.join(map(str, differ[:3]))}): the policy files come from another run")


def _check_fsa(meta: Mapping[str, Any], npz: Path) -> None:
    fsa_path = npz.parent / "fsa.json"
    if not fsa_path.is_file():
        return

    try:
        found = automata.load(fsa_path).content_hash
    except (InvalidAutomatonError, OSError, ValueError) as error:
        raise PolicyError(f"{fsa_path}: {error}") from error
    if found != meta["fsa_hash"]:
        raise PolicyError(f"{npz}: trained for automaton {str(meta['fsa_hash'])[:12]}, but {fsa_path.name} "
                          f"holds {found[:12]}")
