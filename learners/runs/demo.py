"""The demo's steps: each one a library call (compile, train, verify), its output logged.

Every step also carries the ``tlkit`` command line that does the same, which the report prints
so that each number can be reproduced from a shell; the demo itself never goes through the
command line. The report (:mod:`learners.runs.demo_report`) reads only the files the steps
write. The output folder is built aside and moved into place in one step
(:func:`tlkit.files.staged_directory`): an interrupted or failed demo leaves nothing behind,
or the previous folder untouched. ``tlkit demo`` (:mod:`tlkit.commands.demo`) is the command.
"""

from __future__ import annotations

import contextlib
import shlex
import sys
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import automata
from automata.figures import RenderWarning, render
from learners.model.scenario import load_scenario
from learners.runs.rundir import caused_by_interrupt, train_run, with_design
from tlkit.errors import TlkitError
from tlkit.files import atomic_write, ensure_directory, staged_directory
from tlkit.progress import Progress
from verify.report import write_report
from verify.results import dumps
from verify.runs import verify_run
from verify.verifier import Settings

__all__ = ["Step", "plan", "execute", "ablation_cells", "PAPER_SPEC", "EXAMPLE_3", "DESIGNS", "SCALING", "INTERRUPTED"]

PAPER_SPEC = "F a & F b & F c"
EXAMPLE_3 = "F p2 & (!p2 U p1)"
ALGOS = ("centralized", "semi")
SCENARIOS = ("paper", "paper-slip")
#: The ablation's reward designs: run-folder stem -> (label, reward design). A ``mode`` is a whole design:
#: the scenario's step cost and shaping are dropped unless given again (:func:`learners.runs.rundir.with_design`).
_DESIGNS: dict[str, tuple[str, dict[str, Any]]] = {
    "dense": ("dense (paper, eq. 3.10)", {"mode": "dense"}),
    "indicator": ("indicator", {"mode": "indicator"}),
    "sparse": ("sparse", {"mode": "sparse"}),
    "step": ("sparse + step 0.05", {"mode": "sparse", "step_cost": 0.05}),
    "shaping": ("sparse + automaton shaping", {"mode": "sparse", "shaping": "automaton"}),
}
_OPTIONS = {"mode": "--reward", "step_cost": "--step-cost", "shaping": "--shaping"}
#: The same designs as ``tlkit train`` options: run-folder stem -> (label, options).
DESIGNS = {stem: (label, tuple(word for key, value in design.items() for word in (_OPTIONS[key], str(value))))
           for stem, (label, design) in _DESIGNS.items()}
#: Counterfactual updates in the ablation: folder suffix -> (label, option).
CRM = {"crm-off": ("off", "--no-crm"), "crm-on": ("on", "--crm")}
#: Larger teams on which the semi-decentralized learner's greedy makespans meet the exact optimum.
SCALING = ("three-agents", "four-agents")
#: Exit code of a command stopped by Ctrl-C.
INTERRUPTED = 130


@dataclass(frozen=True, slots=True)
class Step:
    """One step of the demo.

    Attributes:
        name: short name, also the log file's stem.
        title: what the step does, as shown while it runs.
        argv: the ``tlkit`` arguments that do the same from a shell (relative to the output folder).
        ok_codes: exit codes that count as success (a failed spec is a result of verify, not an error).
        call: the library call (run in the output folder, its output logged) -> exit code.
    """

    name: str
    title: str
    argv: tuple[str, ...]
    ok_codes: tuple[int, ...] = (0,)
    call: Callable[[], int] = field(default=lambda: 0, compare=False, repr=False)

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
             ("compile", PAPER_SPEC, "-o", "automata/paper", "--format", ",".join(_FIGURE_FORMATS)),
             call=partial(_compile, PAPER_SPEC, "automata/paper")),
        Step("compile-example3", f"compile {EXAMPLE_3} (Fig. 1)",
             ("compile", EXAMPLE_3, "-o", "automata/example3", "--format", ",".join(_FIGURE_FORMATS)),
             call=partial(_compile, EXAMPLE_3, "automata/example3")),
    ]
    extra = ("--episodes", str(episodes)) if episodes else ()
    for algo in ALGOS:
        steps.append(Step(f"train-{algo}", f"train {algo} Q-learning on paper, {seeds} seeds",
                          ("train", "paper", "--algo", algo, "--seeds", str(seeds), *extra, "-o", f"runs/{algo}"),
                          call=partial(_train, "paper", algo, seeds, episodes, f"runs/{algo}")))
    cell_episodes = ablation_episodes or episodes
    cell_extra = ("--episodes", str(cell_episodes)) if cell_episodes else ()
    for design, crm, algo in ablation_cells():
        label, options = DESIGNS[design]
        crm_label, crm_option = CRM[crm]
        folder = f"runs/ablation/{design}-{crm}-{algo}"
        steps.append(Step(
            f"ablation-{design}-{crm}-{algo}", f"train {algo} with the {label} reward, CRM {crm_label}, {seeds} seeds",
            ("train", "paper", "--algo", algo, *options, crm_option, "--seeds", str(seeds), *cell_extra, "-o", folder),
            call=partial(_train, "paper", algo, seeds, cell_episodes, folder, design=_DESIGNS[design][1],
                         crm=crm == "crm-on")))
    for scenario in SCALING:
        steps.append(Step(f"train-semi-{scenario}", f"train semi Q-learning on {scenario}, {seeds} seeds",
                          ("train", scenario, "--algo", "semi", "--seeds", str(seeds), *extra,
                           "-o", f"runs/{scenario}-semi"),
                          call=partial(_train, scenario, "semi", seeds, episodes, f"runs/{scenario}-semi")))
    for algo in ALGOS:
        for scenario in SCENARIOS:
            steps.append(Step(
                f"verify-{algo}-{scenario}", f"verify the {algo} policies on {scenario}",
                ("verify", f"runs/{algo}", "--scenario", scenario, "--episodes", str(verify_episodes),
                 "--exact", "--json", "-o", f"verify/{algo}-{scenario}"),
                ok_codes=(0, 1),
                call=partial(_verify, f"runs/{algo}", scenario, verify_episodes, f"verify/{algo}-{scenario}"),
            ))
    return tuple(steps)


#: The files of each automaton: its FSA file, Graphviz and HOA texts, and its figures.
_FIGURE_FORMATS = ("json", "dot", "hoa", "svg", "png")


def _compile(formula: str, folder: str) -> int:
    """The automaton of ``formula`` as ``folder/fsa.<format>`` for every format of :data:`_FIGURE_FORMATS`."""
    fsa = automata.translate(formula)
    files: dict[str, str | bytes] = {"json": fsa.to_json(), "dot": fsa.to_dot(), "hoa": fsa.to_hoa()}
    for fmt in _FIGURE_FORMATS[3:]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RenderWarning)
            files[fmt] = render(fsa, fmt).data
    ensure_directory(Path(folder))
    written = [atomic_write(Path(folder) / f"fsa.{fmt}", data) for fmt, data in files.items()]
    print(f"{fsa.formula}\n  {fsa.n_states:,} states, {fsa.n_edges:,} edges\nwrote {', '.join(map(str, written))}")
    return 0


def _train(name: str, algo: str, seeds: int, episodes: int | None, folder: str, *,
           design: Mapping[str, Any] | None = None, crm: bool | None = None) -> int:
    """Train ``algo`` on the built-in scenario ``name`` (with another reward design or CRM) into ``folder``."""
    scenario = with_design(load_scenario(name), crm=crm, **dict(design or {}))
    summary = train_run(scenario, algo, folder, seeds=range(seeds), episodes=episodes, progress=Progress)
    print(f"{algo} Q-learning on {name}: {len(summary['seeds'])} seeds x {summary['episodes']:,} episodes, greedy "
          f"makespans {summary['greedy_makespan']} (optimal {summary['optimal_makespan']}); wrote {folder}/")
    return INTERRUPTED if summary["interrupted"] else 0


def _verify(run: str, scenario: str, episodes: int, folder: str) -> int:
    """Verify every seed of ``run`` in ``scenario``, exactly too; the report into ``folder`` and as JSON on stdout."""
    settings = Settings(episodes=episodes, exact=True)
    with Progress(settings.episodes, "verify") as bar:
        report = verify_run(run, scenario=scenario, settings=settings, progress=bar)
    write_report(report, folder, report.model)
    print(dumps(report.to_dict()))
    return 0 if report.holds else 1


def execute(output: str, *, seeds: int, episodes: int | None, verify_episodes: int,
            ablation_episodes: int | None = None, force: bool = False) -> int:
    """Run every step in a staged copy of ``output``, write ``report.md``, then move it into place.

    Raises:
        OutputExistsError: ``output`` is a non-empty folder (or a file) and ``force`` is false;
            checked before any step runs.
        KeyboardInterrupt: Ctrl-C, in a step or between them; nothing is left behind.
        TlkitError: a step failed (its last message quoted); nothing is left behind.
    """
    from learners.runs.demo_report import write_report as write_demo_report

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
                code = _run_logged(step, root, logs / f"{step.name}.log")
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
        write_demo_report(root, steps, timings)
    print(f"wrote {Path(output) / 'report.md'}")
    return 0


def _last_line(log: Path) -> str:
    lines = [line for line in log.read_text(encoding="utf-8").splitlines() if line.strip()]
    return lines[-1] if len(lines) > 1 else "no message"


def _run_logged(step: Step, root: Path, log: Path) -> int:
    """Run the step in ``root`` with its output in ``log``; an error becomes its message there and exit code 2."""
    with contextlib.chdir(root), log.open("w", encoding="utf-8") as handle:
        handle.write(f"$ {step.command}\n")
        handle.flush()
        with contextlib.redirect_stdout(handle), contextlib.redirect_stderr(handle):
            try:
                return step.call()
            except (TlkitError, OSError) as error:
                message = str(error) if isinstance(error, TlkitError) else \
                    f"{error.strerror or error}{f': {error.filename}' if error.filename else ''}"
                print(f"tlkit {step.argv[0]}: error: {message}", file=handle)
                return 2
            except Exception as error:  # e.g. an ImportError "initialization failed" of a C extension Ctrl-C hit
                if caused_by_interrupt(error):
                    raise KeyboardInterrupt from error
                raise
