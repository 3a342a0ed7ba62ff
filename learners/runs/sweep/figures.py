"""Figures of a study: each convergence figure along one grid dimension, and the learner ratios.

Pure renderers: rows in, a :class:`matplotlib.figure.Figure` out. matplotlib's object API only
(no pyplot, no global backend switch, as :mod:`learners.model.drawing`); matplotlib is imported
inside the functions, so importing this module costs nothing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from learners.model.drawing import colors, new_axes
from tlkit import jsonfile

__all__ = ["draw_dimension", "draw_ratios"]

_TICKS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)


def _in_view(tick: float, entries) -> bool:
    low = min([e["low"] or e["ratio"] for e in entries] + [1.0])
    high = max([e["high"] or e["ratio"] for e in entries] + [1.0])
    return low / 1.5 <= tick <= high * 1.5


def _text(value: Any) -> str:
    return value if isinstance(value, str) else jsonfile.dumps(value, sort_keys=True)


def draw_dimension(rows: Sequence[Mapping[str, Any]], dimension: str, settings: Sequence[str],
                   metrics: Sequence[str]):
    """Median and inter-quartile range of each metric against the values of ``dimension``.

    Args:
        rows: results rows (:func:`learners.runs.sweep.results.cell_row`).
        dimension: the column along the x axis (a grid key, or ``algo``).
        settings: the columns that tell cells apart; all but ``dimension`` make the series.
        metrics: convergence keys (``steps_to_optimal``); a panel each, from the rows'
            ``KEY_median`` / ``_q25`` / ``_q75`` / ``_reached`` columns.

    Returns:
        The figure.
    """
    values = list(dict.fromkeys(_text(r.get(dimension)) for r in rows))
    others = [s for s in settings if s != dimension]
    series: dict[str, list[Mapping[str, Any]]] = {}
    for row in rows:
        series.setdefault(", ".join(f"{_text(row.get(s))}" for s in others) or "all", []).append(row)
    from matplotlib.figure import Figure

    palette = colors()
    figure = Figure(figsize=(5.2 * len(metrics) + 1.5, 3.8))
    axes = figure.subplots(1, len(metrics), squeeze=False)
    figure.subplots_adjust(wspace=0.35)
    for ax, metric in zip(axes[0], metrics, strict=True):
        for k, (label, members) in enumerate(series.items()):
            xs, ys, low, high = [], [], [], []
            for row in members:
                median = row.get(f"{metric}_median")
                if median is None:
                    continue
                x = values.index(_text(row.get(dimension))) + (k - (len(series) - 1) / 2) * 0.06
                q25, q75 = row.get(f"{metric}_q25"), row.get(f"{metric}_q75")
                xs.append(x)
                ys.append(median)
                low.append(median - (q25 if q25 is not None else median))
                high.append((q75 if q75 is not None else median) - median)
            color = palette[k % len(palette)]
            ax.errorbar(xs, ys, yerr=[low, high], color=color, marker="o", capsize=3, label=label)
        ax.set_xticks(range(len(values)))
        ax.set_xticklabels(values)
        ax.set_xlabel(dimension)
        ax.set_ylabel(f"{metric} (median, IQR)")
        ax.grid(alpha=0.3)
    axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small", title=", ".join(others))
    figure.suptitle(f"by {dimension} (points missing: more than half of the seeds never got there)",
                    fontsize="medium")
    return figure


def draw_ratios(ratios: Sequence[Mapping[str, Any]], grid_keys: Sequence[str]):
    """Each learner ratio with its bootstrap interval (log scale; 1 = the same experience).

    Args:
        ratios: entries of :func:`learners.runs.sweep.results.ratios`.
        grid_keys: the grid columns that name a setting.

    Returns:
        The figure.
    """
    shown = [r for r in ratios if r.get("ratio") is not None]
    ax = new_axes(7.5, 0.45 * max(len(shown), 1) + 1.4)
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter

    palette = colors()
    labels = []
    for y, entry in enumerate(shown):
        setting = ", ".join([str(entry["scenario"])] + [f"{k}={_text(entry.get(k))}" for k in grid_keys])
        labels.append(f"{entry['numerator']}/{entry['denominator']} {entry['key']}: {setting}")
        ratio = entry["ratio"]
        low = entry["low"] if entry["low"] is not None else ratio  # unbounded sides drawn without a bar
        high = entry["high"] if entry["high"] is not None else ratio
        ax.errorbar([ratio], [y], xerr=[[ratio - low], [high - ratio]], fmt="o", capsize=3,
                    color=palette[y % len(palette)])
    ax.axvline(1.0, color="0.4", linewidth=1, linestyle="--")
    ax.set_yticks(range(len(shown)))
    ax.set_yticklabels(labels, fontsize="small")
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(FixedLocator([t for t in _TICKS if _in_view(t, shown)] or [1.0]))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda t, _: f"{t:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("ratio of median env steps (bootstrap 95% interval)")
    ax.invert_yaxis()
    ax.grid(alpha=0.3, axis="x")
    return ax.figure
