"""Human-readable forms of a :class:`~verify.results.Report`: a terminal table and Markdown.

``write_report(report, folder)`` writes ``report.md``, ``report.json``, ``failures.json``
(every recorded failing trace, step by step), ``traces.csv`` (every trace's verdict, robustness
and length) and the worst trace's figure (``worst.svg`` on the grid when the model is one, ``worst.png``
its robustness step by step in a user's environment; a trace file's report has none), as one folder
that appears whole (built aside, then moved into place).
The JSON files are strict JSON: a non-finite robustness is ``null``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tlkit.files import atomic_write, staged_directory
from verify.figure import save_robustness_figure, save_trace_figure
from verify.results import Report, TraceRecord, Verdict, ViolationRecord, dumps

__all__ = ["format_table", "format_markdown", "write_report", "traces_csv"]

_COLUMNS = ("", "episodes", "satisfied", "probability", "CI", "mean rho", "min rho", "disagree", "exact", "optimal")


def _columns(report: Report, unit: str = "") -> tuple[str, ...]:
    """The table's header: the optimum is the best any policy achieves within the horizon, and says so."""
    return _COLUMNS[:-1] + (f"optimal within {report.aggregate.horizon}{unit}",)


def _fmt(value: float | None, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _row(v: Verdict) -> tuple[str, ...]:
    ci = f"[{v.ci.low:.4f}, {v.ci.high:.4f}]"
    return (v.label, str(v.episodes), str(v.satisfied), f"{v.probability:.4f}", ci, f"{v.mean_robustness:.3g}",
            f"{v.min_robustness:.3g}", str(v.disagreements), _fmt(v.exact_probability), _fmt(v.optimal_probability))


def _rows(report: Report) -> list[tuple[str, ...]]:
    rows = [_row(v) for v in report.verdicts]
    if len(report.verdicts) > 1:
        rows.append(_row(report.aggregate))
    return rows


def _sprt_lines(report: Report) -> list[str]:
    lines = []
    for v in report.verdicts:
        s = v.sprt
        if s is not None:
            lines.append(f"SPRT {v.label}: {s.decision} after {s.samples} episodes "
                         f"(p >= {s.threshold:g}, indifference ±{s.indifference:g}, alpha={s.alpha:g}, beta={s.beta:g})")
    return lines


def _notes(report: Report) -> list[str]:
    notes = [f"{v.label}: {v.exact_note}" for v in report.verdicts if v.exact_note]
    notes += [f"{v.label}: induced chain with {v.chain_states:,} states, {v.chain_transitions:,} transitions"
              for v in report.verdicts if v.chain_states is not None]
    return notes


def _spread(report: Report) -> list[str]:
    """The spread of the traces' robustness, per verdict (every trace is in ``traces.csv``)."""
    lines = []
    for v in report.verdicts:
        if v.traces is not None and v.traces.robustness.size:
            q = np.quantile(v.traces.robustness, [0.0, 0.05, 0.5, 0.95, 1.0])
            lines.append(f"{v.label}: robustness per trace (traces.csv): min {q[0]:.3g}, 5% {q[1]:.3g}, "
                         f"median {q[2]:.3g}, 95% {q[3]:.3g}, max {q[4]:.3g}")
    return lines


def traces_csv(report: Report) -> str:
    """One row per trace: ``policy,trace,accepted,robustness,length,first_accept``, and ``seed``
    (the seed its environment was reset with) when the episodes ran in a user's environment.

    ``first_accept`` is empty where it means nothing (:attr:`verify.results.TraceRecord.first_accept`).
    """
    seeded = any(v.seeds is not None for v in report.verdicts if v.traces is not None)
    rows = ["policy,trace,accepted,robustness,length,first_accept" + (",seed" if seeded else "")]
    for v in report.verdicts:
        if v.traces is None:
            continue
        t = v.traces
        seeds = [f",{s}" for s in v.seeds.tolist()] if seeded and v.seeds is not None else [","[:int(seeded)]] * t.accepted.size
        rows += [f"{v.label},{i},{int(a)},{r!r},{n},{f if f >= 0 else ''}{s}" for i, (a, r, n, f, s) in
                 enumerate(zip(t.accepted.tolist(), t.robustness.tolist(), t.lengths.tolist(), t.first_accept.tolist(),
                               seeds, strict=True))]
    return "\n".join(rows) + "\n"


def format_table(report: Report) -> str:
    """A fixed-width table with one row per seed (and the aggregate), then the decision."""
    rows = [_columns(report)] + _rows(report)
    widths = [max(len(r[i]) for r in rows) for i in range(len(_COLUMNS))]
    lines = [f"spec: {report.spec}    source: {report.source}    horizon: {report.aggregate.horizon}",
             f"confidence: {report.aggregate.ci.confidence:g}"]
    for r in rows:
        lines.append("  ".join(cell.rjust(w) if i else cell.ljust(w) for i, (cell, w) in enumerate(zip(r, widths, strict=True))))
    lines += _sprt_lines(report) + _notes(report)
    lines.append(f"verdict: {'HOLDS' if report.holds else 'DOES NOT HOLD'} ({report.reason})")
    return "\n".join(lines)


def _where(cells, width: int | None) -> str:
    """An agent's cells as ``(row, col)`` pairs on a grid of ``width`` columns, else as indices."""
    if width is None:
        return str(cells.tolist())
    return " ".join(f"({int(c) // width}, {int(c) % width})" for c in cells)


def _trace_table(record: TraceRecord, width: int | None = None) -> list[str]:
    props = record.proposition_names
    column = "position (row, col) | " if width is not None else "position | "
    head = "| step | " + (column if record.positions is not None else "") + "holds | state | " + \
        " | ".join(f"rho {p}" for p in props) + " | rho spec (suffix) |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for t, state in enumerate(record.states):
        where = f"{_where(record.positions[t], width)} | " if record.positions is not None else ""
        rob = " | ".join(f"{x:.3g}" for x in record.proposition_robustness[t])
        lines.append(f"| {t} | {where}{' '.join(record.valuations[t]) or '-'} | {state} | {rob} | "
                     f"{record.spec_robustness[t]:.3g} |")
    return lines


def _cause(report: Report) -> str:
    """Why robustness and automaton disagree: the report's diagnosis, else what can be said without the automaton."""
    if report.disagreement_cause:
        return report.disagreement_cause
    return ("the sign theorem rules this out between a formula and its own automaton: either the automaton is not "
            "its formula's (a file edited by hand), or the valuation or the robustness is wrong")


def _violation_table(record: ViolationRecord, width: int | None) -> list[str]:
    lines = ["| step | position | state | probability of the move |", "|---|---|---|---|"]
    for t, state in enumerate(record.states):
        cells = record.positions[t]
        where = _where(cells, width) if (cells >= 0).all() else "-"
        lines.append(f"| {t} | {where} | {state} | {record.step_probabilities[t]:.6g} |")
    return lines


def _violation_lines(report: Report, width: int | None) -> list[str]:
    """The most probable violating path of the induced chain, per verdict with an exact analysis."""
    lines: list[str] = []
    for v in report.verdicts:
        if v.exact_probability is None:
            continue
        name = f" ({v.label})" if len(report.verdicts) > 1 else ""
        if v.violation is None:
            lines += ["", f"## Most probable violating path{name}", "",
                      f"None: every path of the induced chain satisfies the spec within {v.horizon} steps."]
            continue
        record = v.violation
        lines += ["", f"## Most probable violating path{name}", "",
                  f"Probability {record.probability:.6g} (log {record.log_probability:.6g}), {len(record.states)} "
                  f"positions, of the induced chain's paths of {v.horizon} moves that violate the spec (together "
                  f"{1 - v.exact_probability:.6g}); in the trap, the most probable cell of those that lead into it.", ""]
        lines += _violation_table(record, width)
    return lines


def format_markdown(report: Report, figure: str | None = None, width: int | None = None) -> str:
    """The Markdown report: summary table, decision, settings, disagreements and the worst trace.

    ``width`` (the grid's columns, when the model is a grid) prints positions as (row, col).
    """
    lines = ["# Verification report", "", f"- spec: `{report.spec}`", f"- source: `{report.source}`",
             f"- horizon: {report.aggregate.horizon} moves", f"- requested probability: "
             f"{'every trace' if report.min_probability is None else report.min_probability}",
             f"- **verdict: {'holds' if report.holds else 'does not hold'}** — {report.reason}"]
    props = report.settings.get("propositions") or {}
    if any(name != text for name, text in props.items()):
        lines.append("- propositions: " + ", ".join(f"`{name}` = `{text}`" for name, text in props.items()))
    lines.append("")
    lines += ["| " + " | ".join(c or "policy" for c in _columns(report, " steps")) + " |", "|" + "---|" * len(_COLUMNS)]
    lines += ["| " + " | ".join(r) + " |" for r in _rows(report)]
    lines += [""] + [f"- {line}" for line in _sprt_lines(report) + _notes(report) + _spread(report)]
    disagreements = [r for v in report.verdicts for r in v.failures if r.kind == "disagreement"]
    if disagreements:
        lines += ["", "## DISAGREEMENTS (robustness sign vs automaton)", "",
                  f"{len(disagreements)} recorded: {_cause(report)}.", ""]
        for record in disagreements[:3]:
            lines += [f"### trace {record.index}: rho = {record.robustness:.6g}, accepted = {record.accepted}", ""]
            lines += _trace_table(record, width) + [""]
    lines += _violation_lines(report, width)
    worst = report.aggregate.worst
    if worst is not None:
        lines += ["", f"## Worst trace (#{worst.index}, {worst.kind}, rho = {worst.robustness:.6g})", ""]
        lines += ([f"![worst trace]({figure})", ""] if figure else []) + _trace_table(worst, width)
    lines += ["", "## Settings", "", "```json", dumps(report.settings, indent=2), "```", ""]
    return "\n".join(lines)


def write_report(report: Report, folder: str | Path, model=None, *, force: bool = False) -> list[Path]:
    """Write ``report.md``, ``report.json``, ``failures.json``, ``traces.csv`` and the figure as the folder ``folder``.

    The folder is built aside and moved into place in one step (:func:`tlkit.files.staged_directory`):
    an interruption leaves the complete folder or none, never a folder with some of the files.

    Args:
        model: the model (its grid layout draws ``worst.svg``); default ``report.model``.
        force: replace an existing non-empty ``folder`` as a whole (no file of an earlier report survives).

    Raises:
        OutputExistsError: ``folder`` exists, is not empty, and ``force`` is false (before anything is written).
    """
    target = Path(folder)
    with staged_directory(target, force=force) as stage:
        names = [path.name for path in _write_files(report, stage, model if model is not None else report.model)]
    return [target / name for name in names]


def _write_files(report: Report, folder: Path, model) -> list[Path]:
    failures = {"format": "tlkit-verify-failures", "version": 1, "spec": report.spec,
                "traces": {v.label: [r.to_dict() for r in v.failures] for v in report.verdicts}}
    written = [atomic_write(folder / "failures.json", dumps(failures, indent=1) + "\n"),
               atomic_write(folder / "report.json", dumps(report.to_dict(), indent=1) + "\n"),
               atomic_write(folder / "traces.csv", traces_csv(report))]
    figure = None
    worst = report.aggregate.worst
    layout = getattr(model, "layout", None) if model is not None else None
    grid = layout is not None and hasattr(layout, "width") and hasattr(layout, "height")
    if worst is not None and worst.positions is not None and grid:
        written.append(save_trace_figure(worst, layout, folder / "worst.svg"))
        figure = "worst.svg"
    elif worst is not None and "env" in report.settings:  # a user's environment: its robustness step by step
        written.append(save_robustness_figure(worst, folder / "worst.png"))
        figure = "worst.png"
    width = int(layout.width) if grid and layout is not None else None
    written.append(atomic_write(folder / "report.md", format_markdown(report, figure, width)))
    return written
