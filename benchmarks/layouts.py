"""Benchmark of learning settings on a set of layouts: both learners on every layout, pooled across them.

The layouts are random two-agent grids drawn from one distribution (``learners/layouts/``, made by
``benchmarks/make_layouts.py``, a copy of the generator in ``../shared/layouts/``: 5-7 x 5-7 grids, 1-4 obstacle cells, sites a/b/c, A1 serves a
and c, A2 b and c). Their files carry no ``[learning]`` or ``[reward]`` table, so by default this
measures tlkit's defaults; ``--set KEY=VALUE`` (a dotted scenario key, TOML value) changes a setting
on every layout, as if the file said it (``--set 'defaults="algorithm-1"'``: the dataclasses' defaults, Algorithm
1 as written, for the keys not set). Prints tables; not a timed test. From the repository root:

    .venv/bin/python benchmarks/layouts.py                        # learners/layouts/train, 3 seeds
    .venv/bin/python benchmarks/layouts.py --layouts learners/layouts/heldout --seeds 5
    .venv/bin/python benchmarks/layouts.py --seeds 10 --layouts learners/layouts/train learners/layouts/heldout  # pooled
    .venv/bin/python benchmarks/layouts.py --set 'defaults="algorithm-1"' --set learning.crm=true
    .venv/bin/python benchmarks/layouts.py --alignment-only --set 'reward.mode="sparse"'   # no training

Each seed stops as ``tlkit train``'s do, once its greedy policy has been optimal for the settled window
in a row (``--set 'learning.stop="never"'`` trains every episode, as the figures in docs/studies.md
before "Exploration that starts again" were measured).
Per layout and learner: the seeds whose final greedy policy is optimal, and the medians over seeds
of env steps and wall time to optimality (never-converged seeds censored: a median is "-" when
half or more never got there), under both convergence rules ``tlkit train`` reports (stable: the
policy stays optimal; K: K optimal checks in a row); then the semi / centralized ratio of those
medians per layout. Pooled: the share of (layout, seed) optimal per learner (with a bootstrap interval: layouts, then
seeds resampled), the interquartile
mean of env steps to optimality over (layout, seed) with a bootstrap interval (layouts, then seeds
resampled), and the median over layouts of the per-layout ratios with a bootstrap interval over
layouts, for steps and for wall time. A layout where neither learner's median is reached has no
ratio and is left out of the median (counted). Wall time to optimality is a seed's env steps to
optimality times its learner's seconds per env step on that layout (the kernels train all seeds
of a call together, so a seed's own time is not measured apart). Beside the joint optimum, each layout's best own-state plan (``benchmarks/own_state_plans.py``:
the shortest plan in which each agent's action depends only on its own cell and the automaton
state, the best a table of Algorithm 1 can hold) and the semi seeds that end at it; "optimal"
stays the joint optimum. Beside them, the makespan of a return-maximizing policy of the layout's reward
design (``rwd``, :func:`learners.analysis.alignment.alignment_for` at the centralized learner's discount:
"x" when no return-maximizing policy satisfies the spec): where it exceeds the optimum the design is
misaligned there and no learner that maximizes its return ends optimal; pooled, the layouts where it is
aligned and the share optimal on those. Each learner first trains one
episode of the first layout untimed, so the compilation of its kernels is not counted in the
first layout's seconds.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from learners.analysis.alignment import alignment_for  # noqa: E402
from learners.analysis.convergence import run_metrics  # noqa: E402
from learners.analysis.optimum import optimal_makespan  # noqa: E402
from learners.analysis.statistics import (  # noqa: E402
    censored_median,
    iqm_interval,
    median_interval,
    ratio_of_medians,
    share_interval,
)
from learners.model.grid import GridGame  # noqa: E402
from learners.model.scenario import load_scenario  # noqa: E402
from learners.runs.rundir import LEARNERS  # noqa: E402
from learners.spec.product import Product  # noqa: E402
from tlkit.commands.arguments import setting  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ALGOS = ("centralized", "semi")
RULES = {"stable": "steps_to_optimal", "K": "steps_to_optimal_k"}


def layout_scenarios(folder: Path, seeds: int, episodes: int | None, changes: list[tuple[str, object]]):
    """Each layout of ``folder`` as a scenario with ``seeds`` seeds (and ``episodes``, the changes applied)."""
    out = []
    for path in sorted(folder.glob("*.toml")):
        scenario = load_scenario(path, changes)  # a change means what the same key in the file means
        scenario = scenario.with_changes(seeds=tuple(range(seeds)))
        if episodes is not None:
            scenario = scenario.with_changes(episodes=episodes)
        out.append(scenario)
    return out


def train_layout(scenario) -> dict:
    """Both learners on one layout: per learner the per-seed metrics and seconds per env step."""
    from benchmarks.own_state_plans import JointGraph, best_own_plan  # here: that module imports this one

    game = GridGame(scenario)
    product = Product(game)
    optimal = optimal_makespan(product)
    own = None if optimal is None else best_own_plan(JointGraph(product), optimal, 2_000_000, 4)
    out = {"name": scenario.name, "optimal": optimal, "own": own[0] if own is not None and own[1] else None}
    learners = {algo: LEARNERS[algo](game) for algo in ALGOS}
    alignment = _alignment(product, learners["centralized"])
    out["aligned"] = alignment.aligned if alignment.checked else None
    out["reward_best"] = alignment.reward_optimal_makespan
    for algo, learner in learners.items():
        result = learner.train(list(scenario.seeds), stop=learner.hyperparameters.command_stop(), optimum=optimal)
        metrics = run_metrics(result, optimal)
        steps = int(result.episode_steps.sum())
        out[algo] = {"metrics": metrics, "seconds": result.seconds, "per_step": result.seconds / max(steps, 1),
                     "optimal": sum(g == optimal for g in metrics["greedy_makespan"]),
                     "flags": [g == optimal for g in metrics["greedy_makespan"]],
                     "own": sum(g == out["own"] for g in metrics["greedy_makespan"]),
                     "seeds": len(result.seeds)}
    return out


def _alignment(product, centralized):
    """The layout's reward alignment, at the centralized learner's discount (as ``tlkit train`` checks it)."""
    return alignment_for(product, centralized.hyperparameters.gamma)


def alignment_report(scenarios) -> None:
    """Each layout's alignment at the centralized learner's discount, and the layouts misaligned."""
    misaligned = []
    for scenario in scenarios:
        game = GridGame(scenario)
        alignment = _alignment(Product(game), LEARNERS["centralized"](game))
        print(f"{scenario.name:12} {alignment.text()}")
        if alignment.checked and not alignment.aligned:
            misaligned.append(scenario.name)
    print(f"\nmisaligned on {len(misaligned)}/{len(scenarios)} layouts" + (f": {' '.join(misaligned)}" if misaligned else ""))


def warm_up(scenario) -> None:
    """Train each learner one episode of ``scenario``, so its kernels are compiled before anything is timed."""
    game = GridGame(scenario.with_changes(episodes=1))
    for algo in ALGOS:
        LEARNERS[algo](game).train([0])


def _times(entry: dict, key: str) -> list:
    return [None if s is None else s * entry["per_step"] for s in entry["metrics"][key]]


def _reward_best(row: dict) -> str:
    """The makespan of a return-maximizing policy: "x" when none satisfies the spec, "?" when unchecked."""
    if row["aligned"] is None:
        return "?"
    return "x" if row["reward_best"] is None else str(row["reward_best"])


def _num(x: float, fmt: str = ",.0f") -> str:
    return "-" if x is None or math.isinf(x) else format(x, fmt)


def report(rows: list[dict], seconds: float, seeds: int) -> None:
    print(f"\n{len(rows)} layouts x {seeds} seeds, both learners, {seconds:.0f} s\n")
    head = (f"{'layout':12} {'opt':>3} {'own':>3} {'rwd':>3} | {'cen opt':>7} {'semi opt':>8} {'at own':>6} | rule   {'cen steps':>9} {'semi steps':>10} "
            f"{'ratio':>6} | {'cen s':>6} {'semi s':>6} {'ratio':>6}")
    print(head)
    print("-" * len(head))
    ratios = {rule: {"steps": [], "time": []} for rule in RULES}
    for row in rows:
        for i, (rule, key) in enumerate(RULES.items()):
            c, s = row["centralized"], row["semi"]
            mc, ms = censored_median(c["metrics"][key]), censored_median(s["metrics"][key])
            tc, ts = censored_median(_times(c, key)), censored_median(_times(s, key))
            step_ratio = ratio_of_medians(s["metrics"][key], c["metrics"][key])
            time_ratio = ratio_of_medians(_times(s, key), _times(c, key))
            if step_ratio is not None:
                ratios[rule]["steps"].append(step_ratio)
            if time_ratio is not None:
                ratios[rule]["time"].append(time_ratio)
            lead = (f"{row['name']:12} {row['optimal'] or '-':>3} {row['own'] or '?':>3} {_reward_best(row):>3} | "
                    f"{c['optimal']:>4}/{c['seeds']:<2} {s['optimal']:>5}/{s['seeds']:<2} {s['own']:>3}/{s['seeds']:<2}"
                    ) if i == 0 else " " * 12 + " " * 12 + " | " + " " * 23
            print(f"{lead} | {rule:6} {_num(mc):>9} {_num(ms):>10} {_num(step_ratio, '.2f'):>6} | "
                  f"{_num(tc, '.2f'):>6} {_num(ts, '.2f'):>6} {_num(time_ratio, '.2f'):>6}")
    print("\nPooled over layouts (95% bootstrap intervals; IQM over (layout, seed), never-converged seeds as inf):")
    for algo in ALGOS:
        done = sum(r[algo]["optimal"] for r in rows)
        total = sum(r[algo]["seeds"] for r in rows)
        share = share_interval([r[algo]["flags"] for r in rows])
        line = (f"  {algo:12} optimal in {done}/{total} (layout, seed) = {share.value:.0%} "
                f"[{share.low:.0%}, {share.high:.0%}]")
        for rule, key in RULES.items():
            steps = iqm_interval([r[algo]["metrics"][key] for r in rows])
            wall = iqm_interval([_times(r[algo], key) for r in rows])
            line += f"; {rule}: IQM steps {steps.text(thousands=True)}, s {wall.text(3)}"
        print(line)
    unknown = sum(r["own"] is None for r in rows)
    own = sum(r["semi"]["own"] for r in rows if r["own"] is not None)
    total = sum(r["semi"]["seeds"] for r in rows if r["own"] is not None)
    print(f"  semi at the best own-state plan in {own}/{total} (layout, seed) = {own / max(total, 1):.0%}; own-state "
          f"plans reach the joint optimum on {sum(r['own'] == r['optimal'] for r in rows)}/{len(rows)} layouts"
          + (f" ({unknown} unknown, left out)" if unknown else ""))
    aligned = [r for r in rows if r["aligned"]]
    unchecked = sum(r["aligned"] is None for r in rows)
    line = (f"  reward design aligned with the makespan (exact check) on {len(aligned)}/{len(rows)} layouts"
            + (f" ({unchecked} too large to check)" if unchecked else ""))
    if aligned and len(aligned) < len(rows):
        shares = []
        for algo in ALGOS:
            done, total = sum(r[algo]["optimal"] for r in aligned), sum(r[algo]["seeds"] for r in aligned)
            shares.append(f"{algo} {done}/{total} = {done / total:.0%}")
        line += "; optimal on those: " + ", ".join(shares)
    print(line)
    for rule in RULES:
        steps, wall = ratios[rule]["steps"], ratios[rule]["time"]
        left = len(rows) - len(steps)
        print(f"  semi / centralized, {rule} rule: env steps {median_interval(steps).text() if steps else '-'}, "
              f"wall time {median_interval(wall).text() if wall else '-'} (median over {len(steps)} layouts"
              + (f"; {left} where neither learner's median is reached left out" if left else "") + ")")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--layouts", type=Path, nargs="+", default=[ROOT / "learners" / "layouts" / "train"],
                        metavar="DIR", help="folders of layout scenario files, pooled together "
                                            "(default: learners/layouts/train)")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per layout and learner (default 3)")
    parser.add_argument("--episodes", type=int, default=None, help="episodes per seed (default: the scenarios')")
    parser.add_argument("--set", action="append", default=[], type=setting, metavar="KEY=VALUE",
                        help="a dotted scenario key and a TOML value applied to every layout, e.g. learning.crm=true")
    parser.add_argument("--limit", type=int, default=None, help="only the first N layouts")
    parser.add_argument("--alignment-only", action="store_true",
                        help="train nothing: each layout's reward alignment (exact check) and the count misaligned")
    args = parser.parse_args()
    changes = args.set
    scenarios = []
    for folder in args.layouts:
        found = layout_scenarios(folder, args.seeds, args.episodes, changes)
        if not found:
            sys.exit(f"benchmarks/layouts.py: no *.toml layout in {folder}")
        scenarios.extend(found)
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        sys.exit("benchmarks/layouts.py: a layout name occurs in two folders: "
                 f"{sorted({n for n in names if names.count(n) > 1})[0]}")
    scenarios = scenarios[:args.limit]
    if args.alignment_only:
        alignment_report(scenarios)
        return
    warm_up(scenarios[0])
    began = time.perf_counter()
    rows = []
    for scenario in scenarios:
        rows.append(train_layout(scenario))
        print(f"  {scenario.name}: {time.perf_counter() - began:.0f} s", file=sys.stderr, flush=True)
    report(rows, time.perf_counter() - began, args.seeds)


if __name__ == "__main__":
    main()
