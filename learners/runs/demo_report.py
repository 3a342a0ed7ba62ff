"""The demo's ``report.md``, assembled only from the files the demo's steps wrote (:mod:`learners.runs.demo`)."""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from learners.analysis.alignment import Alignment
from learners.analysis.optimum import assignment_makespan
from learners.analysis.statistics import censored_summary, median_ratio_interval
from learners.model.grid import GridGame
from learners.model.scenario import parse_stored_scenario
from learners.runs.demo import CRM, DESIGNS, SCALING, ablation_cells
from learners.spec.product import Product
from tlkit import __version__
from tlkit.files import atomic_write

__all__ = ["write_report"]

_PAPER_TRAJECTORY = "q0 -c/A1-> q3 -b/A2-> q6 -a/A1-> qf"


def write_report(root: Path, steps: Sequence[Any], timings: Mapping[str, float]) -> Path:
    """Write ``root/report.md`` from the demo's output files; return its path."""
    fsas = {name: _json(root / f"automata/{name}/fsa.json") for name in ("paper", "example3")}
    runs = {algo: _json(root / f"runs/{algo}/summary.json") for algo in ("centralized", "semi")}
    checks = {
        (algo, scenario): _json(root / f"verify/{algo}-{scenario}/report.json")
        for algo in runs for scenario in ("paper", "paper-slip")
    }
    ablation = {cell: _json(root / f"runs/ablation/{'-'.join(cell)}/summary.json") for cell in ablation_cells()}
    scaling = {name: _json(root / f"runs/{name}-semi/summary.json") for name in SCALING}
    sections = [
        _header(runs, timings),
        _claims(runs, checks),
        _automata(fsas),
        _learning(runs),
        _designs(runs, ablation),
        _scaling(root, scaling),
        _verification(checks),
        _reproduce(steps),
    ]
    return atomic_write(root / "report.md", "\n\n".join(sections) + "\n")


def _json(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text(encoding="utf-8"))


def _header(runs: Mapping[str, dict], timings: Mapping[str, float]) -> str:
    versions = next(iter(runs.values())).get("versions", {})
    listed = ", ".join(f"{k} {v}" for k, v in sorted(versions.items()))
    return (
        "# tlkit demo: automata-guided semi-decentralized multi-agent Q-learning\n\n"
        "The experiment of Sun, Li and Belta (§V), run end to end by `tlkit demo` "
        f"on {time.strftime('%Y-%m-%d')} in {sum(timings.values()):.0f} s "
        f"({platform.machine()}, {listed or 'tlkit ' + __version__}). "
        "Every number below names the file it was read from; section 7 lists the commands."
    )


def _iqr(values: Sequence[Any]) -> str:
    return censored_summary(values)


def _share(values: Sequence[Any], target: Any) -> str:
    hits = sum(1 for v in values if v is not None and v == target)
    return f"{hits}/{len(values)}"


def _claims(runs: Mapping[str, dict], checks: Mapping[tuple[str, str], dict]) -> str:
    cen, semi = runs["centralized"], runs["semi"]
    lines = [
        "## 1. The paper's claims beside the measured values\n",
        "| claim (paper §V) | paper | measured | from |",
        "|---|---|---|---|",
        f"| Q-table entries, centralized vs semi-decentralized | 80,000 vs 1,600 | "
        f"{cen['table_entries']:,} vs {semi['table_entries']:,} | `runs/*/summary.json` `table_entries` |",
        f"| both learners find the optimal solution | yes | greedy makespan = optimal "
        f"({cen['optimal_makespan']}) in {_share(cen['greedy_makespan'], cen['optimal_makespan'])} centralized and "
        f"{_share(semi['greedy_makespan'], semi['optimal_makespan'])} semi-decentralized seeds | "
        "`runs/*/summary.json` `greedy_makespan`, `optimal_makespan` |",
        f"| automaton trajectory | `{_PAPER_TRAJECTORY}` | centralized `{cen['automaton_trajectory']}`, "
        f"semi `{semi['automaton_trajectory']}` (seed 0) | `runs/*/summary.json` `automaton_trajectory` |",
    ]
    k = semi.get("convergence_k", 20)
    for key, label in (("steps_to_optimal", "optimality, stable to the end"),
                       ("steps_to_optimal_k", f"optimality, first of {k} in a row"),
                       ("steps_to_satisfy", "satisfaction, stable to the end"),
                       ("steps_to_satisfy_k", f"satisfaction, first of {k} in a row")):
        ratio = _ratio_text(cen.get(key, []), semi.get(key, []))
        lines.append(
            f"| semi-decentralized needs about a quarter of the experience (env steps to {label}; "
            f"centralized / semi) | ≈ 4 | {ratio} | `runs/*/summary.json` `{key}` |"
        )
    exact = [checks[(algo, "paper")].get("exact_probability") for algo in runs]
    lines.append(
        "| the learned policies satisfy the spec | yes | exact probability on `paper`: "
        + ", ".join(f"{algo} {_prob(p)}" for algo, p in zip(runs, exact, strict=True))
        + " | `verify/*-paper/report.json` `exact_probability` |"
    )
    return "\n".join(lines)


def _ratio_text(numerator: Sequence[Any], denominator: Sequence[Any], *, explain: bool = True) -> str:
    if not numerator or not denominator:
        return "no seeds"
    text = median_ratio_interval(numerator, denominator).text()
    return text + (" (ratio of medians over seeds, never-converged seeds censored; 95% bootstrap interval)"
                   if explain else "")


def _prob(p: Any) -> str:
    return "–" if p is None else f"{p:.6f}"


def _automata(fsas: Mapping[str, dict]) -> str:
    lines = [
        "## 2. Automata (Figs. 4 and 1)\n",
        "| formula | states | edges | co-safe | terminal | file |",
        "|---|---|---|---|---|---|",
    ]
    for name, fsa in fsas.items():
        props = fsa["properties"]
        lines.append(
            f"| `{fsa['formula']}` | {props['n_states']} ({', '.join(s if isinstance(s, str) else s['name'] for s in fsa['states'])}) | "
            f"{props['n_edges']} | {_yes(props['cosafe'])} | {_yes(props['terminal'])} | `automata/{name}/fsa.json` |"
        )
    lines += [
        "",
        "![FSA of F a & F b & F c (Fig. 4)](automata/paper/fsa.png)",
        "",
        "![FSA of F p2 & (!p2 U p1) (Fig. 1)](automata/example3/fsa.png)",
    ]
    return "\n".join(lines)


def _yes(flag: bool) -> str:
    return "yes" if flag else "no"


def _learning(runs: Mapping[str, dict]) -> str:
    cen, semi = runs["centralized"], runs["semi"]
    rows = [
        ("Q-table entries per seed", lambda r: f"{r['table_entries']:,}", "table_entries"),
        ("seeds", lambda r: str(len(r["seeds"])), "seeds"),
        ("episodes per seed", lambda r: f"{r['episodes']:,}", "episodes"),
        ("optimal makespan (breadth-first search)", lambda r: str(r["optimal_makespan"]), "optimal_makespan"),
        ("seeds whose greedy policy is optimal", lambda r: _share(r["greedy_makespan"], r["optimal_makespan"]),
         "greedy_makespan"),
        ("episodes to stable satisfaction, median (IQR)", lambda r: _iqr(r["episodes_to_satisfy"]),
         "episodes_to_satisfy"),
        ("env steps to stable satisfaction, median (IQR)", lambda r: _iqr(r["steps_to_satisfy"]), "steps_to_satisfy"),
        ("episodes to stable optimality, median (IQR)", lambda r: _iqr(r["episodes_to_optimal"]),
         "episodes_to_optimal"),
        ("env steps to stable optimality, median (IQR)", lambda r: _iqr(r.get("steps_to_optimal", [])),
         "steps_to_optimal"),
        ("env steps per second, all seeds together", lambda r: f"{r['env_steps_per_second']:,.0f}",
         "env_steps_per_second"),
    ]
    lines = [
        "## 3. Learning on the built-in scenario `paper` (Figs. 3, 5, 6)\n",
        "| | centralized (4.13) | semi-decentralized (Alg. 1) | `runs/*/summary.json` key |",
        "|---|---|---|---|",
    ]
    lines += [f"| {label} | {get(cen)} | {get(semi)} | `{key}` |" for label, get, key in rows]
    lines += ["", "Settings (`runs/*/summary.json` `hyperparameters`):", ""]
    for algo, run in runs.items():
        lines.append(f"- {algo}: `{json.dumps(run['hyperparameters'], sort_keys=True)}`")
    for algo, title in (("centralized", "centralized Q-learning (Figs. 3b, 5)"),
                        ("semi", "semi-decentralized Q-learning (Figs. 3c, 6)")):
        lines += ["", f"![Greedy trajectories, {title}](runs/{algo}/trajectory.svg)",
                  "", f"![Episode reward, {title}](runs/{algo}/curves.svg)"]
    return "\n".join(lines)


def _designs(runs: Mapping[str, dict], ablation: Mapping[tuple[str, str, str], dict]) -> str:
    cen = runs["centralized"]
    k = cen.get("convergence_k", 20)
    dense = ablation[("dense", "crm-off", "centralized")]
    episodes = {run["episodes"] for run in ablation.values()}
    lines = [
        "## 4. Reward designs × counterfactual updates × learner, both convergence rules\n",
        "The paper's literal design, the robustness value of the progress guard as the reward (eq. 3.10): "
        f"{_alignment(dense)} (`runs/ablation/dense-crm-off-centralized/summary.json` `alignment`). "
        "The shipped design (`runs/*/summary.json` `reward`, `hyperparameters`): "
        f"`{json.dumps(cen['reward'], sort_keys=True)}`, {_alignment(cen)}; CRM "
        + ", ".join(f"{algo} {_on(run)}" for algo, run in runs.items()) + ".\n",
        "Each ablation cell is `tlkit train paper` with the shipped learning settings (per-learner "
        "α, ε schedule and initial values) and only the reward design and CRM replaced, "
        f"{', '.join(f'{e:,}' for e in sorted(episodes))} episodes per seed. Env steps to optimality: "
        "median [IQR] over seeds, never-converged seeds censored (counted, never dropped); ratio: "
        "centralized / semi of the medians with a 95% bootstrap interval resampling each learner's seeds; "
        f"stable = optimal at every later greedy check, K-rule = the first of {k} optimal checks in a row.\n",
    ]
    header = ["reward design", "CRM", "learner", "seeds optimal", "env steps to optimality, stable",
              f"env steps to optimality, first of {k} in a row", "centralized / semi, stable",
              "centralized / semi, K-rule", "reward-optimal policy optimal?", "from"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    rows = [("shipped", _on(run), algo, run, f"runs/{algo}") for algo, run in runs.items()]
    rows += [(DESIGNS[design][0], CRM[crm][0], algo, run, f"runs/ablation/{design}-{crm}-{algo}")
             for (design, crm, algo), run in ablation.items()]
    by_cell = {(label, crm, algo): run for label, crm, algo, run, _ in rows}
    for label, crm, algo, run, folder in rows:
        ratios = ["", ""]
        other = by_cell.get((label, crm, "centralized")) if algo == "semi" else None
        if other is None and algo == "semi":  # the shipped row: the shipped centralized learner
            other = runs["centralized"]
        if other is not None:
            ratios = [_ratio_text(other[key], run[key], explain=False)
                      for key in ("steps_to_optimal", "steps_to_optimal_k")]
        lines.append(f"| {label} | {crm} | {algo} | {_share(run['greedy_makespan'], run['optimal_makespan'])} | "
                     f"{_iqr(run['steps_to_optimal'])} | {_iqr(run['steps_to_optimal_k'])} | {ratios[0]} | "
                     f"{ratios[1]} | {_aligned(run)} | `{folder}/summary.json` |")
    return "\n".join(lines)


def _on(run: Mapping[str, Any]) -> str:
    return "on" if run["hyperparameters"].get("crm") else "off"


def _aligned(run: Mapping[str, Any]) -> str:
    record = run.get("alignment") or {}
    if not record.get("checked"):
        return "not checked"
    return "yes" if record.get("aligned") else "no"


def _scaling(root: Path, scaling: Mapping[str, dict]) -> str:
    lines = [
        "## 5. Larger teams: the semi-decentralized learner beside the exact optimum\n",
        "The optimal makespan is exact: breadth-first search over the product when it fits "
        "(`summary.json` `optimal_makespan`), else the exact assignment search for a conjunction of `F` tasks "
        "(`learners.analysis.optimum.assignment_makespan` on the run's `scenario.json`).\n",
        "| scenario | agents | table entries | optimal makespan | greedy makespans (seeds) | seeds optimal | "
        "seeds satisfied | env steps to optimality, stable | from |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, run in scaling.items():
        optimum, how = _optimum(root / f"runs/{name}-semi", run)
        greedy = run["greedy_makespan"]
        spans = [g for g in greedy if g is not None]
        counted = ", ".join(f"{v} ({spans.count(v)})" for v in sorted(set(spans))) or "none"
        optimal_seeds = "–" if optimum is None else _share(greedy, optimum)
        steps = _iqr(run["steps_to_optimal"]) if run["optimal_makespan"] is not None else "–"
        agents = len(_json(root / f"runs/{name}-semi/scenario.json")["agents"])
        lines.append(f"| `{name}` | {agents} | {run['table_entries']:,} | {optimum} ({how}) | {counted} | "
                     f"{optimal_seeds} | {len(spans)}/{len(greedy)} | {steps} | `runs/{name}-semi/summary.json` |")
    return "\n".join(lines)


def _optimum(folder: Path, run: Mapping[str, Any]) -> tuple[int | None, str]:
    if run["optimal_makespan"] is not None:  # summary.json names its method (runs written before it: BFS only)
        return run["optimal_makespan"], "assignment search" if run.get("optimal_method") == "assignment" else "BFS"

    scenario = parse_stored_scenario(_json(folder / "scenario.json"), source=str(folder / "scenario.json"))
    found = assignment_makespan(Product(GridGame(scenario)))
    return found, "assignment search" if found is not None else "not computed"


def _alignment(run: Mapping[str, Any]) -> str:
    record = run.get("alignment")
    return "alignment not recorded" if record is None else Alignment(**record).text()


def _verification(checks: Mapping[tuple[str, str], dict]) -> str:
    lines = [
        "## 6. Verification of the greedy policies\n",
        "Each policy is rolled out per seed; every trace is judged by the automaton and by the robustness of the "
        "spec, which must agree. The exact probability comes from the Markov chain the policy induces on joint "
        "positions × automaton states; the optimal one from value iteration over joint actions.\n",
        "| policy | scenario | episodes | satisfied | probability | 95% CI | exact | optimal | disagreements | from |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (algo, scenario), r in checks.items():
        low, high = r["ci"]
        lines.append(
            f"| {algo} | {scenario} | {r['episodes']:,} | {r['satisfied']:,} | {r['probability']:.4f} | "
            f"[{low:.6f}, {high:.6f}] | {_prob(r.get('exact_probability'))} | {_prob(r.get('optimal_probability'))} | "
            f"{r['disagreements']} | `verify/{algo}-{scenario}/report.json` |"
        )
    lines.append("\nPer-seed tables, failing traces and the worst trace's figure are in `verify/*/`.")
    return "\n".join(lines)


def _reproduce(steps: Sequence[Any]) -> str:
    lines = ["## 7. Reproduce\n", "From this folder, with tlkit installed (`make demo` does all of it):", "", "```sh"]
    lines += [step.command for step in steps]
    lines += ["```", "", "Each command's own output is in `logs/`."]
    return "\n".join(lines)
