"""Train centralized or semi-decentralized Q-learning on a scenario and write a run directory.

SCENARIO is a scenario TOML file or a built-in name: paper, paper-slip, three-agents,
four-agents, eight-agents, frozenlake-two (two agents on Gymnasium's slippery FrozenLake,
a team read from its explicit model). Every seed is an independent run; all of them train together in
one compiled computation.

RUNDIR receives summary.json, policy.npz + policy.json, fsa.json, scenario.json,
history.npz, curves.csv, curves.svg and trajectory.svg. It is built aside and appears whole
when every file is written. An existing non-empty RUNDIR is refused before training starts;
--force replaces it whole (the old one stays until the new one is complete).

Ctrl-C during training stops it and still writes RUNDIR with what was learned so far
(summary.json "interrupted": true, exit code 130). Ctrl-C while the files are being written
abandons the run: nothing is written (an existing RUNDIR is left as it was), exit code 130.

Example:
  tlkit train paper --algo semi --seeds 20 -o runs/paper-semi
  tlkit train my-scenario.toml --algo centralized --episodes 3000 --memory-budget 2GiB -o runs/mine
  tlkit train paper --episodes 3000 --force -o runs/paper-semi
  tlkit train paper-slip --set learning.semi.alpha=0.2 --set 'learning.stop="never"' -o runs/slip-alpha
  tlkit train my-scenario.toml --reward dense --check-reward   # is the design aligned? (no training)
"""

from __future__ import annotations

import argparse

from tlkit.commands.arguments import FloatRange, byte_size, output_path, positive_int, setting

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO", help="scenario TOML file or built-in scenario name")
    parser.add_argument("--algo", choices=("centralized", "semi"), default="semi",
                        help="learner: centralized (eq. 4.13) or semi-decentralized (Algorithm 1); default semi")
    parser.add_argument("--seeds", type=positive_int, metavar="N", help="train seeds 0..N-1 (default: the scenario's)")
    parser.add_argument("--episodes", type=positive_int, metavar="N", help="episodes per seed (default: the scenario's)")
    parser.add_argument("--memory-budget", type=byte_size, metavar="BYTES",
                        help="largest total Q-table size, e.g. 2GiB or 500MB (default: the scenario's, 1 GiB)")
    parser.add_argument("--convergence-k", type=positive_int, default=20, metavar="K",
                        help="K of the K-rule: converged at the first of K consecutive successful greedy checks "
                             "(default 20)")
    parser.add_argument("--set", action="append", default=[], type=setting, metavar="KEY=VALUE", dest="changes",
                        help="change a setting as if the scenario file said so: a dotted key and a TOML value, e.g. "
                             "learning.semi.alpha=0.2 or 'reward.mode=\"sparse\"' (repeatable; the options below "
                             "apply after it)")
    parser.add_argument("--reward", metavar="MODE",
                        help="reward design, replacing the scenario's [reward] mode, step cost and shaping: dense (the "
                             "guard's robustness, eq. 3.10), sparse (the automaton's level drop) or indicator")
    parser.add_argument("--step-cost", type=FloatRange(0.0, 1e6, "a step cost", open_low=False), metavar="C",
                        help="cost subtracted from the reward on every step (overrides [reward] step_cost; 0: none)")
    parser.add_argument("--shaping", metavar="KIND",
                        help="potential-based shaping: none or automaton (overrides [reward] shaping)")
    parser.add_argument("--crm", action=argparse.BooleanOptionalAction, default=None,
                        help="counterfactual updates across automaton states (overrides [learning] crm)")
    parser.add_argument("-o", "--output", type=output_path, metavar="RUNDIR",
                        help="run directory to write (refused if it exists and is not empty, unless --force); "
                             "required unless --check-reward")
    parser.add_argument("--check-reward", action="store_true",
                        help="do not train: check exactly whether a policy maximizing the reward design's return "
                             "(with --reward, --step-cost, --shaping) reaches the spec's optimum, print the verdict "
                             "and exit 0 when it does, 1 when it does not or the product is too large to check")
    parser.add_argument("--full", action="store_true",
                        help="train every episode (default: each seed stops once its greedy policy has been optimal, "
                             "or satisfying and unchanged, for the settled window, max(200, 5%% of the episodes))")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing RUNDIR whole, once the new one is complete")


def load() -> None:
    """Import what training needs (numba and the kernels among it; :func:`tlkit.cli._load` calls this first)."""
    import learners.model.scenario  # noqa: F401
    import learners.runs.rundir  # noqa: F401


def run(args: argparse.Namespace) -> int:
    from tlkit.errors import OptionError

    if args.check_reward:
        if args.output is not None:
            raise OptionError(f"--check-reward trains nothing and writes nothing, found -o {args.output}")
        return _check_reward(args)
    if args.output is None:
        raise OptionError("-o RUNDIR is required: the run directory to write (or --check-reward, which writes none)")
    return _train(args)


def _train(args: argparse.Namespace) -> int:
    from learners.runs.rundir import caused_by_interrupt, train_run
    from tlkit.progress import Progress

    scenario = _with_options(_load(args), args)
    budget = args.memory_budget  # bytes already: the option's type (tlkit.commands.arguments.byte_size)
    seeds = range(args.seeds) if args.seeds is not None else None  # listed once the budget allows them
    try:
        summary = train_run(scenario, args.algo, args.output, seeds=seeds, episodes=args.episodes,
                            memory_budget=budget, progress=Progress, convergence_k=args.convergence_k,
                            force=args.force, full=args.full)
    except KeyboardInterrupt:  # outside the training loop (in it, the learner stops and the run is written)
        return _abandoned(args.output)
    except Exception as error:  # e.g. an ImportError "initialization failed" of a C extension Ctrl-C hit
        if not caused_by_interrupt(error):
            raise
        return _abandoned(args.output)
    _report(summary, args.output)
    _warn(summary)
    return 130 if summary["interrupted"] else 0


def _check_reward(args: argparse.Namespace) -> int:
    """The alignment check a run records (``summary.json`` ``alignment``), without the run: 0 aligned, else 1."""
    from learners.analysis.alignment import alignment_for
    from learners.model.game import make_game
    from learners.runs.rundir import LEARNERS

    scenario = _with_options(_load(args), args)
    learner = LEARNERS[args.algo](make_game(scenario, memory_budget=args.memory_budget),
                                  memory_budget=args.memory_budget)
    alignment = alignment_for(learner.product, learner.hyperparameters.gamma)
    print(f"reward alignment of {scenario.name} ({scenario.spec}) for the {args.algo} learner, exact on the "
          f"centralized product: {alignment.text()}")
    return 0 if alignment.checked and alignment.aligned else 1


def _abandoned(output: str) -> int:
    """Ctrl-C or SIGTERM before the run directory was in place: it was not written; say so in one line."""
    import sys
    from pathlib import Path

    from tlkit.interrupts import stopped_by

    kept = " (the existing one is left as it was)" if Path(output).exists() else ""
    print(f"tlkit train: {stopped_by()} before {output} was complete; nothing was written{kept}", file=sys.stderr)
    return 130


def _load(args: argparse.Namespace):
    """The scenario file or built-in with the --set changes applied to it as written."""
    from learners.model.scenario import parse_scenario, scenario_document
    from tlkit.errors import ScenarioError

    document = scenario_document(args.scenario)
    try:
        document = document.changed(args.changes)
    except ScenarioError as error:
        raise ScenarioError(f"--set {error}") from None
    return parse_scenario(document.data, source=document.source, base=document.base)


def _with_options(scenario, args: argparse.Namespace):
    """The scenario with --reward, --step-cost, --shaping and --crm applied (validated as settings)."""
    from learners.runs.rundir import with_design
    from tlkit.errors import ScenarioError

    try:
        return with_design(scenario, mode=args.reward, step_cost=args.step_cost, shaping=args.shaping, crm=args.crm)
    except ScenarioError as error:  # name the option, not the field
        field = str(error).split(":", 1)[0]
        option = {"mode": "--reward", "step_cost": "--step-cost", "shaping": "--shaping"}.get(field, field)
        raise ScenarioError(f"{option}:{str(error).split(':', 1)[1]}") from None


def _report(s: dict, out: str) -> None:
    n = len(s["seeds"])
    greedy = [g for g in s["greedy_makespan"] if g is not None]
    optimal = s["optimal_makespan"]
    hp = s["hyperparameters"]
    lines = [
        f"{s['algo']} Q-learning on {s['scenario']} ({s['spec']}): {n} seeds x {s['episodes']:,} episodes"
        + (f" (interrupted; {s['episodes_planned']:,} planned)" if s["interrupted"] else "")
        + _stopped(s),
        f"  table entries per seed: {s['table_entries']:,}",
        f"  env steps: {s['env_steps']:,} in {s['train_seconds']:.2f} s ({s['env_steps_per_second']:,.0f} steps/s)",
        f"  optimal makespan{' without slip' if s.get('greedy_satisfaction_probability') else ''}: {_optimum(s)}",
        f"  greedy makespan{' without slip' if s.get('greedy_satisfaction_probability') else ''}: "
        f"{_counts(greedy)}; satisfied in {len(greedy)}/{n} seeds"
        + (f", optimal in {sum(g == optimal for g in greedy)}/{n}" if optimal is not None else "") + _kept(s),
        *_satisfaction(s),
        f"  settings: alpha {_alpha(hp['alpha'])}, gamma {hp['gamma']:g}, horizon {hp['horizon']}, reward "
        f"{_design(s['reward'])}, CRM {'on' if hp.get('crm') else 'off'}{_options(hp)}, epsilon {s['epsilon_schedule']}",
        *_convergence(s),
        f"  automaton trajectory (seed {s['seeds'][0]}): {s['automaton_trajectory']}",
        f"  reward alignment (exact, centralized product): {_alignment(s['alignment'])}",
        f"  wrote {out}/: summary.json policy.npz policy.json fsa.json scenario.json history.npz curves.csv "
        "curves.svg trajectory.svg",
    ]
    print("\n".join(lines))


def _alpha(alpha: float | dict) -> str:
    """The learning rate as the summary holds it: a number, or its schedule (``linear 0.15 -> 0 over 700
    episodes``, ``exponential 0.5 -> 0.01 at 0.99 per episode``, ``..., again every 1,200 episodes``)."""
    if not isinstance(alpha, dict):
        return f"{alpha:g}"
    if alpha["schedule"] == "constant":
        return f"{alpha['start']:g}"
    span = f"over {alpha['decay_episodes']:,} episodes" if "decay_episodes" in alpha else f"at {alpha['rate']:g} per episode"
    most = f" (at most {alpha['restarts']} times)" if "restarts" in alpha else ""
    again = f", again every {alpha['restart_episodes']:,} episodes{most}" if "restart_episodes" in alpha else ""
    return f"{alpha['schedule']} {alpha['start']:g} -> {alpha['end']:g} {span}{again}"


def _options(hp: dict) -> str:
    """The settings that depart from Algorithm 1 and eq. 4.13 as written (absent from ``hp`` when they do not)."""
    from learners.model.settings import DEFAULT_TURN_EPISODES

    parts = []
    if hp.get("update", "plain") != "plain":
        parts.append(f"update {hp['update']}")
    if hp.get("exploration", "joint") != "joint":
        parts.append(f"exploration in turns of {hp.get('turn_episodes') or DEFAULT_TURN_EPISODES} episodes")
    if hp.get("trace_decay"):
        parts.append(f"lambda-returns (lambda {hp['trace_decay']:g})")
    if hp.get("keep", "last") != "last":
        parts.append("the best greedy policy kept")
    return "".join(f", {part}" for part in parts)


def _kept(s: dict) -> str:
    """Under ``keep = "best"``: how many seeds return an earlier episode's tables than their last."""
    kept = [e for e in s.get("kept_after", []) if e is not None]
    if "kept_after" not in s:
        return ""
    return f" ({len(kept)}/{len(s['seeds'])} seeds return an earlier episode's policy, shorter than their last)"


def _stopped(s: dict) -> str:
    """How many seeds stopped at convergence, and after how many episodes (median)."""
    after = [e for e in s.get("stopped_after", []) if e is not None]
    if not after:
        return ""
    until = s.get("learning_until")
    frozen = sum(1 for e in after if e == until)
    settled = len(after) - frozen
    n = len(s["seeds"])
    parts = [f"{settled}/{n} seeds stopped once settled ({s['settled_window']} episodes in a row)"] if settled else []
    if frozen:
        parts.append(f"{frozen}/{n}{'' if settled else ' seeds stopped'} once their learning rate reached 0 "
                     f"(episode {until:,})")
    return (f"; {', '.join(parts)}, after {int(_median(after)):,} episodes (median) of {s['episodes_planned']:,} "
            "(--full: all)")


def _optimum(s: dict) -> str:
    """The optimum and how it was found, named either way: the exact search over joint states, or the assignment
    search where the joint space is too large."""
    from learners.analysis.optimum import OPTIMUM_METHODS

    method = s.get("optimal_method", "exact" if s["optimal_makespan"] is not None else None)
    if s["optimal_makespan"] is None:
        return OPTIMUM_METHODS[None]
    return f"{s['optimal_makespan']} ({OPTIMUM_METHODS[method]})"


def _satisfaction(s: dict) -> list[str]:
    """With slip: the exact probability that each seed's greedy policy satisfies the spec in time."""
    values = s.get("greedy_satisfaction_probability")
    if not values:
        return []
    low, mid, high = min(values), _median(values), max(values)
    return [f"  greedy policy with slip, exact probability of satisfying the spec within the step cap: median "
            f"{mid:.4f} (min {low:.4f}, max {high:.4f}) over {len(values)} seeds; the best any policy reaches: "
            f"{s['max_satisfaction_probability']:.4f}"]


def _median(values: list) -> float:
    """The median of ``values`` (numpy's: the standard library's ``statistics`` costs the command 8 ms to import)."""
    import numpy as np

    return float(np.median(values))


def _design(reward: dict) -> str:
    from learners.model.settings import RewardSettings

    return RewardSettings(**reward).name()


def _alignment(record: dict) -> str:
    from learners.analysis.alignment import Alignment

    return Alignment(**record).text()


def _warn(s: dict) -> None:
    record = s["alignment"]
    if record["checked"] and not record["aligned"]:
        import sys

        print(f"tlkit train: warning: the reward design is misaligned with the spec: {_alignment(record)}; "
              "even the exact return-maximizing policy is not optimal (see summary.json 'alignment')",
              file=sys.stderr)


def _convergence(s: dict) -> list[str]:
    """Episodes and env steps to satisfaction / optimality, stable rule and K-rule (medians, censored)."""
    from learners.analysis.statistics import censored_median, censored_summary

    k, n = s["convergence_k"], len(s["seeds"])
    out = []
    for what, label in (("satisfy", "satisfaction"), ("optimal", "optimality")):
        for suffix, rule in (("", "stable to the end"), ("_k", f"first of {k} in a row")):
            episodes, steps = s[f"episodes_to_{what}{suffix}"], s[f"steps_to_{what}{suffix}"]
            done = sum(v is not None for v in steps)
            figures = (f"episodes {censored_summary(episodes, counts=False)}, env steps "
                       f"{censored_summary(steps, counts=False)}")
            out.append(f"  to {label}, {rule}: {'not reached' if censored_median(steps) == float('inf') else figures} "
                       f"({done}/{n} converged)")
    return out


def _counts(values: list) -> str:
    if not values:
        return "none"
    unique = sorted(set(values))
    return ", ".join(f"{v} ({values.count(v)})" for v in unique)
