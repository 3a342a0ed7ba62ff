"""Benchmarks of the learners package: throughput, reproduction of the paper's §V, scaling in agents.

Prints tables; not a timed test. Run from the repository root:

    .venv/bin/python benchmarks/learners.py            # everything (a few minutes on two cores)
    .venv/bin/python benchmarks/learners.py --quick    # fewer seeds and episodes

1. Throughput on ``paper``: env-steps per second of both learners with 1 and 100 seeds,
   beside a straightforward per-step Python implementation written here (numpy table,
   the product's numpy rewards, one step at a time).
2. Reproduction over 20 seeds: share of seeds whose greedy policy reaches the optimal
   makespan, median and IQR of episodes and env steps to stable satisfaction and to
   stable optimality, and the experience ratio centralized / semi (median env steps to
   stable optimality) with a bootstrap 95% interval over seeds.
3. Scaling: table size and time to a satisfying policy for 2, 3, 4 and 8 agents; the
   centralized learner is refused where its tables exceed the memory budget; beside the semi
   learner's greedy makespans, the exact optimal makespan (breadth-first over the product when it
   fits, else the exact assignment search for conjunctions of F tasks).
4. Study (``--only study``): reward design x CRM on/off x learner on ``paper`` (20 seeds each, the shipped
   learning settings otherwise): seeds optimal, median [IQR] env steps to optimality under both
   convergence rules (never-converged seeds censored), the reward-alignment check, and the
   centralized / semi ratio of those medians with bootstrap intervals.
5. Tuning (``--only tuning``): the learning settings behind ``paper.toml`` (per learner: alpha, CRM, the
   epsilon decay, initial values) beside the settings shipped before, on the seeds they were chosen on
   (0-19) and on held-out seeds (100-119).

``--compare TREE`` measures the compiled kernels' throughput on ``paper`` (1 and 100 seeds,
both learners) in another checkout of the repository and in this one, alternating rounds in
fresh processes (so both see the same machine load), and prints the medians side by side:

    git worktree add /tmp/tree-13b5713 13b5713      # the code before the team model
    .venv/bin/python benchmarks/learners.py --compare /tmp/tree-13b5713 --rounds 5

The other tree runs on this tree's interpreter and packages (``PYTHONPATH`` puts its own code first), and
both do the same work: the settings are spelled out (``_KERNEL_RATES``), not read from either tree's files.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import learners  # noqa: E402
from learners.analysis.alignment import alignment_for  # noqa: E402
from learners.analysis.convergence import run_metrics  # noqa: E402
from learners.analysis.optimum import known_optimum, optimal_makespan  # noqa: E402
from learners.analysis.statistics import censored_summary, median_ratio_interval  # noqa: E402
from learners.model.settings import RewardSettings  # noqa: E402
from tlkit.errors import BudgetExceededError  # noqa: E402
from tlkit.units import format_bytes  # noqa: E402

LEARNERS = {"centralized": learners.CentralizedQ, "semi": learners.SemiDecentralizedQ}


class PlainPythonSemi:
    """Algorithm 1 written the obvious way: one Python step at a time, rewards from the product."""

    def __init__(self, product, seed: int) -> None:
        game = product.game
        self.product, self.game = product, game
        self.hp = game.scenario.learning_for("semi")
        self.Q = np.zeros((game.n_agents, game.n_cells, product.n_states, 4))
        self.rng = np.random.default_rng(seed)

    def episode(self, eps: float) -> int:
        product, game, Q, hp, rng = self.product, self.game, self.Q, self.hp, self.rng
        cells, q = product.initial(1)
        for step in range(1, hp.horizon + 1):
            actions = np.empty((1, game.n_agents), dtype=np.int64)
            for i in range(game.n_agents):
                row = Q[i, cells[0, i], q[0]]
                actions[0, i] = rng.integers(4) if rng.random() < eps else rng.choice(np.flatnonzero(row == row.max()))
            out = product.step(cells, q, actions, rng)
            for i in range(game.n_agents):
                future = 0.0 if out.terminated[0] else hp.gamma * Q[i, out.cells[0, i], out.q[0]].max()
                old = Q[i, cells[0, i], q[0], actions[0, i]]
                Q[i, cells[0, i], q[0], actions[0, i]] = old + hp.alpha * (out.rewards[0, i] + future - old)
            cells, q = out.cells, out.q
            if out.terminated[0]:
                return step
        return hp.horizon


class PlainPythonCentralized(PlainPythonSemi):
    """Eq. 4.13 written the obvious way."""

    def __init__(self, product, seed: int) -> None:
        super().__init__(product, seed)
        game = product.game
        self.hp = game.scenario.learning_for("centralized")
        self.Q = np.zeros((game.n_cells ** game.n_agents, product.n_states, 4 ** game.n_agents))

    def episode(self, eps: float) -> int:
        product, game, Q, hp, rng = self.product, self.game, self.Q, self.hp, self.rng
        cells, q = product.initial(1)
        dims = (game.n_cells,) * game.n_agents
        for step in range(1, hp.horizon + 1):
            here = np.ravel_multi_index(tuple(cells[0]), dims)
            row = Q[here, q[0]]
            joint = rng.integers(len(row)) if rng.random() < eps else rng.choice(np.flatnonzero(row == row.max()))
            actions = np.array(np.unravel_index(joint, (4,) * game.n_agents)).reshape(1, -1)
            out = product.step(cells, q, actions, rng)
            there = np.ravel_multi_index(tuple(out.cells[0]), dims)
            future = 0.0 if out.terminated[0] else hp.gamma * Q[there, out.q[0]].max()
            Q[here, q[0], joint] += hp.alpha * (out.global_reward[0] + future - Q[here, q[0], joint])
            cells, q = out.cells, out.q
            if out.terminated[0]:
                return step
        return hp.horizon


def plain_throughput(cls, product, steps: int) -> float:
    runner = cls(product, seed=0)
    done, began = 0, time.perf_counter()
    while done < steps:
        done += runner.episode(1.0)
    return done / (time.perf_counter() - began)


def table(rows: list[list[str]], header: list[str]) -> str:
    widths = [max(len(str(r[k])) for r in rows + [header]) for k in range(len(header))]

    def line(r: list) -> str:
        return "  ".join(str(c).rjust(w) if k else str(c).ljust(w) for k, (c, w) in enumerate(zip(r, widths, strict=True)))

    return "\n".join([line(header), "  ".join("-" * w for w in widths)] + [line(r) for r in rows])


def throughput(quick: bool) -> None:
    product = learners.Product(learners.GridGame(learners.load_scenario("paper")))
    for cls in LEARNERS.values():
        cls(product).train(seeds=[0], episodes=2)  # compile (or load the compiled cache) outside the timing
    rows = []
    for algo, cls in LEARNERS.items():
        for seeds, episodes in ((1, 2000 if quick else 6000), (100, 500 if quick else 2000)):
            result = cls(product).train(seeds=range(seeds), episodes=episodes)
            rows.append([algo, "compiled kernel", seeds, f"{result.env_steps:,}", f"{result.seconds:.2f}",
                         f"{result.env_steps_per_second:,.0f}"])
        plain = {"centralized": PlainPythonCentralized, "semi": PlainPythonSemi}[algo]
        steps = 3000 if quick else 20000
        rate = plain_throughput(plain, product, steps)
        rows.append([algo, "plain Python per step", 1, f"{steps:,}", f"{steps / rate:.2f}", f"{rate:,.0f}"])
    print(f"## Throughput on paper (greedy evaluation after every episode not counted; {os.cpu_count()} cores)\n")
    print(table(rows, ["learner", "implementation", "seeds", "env steps", "seconds", "env steps/s"]))
    print()


def crm_cost(quick: bool) -> None:
    """Time per env step with and without counterfactual updates (CRM), same seeds and episodes, medians of 5.

    Two explorations: the shipped settings (each learner's own alpha, epsilon schedule and initial
    values: with CRM the learners converge sooner, so their episodes are shorter and the greedy check
    after every episode weighs more per step), and epsilon = 1 throughout, where both walk the same
    random episodes and only the updates differ.
    """
    from dataclasses import replace

    base = learners.load_scenario("paper")
    episodes = 500 if quick else 2000
    rows = []
    for algo, cls in LEARNERS.items():
        for exploration in ("shipped", "epsilon = 1"):
            per_step = _crm_times(cls, base, algo, episodes, exploration != "shipped", replace)
            rows.append([algo, exploration, f"{per_step[False] * 1e9:,.0f}", f"{per_step[True] * 1e9:,.0f}",
                         f"{per_step[True] / per_step[False]:.2f}x"])
    n_live = int((~learners.Product(learners.GridGame(base)).terminal_states).sum())
    print(f"## Cost of CRM per env step on paper ({n_live} non-terminal automaton states: each step also updates "
          f"{n_live - 1} counterfactual entries per table; 20 seeds x {episodes} episodes, medians of 5 "
          "alternating repeats; greedy checks included)\n")
    print(table(rows, ["learner", "exploration", "ns per env step, CRM off", "ns per env step, CRM on", "ratio"]))
    print()


def _crm_times(cls, base, algo: str, episodes: int, random_walk: bool, replace) -> dict[bool, float]:
    product = learners.Product(learners.GridGame(base))
    shipped = base.learning_for(algo)
    if random_walk:
        shipped = replace(shipped, epsilon_schedule="constant", epsilon_start=1.0, epsilon_end=None,
                          epsilon_decay_episodes=None, epsilon_rate=None)
    settings = {crm: replace(shipped, crm=crm) for crm in (False, True)}
    for hp in settings.values():
        cls(product, hp).train(seeds=[0], episodes=2)  # compile outside the timing
    times: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(5):  # alternate, so that both see the same machine load
        for crm, hp in settings.items():
            result = cls(product, hp).train(seeds=range(20), episodes=episodes)
            times[crm].append(result.seconds / result.env_steps)
    return {crm: float(np.median(t)) for crm, t in times.items()}


def _iqr(values: list) -> str:
    return censored_summary(values)


def reproduction(quick: bool) -> None:
    scenario = learners.load_scenario("paper")
    product = learners.Product(learners.GridGame(scenario))
    optimal = optimal_makespan(product)
    seeds = list(range(20))
    rows, metrics = [], {}
    for algo, cls in LEARNERS.items():
        learner = cls(product)
        result = learner.train(seeds=seeds, episodes=3000 if quick else None)
        m = metrics[algo] = run_metrics(result, optimal)
        hits = sum(g == optimal for g in m["greedy_makespan"])
        rows.append([algo, f"{learner.table_entries:,}", f"{hits}/{len(seeds)}", _iqr(m["episodes_to_satisfy"]),
                     _iqr(m["steps_to_satisfy"]), _iqr(m["episodes_to_optimal"]), _iqr(m["steps_to_optimal"])])
        hp = learner.hyperparameters
        print(f"# {algo}: alpha {hp.alpha}, gamma {hp.gamma}, {result.episodes} episodes, step cap {hp.horizon}, "
              f"epsilon {hp.epsilon_text()}, reward {scenario.reward.mode}")
    print(f"\n## Reproduction on paper: optimal makespan {optimal} (breadth-first), {len(seeds)} seeds; "
          "median [IQR]\n")
    print(table(rows, ["learner", "table entries", "optimal", "episodes to satisfy", "steps to satisfy",
                       "episodes to optimal", "steps to optimal"]))
    for what in ("steps_to_optimal", "steps_to_satisfy"):
        est = median_ratio_interval(metrics["centralized"][what], metrics["semi"][what], seed=2024)
        print(f"\nexperience ratio centralized / semi ({what.replace('_', ' ')}, medians, never-converged seeds "
              f"censored): {est.text()}; the paper reports about 4 (semi needs a quarter)")
    print()


def scaling(quick: bool) -> None:
    rows = []
    for name in ("paper", "three-agents", "four-agents", "eight-agents"):
        scenario = learners.load_scenario(name)
        product = learners.Product(learners.GridGame(scenario))
        optimum, how = known_optimum(product)
        for algo, cls in LEARNERS.items():
            learner = cls(product)
            seeds = list(range(5 if quick else 20))
            fit = max(1, learner.memory_budget // max(1, learner.table_bytes(1)))
            if algo == "centralized" and fit < len(seeds):
                seeds = seeds[:fit]
            try:
                result = learner.train(seeds=seeds, episodes=1000 if quick else None)
            except BudgetExceededError:
                rows.append([name, scenario.n_agents, algo, f"{learner.table_entries:,}",
                             f"refused: {format_bytes(learner.table_bytes(1))} per seed > "
                             f"{format_bytes(learner.memory_budget)}", "-", "-", "-"])
                continue
            m = run_metrics(result, optimum)
            steps = [s for s in m["steps_to_satisfy"] if s is not None]
            per_seed_rate = result.env_steps_per_second / len(seeds)
            seconds = f"{np.median(steps) / per_seed_rate:.3f}" if steps else "-"
            greedy = [g for g in m["greedy_makespan"] if g is not None]
            spans = ", ".join(f"{v} ({greedy.count(v)})" for v in sorted(set(greedy))) or "-"
            rows.append([name, scenario.n_agents, algo, f"{learner.table_entries:,}",
                         f"{len(greedy)}/{len(seeds)} satisfied", f"{optimum} ({how or '-'})", spans,
                         f"{sum(g == optimum for g in greedy)}/{len(seeds)}",
                         _iqr(m["steps_to_satisfy"]), seconds])
    print("## Scaling: table size, greedy makespans beside the exact optimum, and time to a satisfying policy "
          "(median [IQR] over seeds; seconds = median steps to satisfy / per-seed throughput)\n")
    print(table(rows, ["scenario", "agents", "learner", "table entries", "outcome", "optimal makespan",
                       "greedy makespans (seeds)", "optimal", "steps to satisfy", "seconds to satisfy"]))
    print()


#: Measured in a child process with only the public API both trees share, at settings spelled out so that both
#: trees do the same work whatever their scenario files say: paper's layout, the dense reward (eq. 3.10), no CRM,
#: alpha 0.1, gamma 0.95, horizon 50, Q0 = 0 without noise, the plain update, epsilon linear from 1 to 0.05 over
#: the run's episodes (fields a tree does not have are left out: their absence is that setting).
_KERNEL_RATES = """
import json, statistics, learners
fields = learners.Hyperparameters.__dataclass_fields__
def settings(episodes):
    chosen = dict(alpha=0.1, gamma=0.95, horizon=50, q_init=0.0, q_init_noise=0.0, epsilon_schedule="linear",
                  epsilon_start=1.0, epsilon_end=0.05, epsilon_decay_episodes=episodes, epsilon_rate=None,
                  crm=False, update="plain", episodes=episodes)
    return {k: v for k, v in chosen.items() if k in fields}
base = learners.load_scenario("paper").with_changes(reward=learners.RewardSettings("dense"))
classes = {"centralized": learners.CentralizedQ, "semi": learners.SemiDecentralizedQ}
for cls in classes.values():
    cls(learners.Product(learners.GridGame(base.with_changes(**settings(2))))).train(seeds=[0], episodes=2)
out = {}
for seeds, episodes in ((1, 3000), (100, 200)):
    product = learners.Product(learners.GridGame(base.with_changes(**settings(episodes))))
    for algo, cls in classes.items():
        rates = [cls(product).train(seeds=range(seeds), episodes=episodes).env_steps_per_second for _ in range(5)]
        out[f"{algo} {seeds}"] = statistics.median(rates)
print(json.dumps(out))
"""


def compare(other: str, rounds: int) -> None:
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rates: dict[str, dict[str, list[float]]] = {"other": {}, "this": {}}
    for _ in range(rounds):  # alternate, so that both trees see the same load
        for name, tree in (("other", other), ("this", here)):
            child = subprocess.run([sys.executable, "-c", _KERNEL_RATES], cwd=tree, capture_output=True, text=True,
                                   check=True, env={**os.environ, "PYTHONPATH": tree})
            for key, value in json.loads(child.stdout.strip().splitlines()[-1]).items():
                rates[name].setdefault(key, []).append(value)
    rows = []
    for key in rates["this"]:
        a, b = statistics.median(rates["other"][key]), statistics.median(rates["this"][key])
        ratio = statistics.median(t / o for t, o in zip(rates["this"][key], rates["other"][key], strict=True))
        rows.append(key.split() + [f"{a:,.0f}", f"{b:,.0f}", f"{ratio:.2f}"])
    print(f"## Compiled kernels on paper, env steps/s: {other} vs this tree ({rounds} alternating rounds x 5 "
          f"repeats; dense reward, no CRM, alpha 0.1, gamma 0.95, horizon 50, Q0 0, epsilon linear 1 -> 0.05 over "
          f"the episodes: 1 seed x 3,000 and 100 seeds x 200; {os.cpu_count()} cores; ratio = median over rounds "
          f"of this / other)\n")
    print(table(rows, ["learner", "seeds", "other tree (median)", "this tree (median)", "this / other"]))
    print()


#: The reward designs of the study (name -> settings; threshold and metric as shipped).
DESIGNS = {
    "dense (paper, eq. 3.10)": RewardSettings("dense"),
    "indicator": RewardSettings("indicator"),
    "sparse": RewardSettings("sparse"),
    "sparse + step 0.05": RewardSettings("sparse", step_cost=0.05),
    "sparse + automaton shaping": RewardSettings("sparse", shaping="automaton"),
}
#: CRM off and on.
CRM = ((("crm", False),), (("crm", True),))


def study_runs(designs: dict, seeds: list[int], episodes: int | None, variants=((),)) -> list[dict]:
    """Train every design x variant x learner on paper; one record per training."""
    base = learners.load_scenario("paper")
    records = []
    for label, reward in designs.items():
        for variant in variants:
            scenario = base.with_changes(reward=reward, **dict(variant))
            product = learners.Product(learners.GridGame(scenario))
            optimal = optimal_makespan(product)
            for algo, cls in LEARNERS.items():
                learner = cls(product)
                result = learner.train(seeds=seeds, episodes=episodes)
                records.append({"design": label, "variant": dict(variant), "algo": algo,
                                "metrics": run_metrics(result, optimal), "optimal": optimal,
                                "alignment": alignment_for(product, learner.hyperparameters.gamma),
                                "seconds": result.seconds, "env_steps": result.env_steps})
    return records


def study_table(records: list[dict]) -> str:
    """Markdown: one row per design x variant x learner, then the ratio columns on the semi row."""
    rows = []
    by_key = {(r["design"], str(r["variant"]), r["algo"]): r for r in records}
    for r in records:
        m, n = r["metrics"], len(r["metrics"]["greedy_makespan"])
        hits = sum(g == r["optimal"] for g in m["greedy_makespan"])
        ratio = {"stable": "", "k": ""}
        if r["algo"] == "semi":
            cen = by_key[(r["design"], str(r["variant"]), "centralized")]["metrics"]
            for rule, suffix in (("stable", ""), ("k", "_k")):
                key = f"steps_to_optimal{suffix}"
                ratio[rule] = median_ratio_interval(cen[key], m[key], seed=2024).text()
        variant = ", ".join(f"{k} {v}" for k, v in r["variant"].items()) or "-"
        rows.append([r["design"], variant, r["algo"], f"{hits}/{n}", censored_summary(m["steps_to_optimal"]),
                     censored_summary(m["steps_to_optimal_k"]), ratio["stable"], ratio["k"],
                     "yes" if r["alignment"].aligned else ("no" if r["alignment"].checked else "-")])
    header = ["reward design", "variant", "learner", "seeds optimal", "env steps to optimal, stable",
              f"env steps to optimal, first {records[0]['metrics']['convergence_k']} in a row",
              "centralized / semi, stable", "centralized / semi, K-rule", "aligned"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def study(quick: bool) -> None:
    seeds = list(range(5 if quick else 20))
    began = time.perf_counter()
    records = study_runs(DESIGNS, seeds, 2000 if quick else None, CRM)
    print(f"## Study on paper: reward design x learner, {len(seeds)} seeds each, shipped learning settings "
          f"otherwise (median [IQR] env steps; never-converged seeds censored; ratio = centralized / semi of the "
          f"medians, 95% bootstrap interval)\n")
    print(study_table(records))
    print(f"\n({time.perf_counter() - began:.0f} s)\n")


#: The learning settings the tuning part compares, per learner: label -> changes to the shipped settings.
#: "before" is what paper.toml shipped before the tuning (linear epsilon 1 -> 0.05 over 4,800 episodes).
BEFORE = {"crm": False, "q_init": 0.0, "epsilon_end": 0.05, "epsilon_decay_episodes": 4800}
TUNING = {
    "centralized": {
        "before: alpha 0.5, CRM off, eps -> 0.05 over 4800": {**BEFORE, "alpha": 0.5},
        "alpha 0.5, CRM on, eps -> 0 over 2000, Q0 0": {"alpha": 0.5, "q_init": 0.0, "epsilon_decay_episodes": 2000},
        "alpha 1, CRM off, eps -> 0 over 2000, Q0 0": {"crm": False, "q_init": 0.0, "epsilon_decay_episodes": 2000},
        "alpha 1, CRM on, eps -> 0 over 300, Q0 0.5": {"epsilon_decay_episodes": 300},
        "shipped: alpha 1, CRM on, eps -> 0 over 600, Q0 0.5": {},
    },
    "semi": {
        "before: alpha 0.1, CRM off, eps -> 0.05 over 4800": BEFORE,
        "alpha 0.1, CRM off, eps -> 0 over 600, Q0 1": {"crm": False, "q_init": 1.0, "epsilon_decay_episodes": 600},
        "alpha 0.1, CRM on, eps -> 0 over 600, Q0 0": {"q_init": 0.0, "epsilon_decay_episodes": 600},
        "alpha 0.1, CRM on, eps -> 0 over 150, Q0 0.5": {"epsilon_decay_episodes": 150},
        "shipped: alpha 0.1, CRM on, eps -> 0 over 200, Q0 0.5": {},
    },
}


def tuning_runs(seeds: list[int]) -> list[dict]:
    """Each learner under each of its :data:`TUNING` settings (shipped reward), one record per training."""
    from dataclasses import replace

    product = learners.Product(learners.GridGame(learners.load_scenario("paper")))
    optimal = optimal_makespan(product)
    records = []
    for algo, variants in TUNING.items():
        shipped = product.game.scenario.learning_for(algo)
        for label, changes in variants.items():
            result = LEARNERS[algo](product, replace(shipped, **changes)).train(seeds=seeds)
            records.append({"algo": algo, "label": label, "metrics": run_metrics(result, optimal),
                            "optimal": optimal})
    return records


def tuning(quick: bool) -> None:
    """The learning settings behind paper.toml: selection seeds 0-19 and held-out seeds 100-119."""
    began = time.perf_counter()
    for first in (0, 100):
        seeds = list(range(first, first + (5 if quick else 20)))
        records = tuning_runs(seeds)
        rows = []
        for r in records:
            m = r["metrics"]
            hits = sum(g == r["optimal"] for g in m["greedy_makespan"])
            rows.append([r["algo"], r["label"], f"{hits}/{len(seeds)}", censored_summary(m["steps_to_optimal"]),
                         censored_summary(m["steps_to_optimal_k"])])
        print(f"## Learning settings on paper (shipped reward), seeds {seeds[0]}-{seeds[-1]}: env steps to "
              "optimality, median [IQR]\n")
        print(table(rows, ["learner", "settings", "optimal", "stable", "first 20 in a row"]))
        cen, semi = (next(r["metrics"] for r in records if r["algo"] == a and r["label"].startswith("shipped"))
                     for a in ("centralized", "semi"))
        for rule, key in (("stable", "steps_to_optimal"), ("K-rule", "steps_to_optimal_k")):
            print(f"shipped centralized / semi, {rule}: {median_ratio_interval(cen[key], semi[key], seed=2024).text()}")
        print()
    print(f"({time.perf_counter() - began:.0f} s)\n")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer seeds and episodes")
    parser.add_argument("--only", choices=("throughput", "crm", "reproduction", "scaling", "study", "tuning"))
    parser.add_argument("--compare", metavar="TREE", help="kernel throughput of another checkout beside this one")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds of --compare (default 3)")
    args = parser.parse_args()
    if args.compare:
        compare(args.compare, args.rounds)
        return 0
    for name, part in (("throughput", throughput), ("crm", crm_cost), ("reproduction", reproduction),
                       ("scaling", scaling), ("study", study), ("tuning", tuning)):
        if args.only in (None, name):
            part(args.quick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
