"""Re-run one recorded episode of a ``tlkit verify --env`` report, and check that it comes out the same.

A report folder (``-o DIR``) holds what an episode needs to be re-run: the environment and the
arguments it was made with, the spec (and its automaton's hash), the labelling, the horizon
and the policy (``report.json``'s ``settings``), each episode's environment seed
(``traces.csv``) and, for the kept traces, the actions made at each move (``failures.json``).
:func:`replay_trace` makes the environment again, resets it with the episode's seed and steps
it with the recorded actions (the policy's, re-asked, for a trace whose actions were not kept),
through the same runner that made the report (:class:`verify.env.blackbox.EnvRunner`), and
judges the trace as the report did (:func:`verify.verifier.verify_rollouts`). The replayed
verdict and robustness must be those recorded: anything else (an environment or labelling that
changed, a tampered file) is a :class:`~tlkit.errors.ReplayMismatchError` that says what differs.

With ``render`` the environment is made with ``render_mode="rgb_array"`` and its frame is kept
after the reset and after every move (:func:`verify.figure.replay_frames` draws them beside the
automaton state and the robustness).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tlkit import jsonfile
from tlkit.errors import ReplayMismatchError, TlkitError
from verify.results import REPORT_FORMAT, TraceRecord

__all__ = ["RecordedTrace", "Replayed", "ReplayMismatchError", "read_recorded", "replay_trace"]

#: Relative tolerance on the robustness (it is recorded as JSON numbers, which round-trip exactly).
_RTOL = 1e-9


@dataclass(frozen=True, slots=True)
class RecordedTrace:
    """What a report says about one episode.

    Attributes:
        index: the trace's number (``traces.csv``'s ``trace``).
        policy: the verdict's label.
        accepted: the recorded verdict.
        robustness: the recorded robustness (None: not finite).
        length: positions.
        seed: the seed its environment was reset with.
        actions: per move, the joint action (a list, agents in ``settings["agents"]`` order), or
            None when the trace's steps were not kept (only ``traces.csv`` has it).
        states: per position, the automaton state's name (kept traces only), else None.
    """

    index: int
    policy: str
    accepted: bool
    robustness: float | None
    length: int
    seed: int
    actions: tuple[Any, ...] | None
    states: tuple[str, ...] | None


@dataclass(frozen=True, slots=True)
class Replayed:
    """A re-run episode.

    Attributes:
        record: the replayed trace, judged as the report judges traces.
        actions: per move, the joint action made (agent -> action).
        frames: with ``render``, one ``(H, W, 3)`` uint8 frame per position of ``record`` (a
            position the environment held after it terminated repeats its last frame), else None.
        recorded: what the report recorded.
    """

    record: TraceRecord
    actions: tuple[dict[str, Any], ...]
    frames: tuple[np.ndarray, ...] | None
    recorded: RecordedTrace


def _read_json(path: Path, what: str) -> dict:
    if not path.is_file():
        raise TlkitError(f"{path.parent}: no {path.name} (a folder written by tlkit verify --env ... -o DIR is "
                         f"expected)")
    try:
        data = jsonfile.loads(path.read_text(encoding="utf-8"))
    except (jsonfile.JSONError, UnicodeDecodeError) as error:
        raise TlkitError(f"{path}: not a {what} (invalid JSON: {error})") from None
    if not isinstance(data, dict):
        raise TlkitError(f"{path}: not a {what} (a JSON object is expected, found {type(data).__name__})")
    return data


def read_recorded(folder: str | Path, trace: int) -> tuple[dict, RecordedTrace]:
    """``(report.json as a dict, the trace)`` from a report folder.

    Raises:
        TlkitError: not a report folder of an environment's verification, or no trace ``trace``.
    """
    folder = Path(folder)
    report = _read_json(folder / "report.json", "tlkit verify report")
    if report.get("format") != REPORT_FORMAT:
        raise TlkitError(f"{folder / 'report.json'}: format {REPORT_FORMAT!r} expected, found "
                         f"{report.get('format')!r} (written by an older tlkit? verify again with -o)")
    settings = report.get("settings") or {}
    if "env" not in settings:
        raise TlkitError(f"{folder}: the report of {report.get('source')!r} is not of an environment: tlkit replay "
                         "re-runs the episodes of tlkit verify --env ... -o DIR")
    for key in ("labels", "horizon", "automaton_hash"):
        if key not in settings:
            raise TlkitError(f"{folder / 'report.json'}: settings.{key} is missing (verify again with -o)")
    row = _csv_row(folder / "traces.csv", trace)
    steps = _kept_steps(folder / "failures.json", row["policy"], trace)
    actions = states = None
    if steps is not None:
        states = tuple(str(step.get("automaton_state")) for step in steps)
        actions = tuple(step.get("action") for step in steps[:-1])
        if any(a is None for a in actions) and not all(a is None for a in actions[next(
                (i for i, a in enumerate(actions) if a is None), len(actions)):]):
            raise TlkitError(f"{folder / 'failures.json'}: trace {trace} has a step without its action before "
                             "a step with one")
        actions = tuple(a for a in actions if a is not None)  # kept: its moves (none when it ended at once)
    robustness = row["robustness"]
    return report, RecordedTrace(trace, row["policy"], row["accepted"], robustness, row["length"], row["seed"],
                                 actions, states)


def _csv_row(path: Path, trace: int) -> dict:
    if not path.is_file():
        raise TlkitError(f"{path.parent}: no traces.csv (a folder written by tlkit verify --env ... -o DIR is expected)")
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        if "seed" not in (reader.fieldnames or ()):
            raise TlkitError(f"{path}: no seed column (the episodes' environment seeds; verify again with -o)")
        count = 0
        for row in reader:
            count += 1
            if row.get("trace") == str(trace):
                try:
                    rho = float(row["robustness"]) if row["robustness"] not in ("", "nan") else None
                    return {"policy": row["policy"], "accepted": row["accepted"] == "1",
                            "robustness": rho if rho is None or math.isfinite(rho) else None,
                            "length": int(row["length"]), "seed": int(row["seed"])}
                except (TypeError, ValueError):
                    raise TlkitError(f"{path}: trace {trace}'s row is not valid: {row}") from None
    raise TlkitError(f"{path}: no trace {trace} (the traces are numbered 0 to {count - 1})")


def _kept_steps(path: Path, policy: str, trace: int) -> list[dict] | None:
    if not path.is_file():
        return None
    data = _read_json(path, "tlkit failures file")
    for record in (data.get("traces") or {}).get(policy) or ():
        if isinstance(record, dict) and record.get("index") == trace:
            steps = record.get("steps")
            if not isinstance(steps, list) or not steps:
                raise TlkitError(f"{path}: trace {trace} has no steps")
            return steps
    return None


class _Replaying:
    """A :class:`verify.env.environment.Stepper` that makes the recorded moves and keeps the frames."""

    def __init__(self, inner: Any, moves: Sequence[Sequence[Any]] | None, agents: Sequence[str], render: bool) -> None:
        self.inner, self.moves, self.order, self.render = inner, moves, tuple(agents), render
        self.agents, self.observation_spaces, self.action_spaces = inner.agents, inner.observation_spaces, inner.action_spaces
        self.env = inner.env  # a labelling may read the environment
        self.made: list[dict[str, Any]] = []
        self.frames: list[np.ndarray] = []
        self.overran = False  # the episode went on past the recorded moves (made the last one again)

    def next_action(self, agent: str) -> Any:
        """The recorded action of ``agent`` at the coming move."""
        if not self.moves:  # a trace recorded without moves goes on: any action, the replay fails anyway
            self.overran = True
            return self.action_spaces[agent].sample()
        t = min(len(self.made), len(self.moves) - 1)
        return _native(self.moves[t][self.order.index(agent)])

    @property
    def live(self) -> tuple[str, ...]:
        return self.inner.live

    def _frame(self) -> None:
        if not self.render:
            return
        frame = self.inner.env.render()
        if frame is None or np.asarray(frame).ndim != 3:
            raise TlkitError(f"the environment renders no rgb_array frame (render() gave {type(frame).__name__}); "
                             "replay it without --frames and --gif")
        self.frames.append(np.asarray(frame, dtype=np.uint8).copy())

    def reset(self, seed: int):
        out = self.inner.reset(seed)
        self._frame()
        return out

    def step(self, actions: Mapping[str, Any]):
        t = len(self.made)
        if self.moves:
            self.overran |= t >= len(self.moves)
            actions = {a: _native(v) for a, v in zip(self.order, self.moves[min(t, len(self.moves) - 1)], strict=False)
                       if a in self.inner.live and v is not None}
        self.made.append(dict(actions))
        out = self.inner.step(actions)
        self._frame()
        return out


def _native(value: Any) -> Any:
    """A recorded action as the environment takes it: an int, or an array for a list."""
    return np.asarray(value) if isinstance(value, list) else value


def replay_trace(report: Mapping[str, Any], recorded: RecordedTrace, labelling: Any, policy: Any = None, *,
                 render: bool = False) -> Replayed:
    """Re-run ``recorded`` as :mod:`verify.env.blackbox` ran it, and check it against the record.

    Args:
        report: ``report.json`` as a dict (``settings``: ``env``, ``env_args``, ``horizon``,
            ``automaton_hash``; ``spec``).
        recorded: the trace (:func:`read_recorded`).
        labelling: the labelling the report was made with (a labels file, a function, ...).
        policy: the policy, needed only when the trace's actions were not kept.
        render: keep the frames (``render_mode="rgb_array"``).

    Raises:
        ReplayMismatchError: the replayed verdict, robustness, length or automaton states differ from the record.
        TlkitError: the environment, spec or labelling cannot be made again.
    """
    from verify.env.blackbox import EnvRunner, _spec
    from verify.env.environment import env_source, labelling_of, stepper
    from verify.env.policies import as_policy, bind
    from verify.spec import over_propositions
    from verify.verifier import Settings, verify_rollouts

    settings = report["settings"]
    formula, fsa = _spec(str(report["spec"]))
    if getattr(fsa, "content_hash", None) != settings["automaton_hash"]:
        raise ReplayMismatchError(f"the spec {report['spec']!r} now translates to another automaton "
                             f"({getattr(fsa, 'content_hash', None)} instead of {settings['automaton_hash']})")
    args = dict(settings.get("env_args") or {})
    if render:
        args["render_mode"] = "rgb_array"
        # pygame (Gymnasium's toy_text renderer) looks for a display on init; rgb_array frames need none
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    source = env_source(str(settings["env"]), args)
    first = stepper(source, 0)
    agents = tuple(settings.get("agents") or first.agents)
    if recorded.actions is None and policy is None:
        raise TlkitError(f"trace {recorded.index}'s actions are not in failures.json (only the kept traces' are): "
                         "give the policy it was verified with (--policy)")
    replaying = _Replaying(first, recorded.actions, agents, render)
    if policy is None:  # the policy that makes the recorded moves
        rules = {a: (lambda observation, a=a: replaying.next_action(a)) for a in agents}
        policy = rules[agents[0]] if len(agents) == 1 else rules
    bound = bind(as_policy(policy), first.observation_spaces, first.action_spaces, int(fsa.n_states))
    labels = labelling_of(labelling, fsa, first)
    horizon = int(settings["horizon"])
    runner = EnvRunner(source, bound, labels, fsa, horizon, copies=1)
    rollouts = runner._run([replaying], np.array([recorded.seed], dtype=np.int64))  # type: ignore[list-item]
    verdict = verify_rollouts(lambda count, rng: rollouts, fsa, over_propositions(formula, fsa), horizon,
                              np.random.default_rng(0), Settings(episodes=1, batch=1, keep=1))
    record = verdict.worst
    assert record is not None  # one trace was judged
    record = _reindexed(record, recorded.index)
    frames = None
    if render:
        kept = replaying.frames
        frames = tuple(kept[min(t, len(kept) - 1)] for t in range(len(record.states)))
    replayed = Replayed(record, tuple(replaying.made), frames, recorded)
    if replaying.overran:
        raise ReplayMismatchError(f"trace {recorded.index} does not reproduce: the replayed episode goes on past its "
                             f"{len(recorded.actions or ())} recorded moves")
    _compare(replayed, agents)
    return replayed


def _reindexed(record: TraceRecord, index: int) -> TraceRecord:
    from dataclasses import replace

    return replace(record, index=index)


def _compare(replayed: Replayed, agents: Sequence[str]) -> None:
    record, recorded = replayed.record, replayed.recorded
    what = f"trace {recorded.index} does not reproduce"
    if record.accepted != recorded.accepted:
        raise ReplayMismatchError(f"{what}: recorded {'accepted' if recorded.accepted else 'rejected'}, replayed "
                             f"{'accepted' if record.accepted else 'rejected'}")
    rho, was = record.robustness, recorded.robustness
    same = (was is None and not math.isfinite(rho)) or (was is not None and math.isclose(rho, was, rel_tol=_RTOL,
                                                                                          abs_tol=1e-12))
    if not same:
        raise ReplayMismatchError(f"{what}: recorded robustness {was!r}, replayed {rho!r}")
    if len(record.states) != recorded.length:
        raise ReplayMismatchError(f"{what}: recorded {recorded.length} positions, replayed {len(record.states)}")
    if recorded.states is not None and tuple(record.states) != recorded.states:
        t = next(i for i, (a, b) in enumerate(zip(record.states, recorded.states, strict=True)) if a != b)
        raise ReplayMismatchError(f"{what}: at step {t} the automaton is in {record.states[t]!r}, recorded "
                             f"{recorded.states[t]!r}")
