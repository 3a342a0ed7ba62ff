"""Check a learned policy, or traces from anywhere, against a specification.

A policy is rolled out in its scenario (seeded, vectorized, with the scenario's slip),
every trace is checked by the automaton and by the robustness semantics, and the
satisfaction probability is reported with a Clopper-Pearson interval. A run with
several seeds is verified per seed and in aggregate.

Defaults: --episodes is the Okamoto bound ln(2/delta)/(2 eps^2) for --epsilon 0.01 and
delta = 1 - confidence (18,445 at 95%). --min-probability P runs Wald's SPRT of p >= P
with indifference region +/-0.01 and alpha = beta = 0.01 (PRISM's defaults), rolling out
more batches (up to --max-episodes, default 10 x --episodes) while it is undecided.

Budgets, checked before the work starts: the rollouts may simulate at most --max-steps
agent-steps (episodes, or with --min-probability the SPRT's cap --max-episodes, x seeds x
horizon x agents: an upper bound, as episodes end once the automaton decides; default 10^10,
minutes of vectorized rollouts; with --env 10^8, as an environment is stepped in Python). The
induced chain of --exact and --export-prism may hold 8 GiB by default (232 bytes per state and
24 per transition for two agents: a 10^7-state chain of 1.5 x 10^8 transitions fits), or at most
--max-states states and --max-transitions transitions when they are given; they are counted before
each breadth-first layer is expanded, and every seed's chain is built before any rollout.
A request over a limit is refused with its size and the option that raises the limit.

Output folders: -o DIR and --export-prism DIR are each built aside and moved into place in
one step, so an interruption leaves the complete folder or none. A folder that exists and is
not empty is refused before any work starts; --force replaces it whole (nothing of an earlier
report, such as its worst figure, survives). With several seeds --export-prism writes one
sub-folder per seed (DIR/seed-0/, DIR/seed-1/, ...). JSON output is strict JSON: a value
that is not finite is null.

Exit status: 0 when the spec holds at the requested probability (or on every trace when
none is requested), 1 when it does not (or when robustness and automaton disagree on
any trace), 2 on bad input. A disagreement is explained on stderr and in the report: the
automaton (a run's fsa.json, --spec FSA.json) is inconsistent with the formula it records
(edited by hand: a shortest word on which they differ is shown), or, when it accepts exactly
its formula's words, an internal error.

Examples:
  tlkit verify runs/paper --episodes 100000 --min-probability 0.95
  tlkit verify runs/paper --exact --export-prism product/ --json
  tlkit verify runs/paper --scenario paper-slip -o report/
  tlkit verify --traces robot.csv --spec 'F(x >= 2) & G(y <= 1)'
  tlkit verify --traces batch.npz --spec fsa.json --json
  tlkit verify --env gymnasium:FrozenLake-v1 --env-arg map_name=8x8 --env-arg is_slippery=true \
      --policy lake.npy --labels lake.toml --spec 'F goal & G !hole' --exact -o report/
  tlkit verify --env pettingzoo:mpe2.simple_spread_v4 --env-arg N=2 --policy spread:policy \
      --labels spread:labelling --spec 'F(d0 < 0.1) & F(d1 < 0.1) & G(dmin > 0.05)' --horizon 25

Your environment (--env): a policy is a Python function observation -> action (called with
(observation, q) when it takes two arguments, q the automaton state; on all copies' observations
at once when it has batched = True), a mapping agent -> function for PettingZoo, a .npy action
table indexed by a discrete observation (and q), a Stable-Baselines3 model (sb3:PPO:model.zip)
or an ONNX file (onnx:policy.onnx). A policy trained on tlkit's SpecEnv gets the automaton part
of its observation as the wrapper gave it. A labels file gives propositions on discrete
observations; a labelling function (observation, info) -> {signal: value} (for PettingZoo
(observations, infos), dicts keyed by agent, or per agent (agent, observation, info)) gives
signals for any observation, and is given the environment when it has a parameter env.
MODULE:ATTR is imported from the current directory or the installed packages. An AEC env is
converted to a parallel one; a vector env's copies are stepped side by side. --exact needs an
explicit model (env.unwrapped.P: FrozenLake, CliffWalking, Taxi) and is refused elsewhere.
--horizon defaults to the env's step limit (TimeLimit, max_cycles, max_steps). A policy call
that takes longer than --policy-timeout (60 s) is an error, as is one that calls sys.exit.
"""

from __future__ import annotations

import argparse
import sys

from tlkit.commands.arguments import half_width, non_negative_int, output_path, positive_int, probability, seconds


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("target", nargs="?", metavar="RUNDIR|POLICY", help="a run directory or policy file from tlkit train")
    parser.add_argument("--traces", metavar="FILE", help="verify traces from a file (.csv, .json, .npz) instead")
    parser.add_argument("--spec", metavar="FORMULA|FSA.json", help="the spec for --traces: a formula or an FSA file")
    parser.add_argument("--scenario", metavar="NAME|FILE", help="verify in this scenario instead of the policy's own")
    parser.add_argument("--episodes", type=positive_int, metavar="N", help="episodes per seed (default: the Okamoto bound)")
    parser.add_argument("--epsilon", type=probability, default=0.01, metavar="E", help="half-width for the default episodes")
    parser.add_argument("--confidence", type=probability, default=0.95, metavar="C", help="interval confidence (default 0.95)")
    parser.add_argument("--min-probability", type=probability, metavar="P", help="test p >= P with Wald's SPRT")
    parser.add_argument("--indifference", type=half_width, default=0.01, metavar="D", help="SPRT indifference half-width")
    parser.add_argument("--alpha", type=probability, default=0.01, help="SPRT type I error (default 0.01)")
    parser.add_argument("--beta", type=probability, default=0.01, help="SPRT type II error (default 0.01)")
    parser.add_argument("--max-episodes", type=positive_int, metavar="N", help="cap on episodes while the SPRT is undecided")
    parser.add_argument("--horizon", type=positive_int, metavar="H", help="moves per episode (default: the scenario's step cap)")
    parser.add_argument("--exact", action="store_true", help="exact and optimal probability on the induced chain")
    parser.add_argument("--export-prism", type=output_path, metavar="DIR", help="write the induced chain (PRISM explicit and DRN) to DIR")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("-o", "--output", type=output_path, metavar="DIR", help="write report.md, report.json, failures.json, traces.csv and the worst trace's figure")
    parser.add_argument("--max-steps", type=positive_int, metavar="N", help="limit of simulated agent-steps "
                        "(episodes x seeds x horizon x agents; default 10^10, with --env 10^8)")
    parser.add_argument("--max-states", type=positive_int, metavar="N", help="limit of the induced chain's states "
                        "for --exact / --export-prism (default: what fits 8 GiB)")
    parser.add_argument("--max-transitions", type=positive_int, metavar="N", help="limit of its transitions "
                        "(default: what fits 8 GiB)")
    parser.add_argument("--force", action="store_true", help="replace an existing -o / --export-prism folder whole")
    parser.add_argument("--seed", type=non_negative_int, default=0, metavar="S", help="seed of the rollouts (default 0)")
    parser.add_argument("--env", metavar="ENV", help="verify in this environment: gymnasium:ID, "
                        "pettingzoo:MODULE[:FUNCTION] or MODULE:ATTRIBUTE")
    parser.add_argument("--env-arg", action="append", metavar="KEY=VALUE",
                        help="an argument for making --env (TOML value: true, 8, \"8x8\"); repeatable")
    parser.add_argument("--policy", metavar="MODULE:ATTR|TABLE.npy|sb3:ALGO:FILE.zip|onnx:FILE.onnx",
                        help="the policy for --env: a function observation -> action (or per agent; batched when "
                        "marked so), a .npy table of actions (n_obs,) or (n_obs, n_q), a Stable-Baselines3 model "
                        "(sb3:PPO:model.zip) or an ONNX file (onnx:policy.onnx)")
    parser.add_argument("--policy-timeout", type=seconds, metavar="SECONDS", help="for --env: the longest one call "
                        "of the policy may take (default 60)")
    parser.add_argument("--labels", metavar="FILE.toml|MODULE:ATTR", help="for --env: a labels file "
                        "([labels] proposition -> observations) or a labelling function (observation, info) -> "
                        "{signal: value}; per agent (agent, observation, info); with a parameter env, given the env")


def run(args: argparse.Namespace) -> int:
    from verify.commands import _verify

    report, models, chains = _verify.execute(args)
    if args.export_prism:
        _verify.export(chains, args.export_prism, report, force=args.force)
    if args.output:
        _verify.write(report, args.output, models, force=args.force)
    if args.json:
        from verify.results import dumps

        print(dumps(report.to_dict()))
    else:
        from verify.report import format_table

        print(format_table(report))
    if report.aggregate.disagreements:
        from verify.report import _cause

        print(f"tlkit verify: DISAGREEMENT: robustness sign and automaton verdict differ on "
              f"{report.aggregate.disagreements} trace(s): {_cause(report)}", file=sys.stderr)
    return 0 if report.holds else 1
