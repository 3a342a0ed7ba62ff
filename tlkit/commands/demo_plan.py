"""The demo's steps: each one a tlkit command line, run in-process, its output logged.

The report (:mod:`tlkit.commands.demo_report`) reads only the files these commands
write, so every number in it can be traced to a file and reproduced with the command
printed beside it. The output folder is built aside and moved into place in one step
(:func:`tlkit.files.staged_directory`): an interrupted or failed demo leaves nothing behind,
or the previous folder untouched.
"""

from __future__ import annotations

import contextlib
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tlkit.errors import TlkitError
from tlkit.files import ensure_directory, staged_directory

__all__ = ["Step", "plan", "execute", "ablation_cells", "PAPER_SPEC", "EXAMPLE_3", "DESIGNS", "SCALING", "INTERRUPTED"]

PAPER_SPEC = "F a & F b & F c"
EXAMPLE_3 = "F p2 & (!p2 U p1)"
ALGOS = ("centralized", "semi")
SCENARIOS = ("paper", "paper-slip")
#: The ablation's reward designs: run-folder stem -> (label, tlkit train options). ``--reward`` drops the
#: scenario's step cost and shaping unless they are given again.
DESIGNS = {
    "dense": ("dense (paper, eq. 3.10)", ("--reward", "dense")),
    "indicator": ("indicator", ("--reward", "indicator")),
    "sparse": ("sparse", ("--reward", "sparse")),
    "step": ("sparse + step 0.05", ("--reward", "sparse", "--step-cost", "0.05")),
    "shaping": ("sparse + automaton shaping", ("--reward", "sparse", "--shaping", "automaton")),
}
#: Counterfactual updates in the ablation: folder suffix -> (label, option).
CRM = {"crm-off": ("off", "--no-crm"), "crm-on": ("on", "--crm")}
#: Larger teams on which the semi-decentralized learner's greedy makespans meet the exact optimum.
SCALING = ("three-agents", "four-agents")
#: Exit code of a command stopped by Ctrl-C.
INTERRUPTED = 130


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


def ablation_cells() -> list[tuple[str, str, str]]:
    """``(design, crm, algo)`` of every ablation run, in the plan's order; its folder is ``runs/ablation/D-C-A``."""
    return [(design, crm, algo) for design in DESIGNS for crm in CRM for algo in ALGOS]


def plan(*, seeds: int, episodes: int | None, verify_episodes: int,
         ablation_episodes: int | None = None) -> tuple[Step, ...]:
    """The demo's commands, in order; paths are relative to the output folder.

    ``episodes`` applies to every training (default: each scenario's); ``ablation_episodes``,
    if given, to the ablation's cells only.
    """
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
    cell_extra = ("--episodes", str(ablation_episodes)) if ablation_episodes else extra
    for design, crm, algo in ablation_cells():
        label, options = DESIGNS[design]
        crm_label, crm_option = CRM[crm]
        steps.append(Step(
            f"ablation-{design}-{crm}-{algo}", f"train {algo} with the {label} reward, CRM {crm_label}, {seeds} seeds",
            ("train", "paper", "--algo", algo, *options, crm_option, "--seeds", str(seeds), *cell_extra,
             "-o", f"runs/ablation/{design}-{crm}-{algo}")))
    for scenario in SCALING:
        steps.append(Step(f"train-semi-{scenario}", f"train semi Q-learning on {scenario}, {seeds} seeds",
                          ("train", scenario, "--algo", "semi", "--seeds", str(seeds), *extra,
                           "-o", f"runs/{scenario}-semi")))
    for algo in ALGOS:
        for scenario in SCENARIOS:
            steps.append(Step(
                f"verify-{algo}-{scenario}", f"verify the {algo} policies on {scenario}",
                ("verify", f"runs/{algo}", "--scenario", scenario, "--episodes", str(verify_episodes),
                 "--exact", "--json", "-o", f"verify/{algo}-{scenario}"),
                ok_codes=(0, 1),
            ))
    return tuple(steps)


def execute(output: str, *, seeds: int, episodes: int | None, verify_episodes: int,
            ablation_episodes: int | None = None, force: bool = False) -> int:
    """Run every step in a staged copy of ``output``, write ``report.md``, then move it into place.

    Raises:
        OutputExistsError: ``output`` is a non-empty folder (or a file) and ``force`` is false;
            checked before any step runs.
        KeyboardInterrupt: Ctrl-C, in a step or between them; nothing is left behind.
        TlkitError: a step failed (its last message quoted); nothing is left behind.
    """
    from tlkit.cli import main
    from tlkit.commands.demo_report import write_report

    steps = plan(seeds=seeds, episodes=episodes, verify_episodes=verify_episodes,
                 ablation_episodes=ablation_episodes)
    with staged_directory(output, force=force) as stage:
        root = stage.resolve()
        logs = ensure_directory(root / "logs")
        timings: dict[str, float] = {}
        for number, step in enumerate(steps, start=1):
            print(f"[{number}/{len(steps)}] {step.title} ...", end="", file=sys.stderr, flush=True)
            start = time.perf_counter()
            try:
                code = _run_logged(main, step, root, logs / f"{step.name}.log")
            except BaseException:
                print(file=sys.stderr)  # end the progress line before any message
                raise
            timings[step.name] = time.perf_counter() - start
            if code == INTERRUPTED:  # the step's own Ctrl-C handler answered; stop the whole demo
                print(file=sys.stderr)
                raise KeyboardInterrupt
            print(f" {timings[step.name]:.1f} s", file=sys.stderr)
            if code not in step.ok_codes:
                raise TlkitError(f"step '{step.command}' failed with exit code {code}: "
                                 f"{_last_line(logs / (step.name + '.log'))}")
        write_report(root, steps, timings)
    print(f"wrote {Path(output) / 'report.md'}")
    return 0


def _last_line(log: Path) -> str:
    lines = [line for line in log.read_text(encoding="utf-8").splitlines() if line.strip()]
    return lines[-1] if len(lines) > 1 else "no message"


def _run_logged(main, step: Step, root: Path, log: Path) -> int:
    with contextlib.chdir(root), log.open("w", encoding="utf-8") as handle:
        handle.write(f"$ {step.command}\n")
        handle.flush()
        with contextlib.redirect_stdout(handle), contextlib.redirect_stderr(handle):
            return main(list(step.argv))
