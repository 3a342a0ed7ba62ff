"""Re-run one episode of a `tlkit verify --env ... -o DIR` report and check that it reproduces.

The environment is made again as the report records it (report.json's settings: env,
env_args, horizon, labels, policy, the spec's automaton hash), reset with the episode's seed
(traces.csv) and stepped with the actions recorded for it (failures.json; a trace whose steps
were not kept is stepped by the policy, which is deterministic). The replayed trace is judged as
the report judged it; its verdict, robustness, length and automaton states must be the ones
recorded, or the replay is an error that says what differs.

--frames DIR writes one PNG per step (the environment's render_mode="rgb_array" frame beside
the move, the automaton state and the robustness, the step marked on the whole trace's
curve) and --gif FILE the same frames as an animated GIF. Both appear whole or not at all;
an existing DIR that is not empty, or an existing FILE, is refused unless --force.

Exit status: 0 when the trace reproduces, 2 when it does not or on bad input.

Examples:
  tlkit replay report/ --trace 3
  tlkit replay report/ --trace 3 --frames frames/ --gif trace3.gif
  tlkit replay report/ --trace 3 --json
"""

from __future__ import annotations

import argparse
from pathlib import Path

from tlkit.commands.arguments import non_negative_int


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("report", metavar="REPORT_DIR", help="a folder written by tlkit verify --env ... -o DIR")
    parser.add_argument("--trace", type=non_negative_int, required=True, metavar="N",
                        help="the trace to re-run (traces.csv's trace column)")
    parser.add_argument("--frames", metavar="DIR", help="write each step's frame as DIR/step-000.png, ...")
    parser.add_argument("--gif", metavar="FILE", help="write the frames as an animated GIF")
    parser.add_argument("--policy", metavar="MODULE:ATTR|TABLE.npy",
                        help="the policy, for a trace whose actions were not kept (default: the report's)")
    parser.add_argument("--json", action="store_true", help="print the replayed verdict and robustness as JSON")
    parser.add_argument("--force", action="store_true", help="replace an existing --frames folder or --gif file")


def _check_outputs(args: argparse.Namespace) -> None:
    from tlkit.errors import OptionError, OutputExistsError

    if args.gif and not args.gif.lower().endswith(".gif"):
        raise OptionError(f"--gif writes a .gif file, found {args.gif}")
    if args.force:
        return
    if args.frames and Path(args.frames).exists() and (not Path(args.frames).is_dir() or any(Path(args.frames).iterdir())):
        raise OutputExistsError(f"--frames {args.frames}: already exists (not an empty folder); choose another "
                                "folder or pass --force to replace it whole")
    if args.gif and Path(args.gif).exists():
        raise OutputExistsError(f"--gif {args.gif}: already exists; choose another file or pass --force")


def _steps(replayed) -> list[dict]:
    from verify.results import jsonable

    record = replayed.record
    out = []
    for t, state in enumerate(record.states):
        move = replayed.actions[t - 1] if 0 < t <= len(replayed.actions) else None
        out.append({"step": t, "move": None if move is None else {a: _plain(v) for a, v in move.items()},
                    "position": None if record.positions is None else [int(c) for c in record.positions[t]],
                    "valuation": list(record.valuations[t]), "automaton_state": state,
                    "spec_robustness": jsonable(float(record.spec_robustness[t]))})
    return out


def _plain(value):
    return value.tolist() if hasattr(value, "tolist") else value


def _table(replayed) -> str:
    positions = replayed.record.positions is not None
    rows = [("step", "move") + (("observation",) if positions else ()) + ("holds", "state", "rho spec (suffix)")]
    for step in _steps(replayed):
        move = step["move"]
        where = (" ".join(str(c) for c in step["position"]),) if positions else ()
        shown = "-" if move is None else (str(move["agent"]) if list(move) == ["agent"] else
                                          " ".join(f"{a}={v}" for a, v in move.items()))
        rho = step["spec_robustness"]
        rows.append((str(step["step"]), shown, *where, " ".join(step["valuation"]) or "-", step["automaton_state"],
                     "-" if rho is None else f"{rho:.3g}"))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip() for r in rows)


def run(args: argparse.Namespace) -> int:
    from verify.commands._verify_env import labelling_from
    from verify.env.policies import load_policy
    from verify.replay import read_recorded, replay_trace
    from verify.results import dumps, jsonable

    _check_outputs(args)
    report, recorded = read_recorded(args.report, args.trace)
    settings = report["settings"]
    text = args.policy or (settings.get("policy") if recorded.actions is None else None)
    policy = load_policy(text) if text else None
    render = bool(args.frames or args.gif)
    replayed = replay_trace(report, recorded, labelling_from(str(settings["labels"])), policy, render=render)
    record = replayed.record
    written: dict[str, object] = {}
    if render:
        from verify.figure import replay_figure, write_frames, write_gif

        assert replayed.frames is not None  # render asked for them
        figures = [replay_figure(frame, record, t, replayed.actions[t - 1] if 0 < t <= len(replayed.actions) else None)
                   for t, frame in enumerate(replayed.frames)]
        if args.frames:
            written["frames"] = [str(p) for p in write_frames(figures, args.frames, force=args.force)]
        if args.gif:
            written["gif"] = str(write_gif(figures, args.gif))
    verdict = "accepted" if record.accepted else "rejected"
    if args.json:
        print(dumps({"trace": recorded.index, "policy": recorded.policy, "seed": recorded.seed,
                     "accepted": record.accepted, "verdict": verdict, "robustness": jsonable(record.robustness),
                     "length": len(record.states), "reproduces": True, "steps": _steps(replayed), **written}))
        return 0
    print(f"trace {recorded.index} ({recorded.policy}, env seed {recorded.seed}): {verdict}, "
          f"rho = {record.robustness:.6g}, {len(record.states)} positions: reproduces the report")
    print(_table(replayed))
    if "frames" in written:
        frames = written["frames"]
        assert isinstance(frames, list)
        print(f"frames: {len(frames)} in {args.frames}")
    if "gif" in written:
        print(f"gif: {written['gif']}")
    return 0
