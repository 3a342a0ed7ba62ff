"""The work behind ``tlkit verify`` (imported only when the command runs)."""

from __future__ import annotations

import argparse
from pathlib import Path

from tlkit.errors import OptionError, OutputExistsError, TlkitError
from tlkit.printer import to_text
from verify.stats import okamoto_sample_size
from verify.verifier import Settings, make_report, verify_traces


def check_options(args: argparse.Namespace) -> None:
    """The checks that involve two options, or an :class:`OptionError` naming them.

    Each option's own range is checked by its argparse type (``tlkit.commands.arguments``),
    so by now every number is finite and in range on its own.
    """
    if not args.alpha + args.beta < 1.0:  # otherwise Wald's two boundaries cross at the start
        raise OptionError(f"--alpha + --beta must be below 1, found {args.alpha:g} + {args.beta:g}")
    p, d = args.min_probability, args.indifference
    if p is not None and not (p - d >= -1e-12 and p + d <= 1.0 + 1e-12):  # rounding of 0.99 + 0.01 aside
        raise OptionError(f"--min-probability ± --indifference must stay within [0, 1] (the SPRT tests P + d against "
                          f"P - d), found {p:g} ± {d:g}; use --indifference {min(p, 1.0 - p):g} or less")


def settings_from(args: argparse.Namespace) -> Settings:
    """Validate the numeric options (:func:`check_options`) and turn them into :class:`Settings`."""
    check_options(args)
    episodes = args.episodes if args.episodes is not None else okamoto_sample_size(args.epsilon, 1 - args.confidence)
    if args.max_episodes is not None and args.max_episodes < episodes:
        raise OptionError(f"--max-episodes must be at least the episodes ({episodes:,}), found {args.max_episodes}")
    limits = {name: value for name in ("max_states", "max_transitions", "max_steps")
              if (value := getattr(args, name, None)) is not None}
    return Settings(episodes=episodes, confidence=args.confidence, min_probability=args.min_probability,
                    indifference=args.indifference, alpha=args.alpha, beta=args.beta,
                    max_episodes=args.max_episodes, exact=args.exact, **limits)


def _check_usage(args: argparse.Namespace) -> None:
    if getattr(args, "env", None):
        from verify.commands._verify_env import check_usage

        return check_usage(args)
    if getattr(args, "policy", None) or getattr(args, "labels", None) or getattr(args, "env_arg", None) \
            or getattr(args, "policy_timeout", None) is not None:
        raise TlkitError("--policy, --policy-timeout, --labels and --env-arg go with --env ENV")
    if args.traces and args.target:
        raise TlkitError("give either a run directory / policy or --traces FILE, not both")
    if not args.traces and not args.target:
        raise TlkitError("nothing to verify: give a run directory or policy file, --traces FILE --spec SPEC, "
                         "or --env ENV --policy POLICY --labels LABELS --spec SPEC")
    if args.traces and not args.spec:
        raise TlkitError("--traces needs --spec FORMULA or --spec FSA.json")
    if args.spec and not args.traces:
        raise TlkitError("--spec goes with --traces; a policy is verified against its scenario's spec")
    if args.traces and (args.exact or args.export_prism or args.scenario or args.horizon is not None):
        raise TlkitError("--exact, --export-prism, --scenario and --horizon need a policy, not --traces")


def _load_spec(text: str):
    """A formula text or an FSA file -> (formula, automaton)."""
    import automata

    return automata.load_spec(text)


def execute(args: argparse.Namespace):
    """Run the verification the arguments ask for: ``(report, models, chains)``."""
    _check_usage(args)
    settings = settings_from(args)
    check_outputs(args)
    if getattr(args, "env", None):
        from verify.commands import _verify_env

        return _verify_env.execute(args, settings)
    if args.traces:
        from tlkit.trace import load_trace

        trace = load_trace(args.traces)
        spec, fsa = _load_spec(args.spec)
        verdict = verify_traces(trace, spec, fsa, settings, label=Path(args.traces).name)
        extra = {"automaton_hash": getattr(fsa, "content_hash", None), "automaton_states": int(fsa.n_states),
                 "propositions": dict(getattr(fsa, "propositions", {}) or {})}
        origin = args.spec if Path(args.spec).is_file() else None
        return make_report(to_text(spec), args.traces, (verdict,), settings, extra, fsa=fsa, origin=origin), [], []
    from tlkit.progress import EVERY, Progress
    from verify.runs import verify_run

    with Progress(settings.episodes, "verify", every=EVERY) as bar:  # its total becomes episodes x seeds once the run is read
        report = verify_run(args.target, scenario=args.scenario, horizon=args.horizon, settings=settings,
                            seed=args.seed, chains=bool(args.export_prism), progress=bar)
    chains = [(v.label, v.chain) for v in report.verdicts] if args.export_prism else []
    return report, [report.model], chains


def check_outputs(args: argparse.Namespace) -> None:
    """``-o`` and ``--export-prism``: refuse an occupied folder before any work (unless ``--force``), or one folder twice."""
    folders = [(option, value) for option, value in (("-o", args.output), ("--export-prism", args.export_prism))
               if value]
    if len(folders) == 2 and Path(folders[0][1]).resolve() == Path(folders[1][1]).resolve():
        raise OptionError(f"-o and --export-prism need different folders, found {folders[0][1]} for both")
    for option, value in folders:
        target = Path(value)
        if getattr(args, "force", False) or not target.exists():
            continue
        if not target.is_dir() or any(target.iterdir()):
            what = "folder" if target.is_dir() else "file"
            raise OutputExistsError(f"{option} {value}: already exists (a non-empty {what}); choose another "
                                    "folder or pass --force to replace it whole")


def export(chains, folder: str, report, *, force: bool = False) -> None:
    """Write each seed's induced chain as one folder (a sub-folder per seed when there are several).

    The folder is built aside and moved into place whole (:func:`tlkit.files.staged_directory`).
    """
    from tlkit.files import staged_directory
    from verify.export import export_drn, export_prism

    with staged_directory(folder, force=force) as stage:
        for label, chain in chains:
            where = stage if len(chains) == 1 else stage / label.replace(" ", "-")
            export_prism(chain, where, report.aggregate.horizon)
            export_drn(chain, where / "product.drn", comment=f"tlkit product chain of {report.source} ({label})\n"
                       f"spec: {report.spec}; query: P=? [ F<={report.aggregate.horizon} \"accept\" ]")


def write(report, folder: str, models, *, force: bool = False) -> None:
    """The report folder (:func:`verify.report.write_report`: it appears whole or not at all)."""
    from verify.report import write_report

    write_report(report, folder, models[0] if models else None, force=force)
