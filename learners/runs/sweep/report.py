"""``report.md`` of a study: the cells, the learner ratios, and the figures (under ``figures/``)."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from learners.runs.sweep import figures
from learners.runs.sweep.cells import Cell
from learners.runs.sweep.results import POOLED_KEYS, convergence_keys, pooled
from learners.runs.sweep.sweepfile import Sweep
from tlkit import jsonfile
from tlkit.files import atomic_write, ensure_directory

__all__ = ["write_report", "format_report"]


def _num(value: Any) -> str:
    if value is None:
        return "not reached"
    return f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"


def _convergence(row: Mapping[str, Any], key: str) -> str:
    if f"{key}_reached" not in row:
        return "-"
    reached = f"{row[f'{key}_reached']}/{row['seeds']}"
    median = row.get(f"{key}_median")
    if median is None:
        return f"not reached ({reached})"
    return f"{_num(median)} [{_num(row.get(f'{key}_q25'))}-{_num(row.get(f'{key}_q75'))}] ({reached})"


def _verify(row: Mapping[str, Any]) -> str:
    if "verify_probability" not in row:
        return "-"
    text = f"{row['verify_probability']:.4f} [{row['verify_ci_low']:.4f}, {row['verify_ci_high']:.4f}]"
    if row.get("verify_exact") is not None:
        text += f", exact {row['verify_exact']:.4f}"
    return text


def _show(value: Any) -> str:
    return value if isinstance(value, str) else jsonfile.dumps(value, sort_keys=True)


def _cells_table(rows: Sequence[Mapping[str, Any]], grid_keys: Sequence[str], keys: Sequence[str]) -> list[str]:
    verified = any("verify_probability" in r for r in rows)
    head = ["cell", "scenario", "algo", *grid_keys, "optimal", "satisfied", "reward aligned",
            *[f"{k}: median [IQR] (reached)" for k in keys], *(["verify: P [CI]"] if verified else [])]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        n = r["seeds"]
        optimal = "-" if r.get("seeds_optimal") is None else f"{r['seeds_optimal']}/{n}"
        satisfied = "-" if r.get("seeds_satisfied") is None else f"{r['seeds_satisfied']}/{n}"
        aligned = {True: "yes", False: "no", None: "-"}[r.get("reward_aligned")]
        cells = [f"`{r['cell']}`", r["scenario"], r["algo"], *[_show(r.get(k)) for k in grid_keys], optimal,
                 satisfied, aligned, *[_convergence(r, k) for k in keys], *([_verify(r)] if verified else [])]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return lines


def _ratio_table(ratios: Sequence[Mapping[str, Any]], grid_keys: Sequence[str]) -> list[str]:
    head = ["scenario", *grid_keys, "ratio", "of", "value [95% interval]", "reached"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in ratios:
        low = "0" if r["low"] is None else f"{r['low']:.3g}"
        high = "inf" if r["high"] is None else f"{r['high']:.3g}"
        value = "not reached" if r["ratio"] is None else f"{r['ratio']:.3g} [{low}, {high}]"
        reached = f"{r['numerator_reached']}/{r['seeds']} vs {r['denominator_reached']}/{r['seeds']}"
        cells = [r["scenario"], *[_show(r.get(k)) for k in grid_keys], f"{r['numerator']}/{r['denominator']}",
                 r["key"], value, reached]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return lines


def _bounds(value: Any, low: Any, high: Any) -> str:
    if value is None:
        return "not reached"
    return f"{_num(value)} [{_num(low) if low is not None else '0'}, {_num(high) if high is not None else 'inf'}]"


def _share_bounds(row: Mapping[str, Any]) -> str:
    low, high = row.get("share_optimal_low"), row.get("share_optimal_high")
    return "" if low is None or high is None else f" [{low:.0%}, {high:.0%}]"


def pooled_tables(across: Mapping[str, Sequence[Mapping[str, Any]]], grid_keys: Sequence[str]) -> list[str]:
    """The Markdown tables of :func:`~learners.runs.sweep.results.pooled`: per learner, then the ratios."""
    head = ["learner", *grid_keys, "scenarios", "reward aligned", "optimal (scenario, seed)",
            *[f"{k}: IQM [95%]" for k in POOLED_KEYS]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in across["learners"]:
        share = f"{r['seeds_optimal']}/{r['seeds']} ({r['share_optimal']:.0%}{_share_bounds(r)})" if r["seeds"] else "-"
        checked = r.get("scenarios_checked") or 0
        aligned = f"{r['scenarios_aligned']}/{checked}" if checked else "-"
        cells = [r["algo"], *[_show(r.get(k)) for k in grid_keys], r["scenarios"], aligned, share,
                 *[_bounds(r.get(f"{k}_iqm"), r.get(f"{k}_iqm_low"), r.get(f"{k}_iqm_high")) for k in POOLED_KEYS]]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    if across["ratios"]:
        head = ["ratio", *grid_keys, "of", "median over scenarios [95%]", "scenarios (left out)"]
        lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in across["ratios"]:
            value = "-" if not r["scenarios"] else _bounds(r["median"], r["low"], r["high"])
            cells = [f"{r['numerator']}/{r['denominator']}", *[_show(r.get(k)) for k in grid_keys], r["key"], value,
                     f"{r['scenarios']} ({r['left_out']})"]
            lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return lines


_POOLED_TEXT = ("Across scenarios: the scenarios whose reward design is aligned with the spec (`tlkit train`'s exact "
                "check: a return-maximizing policy reaches the optimum; of those checked); the share of (scenario, "
                "seed) whose final greedy policy is optimal, with a 95% "
                "bootstrap interval resampling scenarios, then seeds within each; the "
                "interquartile mean (IQM) of env steps to optimality over (scenario, seed), a never-converged seed "
                "counted as infinite, with a 95% bootstrap interval resampling scenarios, then seeds within each; "
                "and the median over scenarios of each scenario's ratio of the learners' median env steps, with a "
                "95% bootstrap interval resampling scenarios (a scenario where neither median is reached is left "
                "out). `learners.analysis.statistics` states the rules.")


def format_report(sweep: Sweep, cells: Sequence[Cell], rows: Sequence[Mapping[str, Any]],
                  ratios: Sequence[Mapping[str, Any]], keys: Sequence[str], figures: Sequence[str],
                  across: Mapping[str, Sequence[Mapping[str, Any]]] | None = None) -> str:
    """The Markdown text of ``report.md``."""
    seeds = "each scenario's" if sweep.seeds is None else f"{len(sweep.seeds)}"
    episodes = "each scenario's" if sweep.episodes is None else f"{sweep.episodes:,}"
    lines = [f"# Study: {Path(sweep.source).name}", "",
             f"{len(rows)} of {len(cells)} cells complete: {len(sweep.scenarios)} scenario(s) x "
             f"{len(sweep.algos)} learner(s) x {max(1, len(cells) // (len(sweep.scenarios) * len(sweep.algos)))} "
             f"grid combination(s); seeds per cell: {seeds}; episodes per seed: {episodes}.",
             "", "Medians and quartiles are over all seeds, a seed that never got there counted as later than "
             "every other; \"not reached\" where the quantile falls on such a seed. Each cell's run directory is "
             "`runs/<cell>/`.", "", "## Cells", "", *_cells_table(rows, sweep.grid_keys, keys), ""]
    if ratios:
        lines += ["## Ratios between learners", "",
                  "Median env steps of the first learner over the second's, with a bootstrap interval "
                  "(`learners.analysis.statistics.median_ratio_interval`, each learner's seeds resampled apart).", "",
                  *_ratio_table(ratios, sweep.grid_keys), ""]
    if across is not None and across["learners"] and len(sweep.scenarios) > 1:
        lines += ["## Across scenarios", "", _POOLED_TEXT, "", *pooled_tables(across, sweep.grid_keys), ""]
    if figures:
        lines += ["## Figures", "", *[f"![{name}](figures/{name})" for name in figures], ""]
    return "\n".join(lines)


def _save(figure, path: Path) -> None:
    # The figures are pyplot-free (matplotlib.figure.Figure): nothing to close, no backend chosen.
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", bbox_inches="tight", dpi=110)
    atomic_write(path, buffer.getvalue())


def _figures(folder: Path, sweep: Sweep, rows: Sequence[Mapping[str, Any]], ratios: Sequence[Mapping[str, Any]],
             keys: Sequence[str]) -> list[str]:
    metrics = [k for k in keys if k.rsplit(".", 1)[-1].startswith("steps_to")] or list(keys)
    names = []
    if rows and metrics:
        where = ensure_directory(folder / "figures")
        settings = ["scenario", "algo", *sweep.grid_keys]
        for dimension in sweep.grid_keys or ("algo",):
            name = f"by-{dimension.replace('.', '-')}.png"
            _save(figures.draw_dimension(rows, dimension, settings, metrics), where / name)
            names.append(name)
    if any(r["ratio"] is not None for r in ratios):
        _save(figures.draw_ratios(ratios, sweep.grid_keys), ensure_directory(folder / "figures") / "ratios.png")
        names.append("ratios.png")
    return names


def write_report(folder: Path, sweep: Sweep, cells: Sequence[Cell], rows: Sequence[Mapping[str, Any]],
                 ratios: Sequence[Mapping[str, Any]], summaries: Mapping[str, Mapping[str, Any]]) -> Path:
    """Write the figures and ``report.md`` for the complete cells; return the report's path."""
    keys: dict[str, None] = {}
    for cell in cells:
        if cell.id in summaries:
            keys.update(dict.fromkeys(convergence_keys(summaries[cell.id])))
    names = _figures(folder, sweep, rows, ratios, list(keys))
    across = pooled(cells, summaries, sweep.algos)
    return atomic_write(folder / "report.md",
                        format_report(sweep, cells, rows, ratios, list(keys), names, across) + "\n")
