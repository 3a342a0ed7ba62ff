"""The paper's experiment end to end (Sun, Li, Belta: automata-guided semi-decentralized MARL).

Runs, and writes into OUTDIR:
  1. the FSA files and figures of the paper's spec (5.18) F a & F b & F c and of
     Example 3, F p2 & (!p2 U p1) (Figs. 4 and 1);
  2. centralized (eq. 4.13) and semi-decentralized (Algorithm 1) Q-learning on the
     built-in scenario `paper` with 20 seeds each (Figs. 3b/3c, 5, 6);
  3. an ablation on `paper`: reward design x counterfactual updates (CRM) x learner;
  4. the semi-decentralized learner on `three-agents` and `four-agents`, beside the exact
     optimal makespan;
  5. statistical and exact verification of both greedy policies on `paper` and on
     `paper-slip` (slip 0.1);
  6. report.md: every figure, every number with the file it came from, the paper's
     claims beside the measured values under both convergence rules, and the commands
     that reproduce each step.

Each step calls the library as the tlkit command printed beside it in the report would;
its output is kept in OUTDIR/logs/. OUTDIR is
built aside and moved into place when the demo ends: Ctrl-C (exit 130) or a failed step
leaves no OUTDIR, or the previous one untouched. An existing non-empty OUTDIR is refused
before anything runs, unless --force replaces it whole.

Example:
  tlkit demo
  tlkit demo -o /tmp/demo --seeds 5 --verify-episodes 2000 --force
"""

from __future__ import annotations

import argparse

from tlkit.commands.arguments import output_path, positive_int

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", default="tlkit-demo", type=output_path, metavar="OUTDIR",
                        help="output folder (default: ./tlkit-demo)")
    parser.add_argument("--seeds", type=positive_int, default=20, metavar="N", help="seeds per learner (default 20)")
    parser.add_argument("--episodes", type=positive_int, metavar="N",
                        help="training episodes per seed (default: the scenario's)")
    parser.add_argument("--ablation-episodes", type=positive_int, metavar="N",
                        help="training episodes per seed of the ablation's cells only (default: as --episodes)")
    parser.add_argument("--verify-episodes", type=positive_int, default=10_000, metavar="N",
                        help="rollouts per seed and scenario for the statistical check (default 10000)")
    parser.add_argument("--force", action="store_true", help="replace an existing non-empty OUTDIR whole")


def run(args: argparse.Namespace) -> int:
    from learners.runs.demo import execute

    return execute(args.output, seeds=args.seeds, episodes=args.episodes, verify_episodes=args.verify_episodes,
                   ablation_episodes=args.ablation_episodes, force=args.force)
