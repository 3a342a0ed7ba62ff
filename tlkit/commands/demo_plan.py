"""The demo's steps: each one a tlkit command line, run in-process, its output logged.

The report (:mod:`tlkit.commands.demo_report`) reads only the files these commands
write, so every number in it can be traced to a file and reproduced with the command
printed beside it.
"""

from __future__ import annotations

import contextlib
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tlkit.errors import TlkitError
from tlkit.files import ensure_directory

__all__ = ["Step", "plan", "execute", "PAPER_SPEC", "EXAMPLE_3"]

PAPER_SPEC = "F a & F b & F c"
EXAMPLE_3 = "F p2 & (!p2 U p1)"
ALGOS = ("centralized", "semi")
SCENARIOS = ("paper", "paper-slip")
#: The ablation's reward designs: run-folder name -> (label, tlkit train options).
DESIGNS = {
    "dense": ("dense (paper, eq. 3.10)", ("--reward", "dense")),
    "sparse": ("sparse", ("--reward", "sparse")),
}


@dataclass(frozen=True, slots=True)
class Step:
    """One command of the demo.

    Attributes:
        name: short name, also the log file's stem.
        title: what the step does, as shown while it runs.
        argv: the ``tlkit`` arguments (relative to the output folder).
        ok_codes: exit codes that count as success (verify exits 1 when a spec fails,
            which is a result, not an error).
    """

    name: str
    title: str
    argv: tuple[str, ...]
    ok_codes: tuple[int, ...] = (0,)

    @property
    def command(self) -> str:
        return "tlkit " + shlex.join(self.argv)


def plan(*, seeds: int, episodes: int | None, verify_episodes: int) -> tuple[Step, ...]:
    """The demo's commands, in order; paths are relative to the output folder."""
    steps = [
        Step("compile-paper", f"compile {PAPER_SPEC} (Fig. 4)",
             ("compile", PAPER_SPEC, "-o", "automata/paper", "--format", "json,dot,hoa,svg,png")),
        Step("compile-example3", f"compile {EXAMPLE_3} (Fig. 1)",
             ("compile", EXAMPLE_3, "-o", "automata/example3", "--format", "json,dot,hoa,svg,png")),
    ]
    extra = ("--episodes", str(episodes)) if episodes else ()
    for algo in ALGOS:
        steps.append(Step(f"train-{algo}", f"train {algo} Q-learning on paper, {seeds} seeds",
                          ("train", "paper", "--algo", algo, "--seeds", str(seeds), *extra, "-o", f"runs/{algo}")))
    for name, (label, options) in DESIGNS.items():
        for algo in ALGOS:
            steps.append(Step(f"ablation-{name}-{algo}", f"train {algo} with the {label} reward, {seeds} seeds",
                              ("train", "paper", "--algo", algo, *options, "--seeds", str(seeds), *extra,
                               "-o", f"runs/ablation/{name}-{algo}")))
    for algo in ALGOS:
        for scenario in SCENARIOS:
            steps.append(Step(
                f"verify-{algo}-{scenario}", f"verify the {algo} policies on {scenario}",
                ("verify", f"runs/{algo}", "--scenario", scenario, "--episodes", str(verify_episodes),
                 "--exact", "--json", "-o", f"verify/{algo}-{scenario}"),
                ok_codes=(0, 1),
            ))
    return tuple(steps)


def execute(output: str, *, seeds: int, episodes: int | None, verify_episodes: int) -> int:
    """Run every step inside ``output``, then write ``report.md``; return the exit code."""
    from tlkit.cli import main
    from tlkit.commands.demo_report import write_report

    root = ensure_directory(output).resolve()
    logs = ensure_directory(root / "logs")
    steps = plan(seeds=seeds, episodes=episodes, verify_episodes=verify_episodes)
    timings: dict[str, float] = {}
    for number, step in enumerate(steps, start=1):
        print(f"[{number}/{len(steps)}] {step.title} ...", end="", file=sys.stderr, flush=True)
        start = time.perf_counter()
        code = _run_logged(main, step, root, logs / f"{step.name}.log")
        timings[step.name] = time.perf_counter() - start
        print(f" {timings[step.name]:.1f} s", file=sys.stderr)
        if code not in step.ok_codes:
            raise TlkitError(f"step '{step.command}' failed with exit code {code}; see {logs / (step.name + '.log')}")
    report = write_report(root, steps, timings)
    print(f"wrote {Path(output) / report.name}")
    return 0


def _run_logged(main, step: Step, root: Path, log: Path) -> int:
    with contextlib.chdir(root), log.open("w", encoding="utf-8") as handle:
        handle.write(f"$ {step.command}\n")
        handle.flush()
        with contextlib.redirect_stdout(handle), contextlib.redirect_stderr(handle):
            return main(list(step.argv))
