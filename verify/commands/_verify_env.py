"""The work behind ``tlkit verify --env ...`` (a user's environment and policy; imported only then)."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path
from typing import Any

from tlkit.errors import TlkitError


def check_usage(args: argparse.Namespace) -> None:
    """``--env`` needs ``--policy``, ``--labels`` and ``--spec``, and takes no run directory or traces."""
    if args.target or args.traces:
        raise TlkitError("--env verifies a policy in an environment; give no run directory and no --traces")
    missing = [option for option, value in (("--policy", args.policy), ("--labels", args.labels), ("--spec", args.spec))
               if not value]
    if missing:
        raise TlkitError(f"--env needs {', '.join(missing)} (see tlkit verify --help)")
    if args.scenario:
        raise TlkitError("--scenario is for tlkit's own runs; with --env the environment is the scenario")
    if args.export_prism:
        raise TlkitError("--export-prism writes a run's induced chain; it does not go with --env")


def labelling_from(text: str) -> Any:
    """``--labels``: a labels TOML file, or ``module:attribute`` (a labelling function or a ``[labels]`` mapping)."""
    if text.endswith(".toml") or Path(text).is_file():
        if not Path(text).is_file():
            raise TlkitError(f"no labels file {text!r}")
        return text
    from tlkit.objects import load_object

    return load_object(text)


def execute(args: argparse.Namespace, settings) -> tuple[Any, list, list]:
    """Run the verification: ``(report, models, chains)`` as :func:`verify.commands._verify.execute` returns."""
    from tlkit.progress import EVERY, Progress
    from verify.env.blackbox import verify_env
    from verify.env.environment import parse_env_arg
    from verify.env.policies import DEFAULT_TIMEOUT, load_policy

    env_args = dict(parse_env_arg(text) for text in args.env_arg or ())
    policy = load_policy(args.policy)
    labelling = labelling_from(args.labels)
    timeout = DEFAULT_TIMEOUT if args.policy_timeout is None else args.policy_timeout
    with Progress(settings.episodes, "verify", every=EVERY) as bar:
        report = verify_env(args.env, policy, args.spec, labelling, seed=args.seed, horizon=args.horizon,
                            settings=settings, env_args=env_args, label="policy", progress=bar,
                            policy_timeout=timeout)
    # what tlkit replay needs besides the environment: the labelling and the policy, as given
    recorded = {"labels": _as_given(args.labels), "policy": _as_given(args.policy)}
    return replace(report, settings={**report.settings, **recorded}), [], []


def _as_given(text: str) -> str:
    """A file as its absolute path (the report may be replayed from elsewhere), ``MODULE:ATTR`` as it is."""
    path = Path(text)
    return str(path.resolve()) if path.is_file() else text
