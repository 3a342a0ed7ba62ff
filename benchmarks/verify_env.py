"""Black-box verification speed: episodes/s of ``verify_env`` against a bare loop over the same environment.

    PYTHONPATH=. python benchmarks/verify_env.py

Prints one row per case: episodes, environment steps, CPU seconds and episodes/s (CPU time,
so that other load on the machine does not count) of verify_env, and of a loop that only
resets and steps the environment with the same policy (what any rollout costs).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import gymnasium

_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]  # benchmarks/verify.py is not the package
sys.path[:0] = [str(_HERE.parent), str(_HERE.parent / "examples")]
import lake  # noqa: E402
import spread  # noqa: E402

from verify.env.blackbox import verify_env  # noqa: E402


def _bare_gym(make, policy, episodes, horizon):
    env, steps = make(), 0
    for e in range(episodes):
        obs, _ = env.reset(seed=e)
        for _ in range(horizon):
            obs, _r, term, trunc, _i = env.step(policy(obs))
            steps += 1
            if term or trunc:
                break
    return steps


def _bare_zoo(make, episodes, horizon):
    env, steps = make(), 0
    for e in range(episodes):
        obs, infos = env.reset(seed=e)
        spread.labelling(obs, infos)
        for _ in range(horizon):
            if not env.agents:
                break
            obs, _r, _te, _tr, infos = env.step({a: spread.policy(obs[a]) for a in env.agents})
            spread.labelling(obs, infos)
            steps += 1
    return steps


def _timed(fn):
    start = time.process_time()
    out = fn()
    return out, time.process_time() - start


def main() -> None:
    rows = []
    env8 = gymnasium.make("FrozenLake-v1", map_name="8x8", is_slippery=True)
    table, labels = lake.greedy_policy(env8), lake.labels(env8)
    for copies in (1, 32):
        report, cpu = _timed(lambda copies=copies: verify_env("gymnasium:FrozenLake-v1", table, "F goal & G !hole", labels,
                                                 episodes=2000, horizon=200, copies=copies,
                                                 env_args={"map_name": "8x8", "is_slippery": True}))
        rows.append((f"FrozenLake 8x8, verify_env, {copies} copies", 2000, report.settings["env_steps"], cpu))
    steps, cpu = _timed(lambda: _bare_gym(lambda: gymnasium.make("FrozenLake-v1", map_name="8x8", is_slippery=True),
                                          lambda o: int(table[o]), 2000, 200))
    rows.append(("FrozenLake 8x8, bare loop", 2000, steps, cpu))
    spec = "F(d0 < 0.1) & F(d1 < 0.1) & G(dmin > 0.05)"
    args = {"N": 2, "max_cycles": 50}
    report, cpu = _timed(lambda: verify_env("pettingzoo:mpe2.simple_spread_v4", spread.policy, spec, spread.labelling,
                                             episodes=100, horizon=50, env_args=args))
    rows.append(("simple_spread N=2, verify_env, 32 copies", 100, report.settings["env_steps"], cpu))
    from mpe2 import simple_spread_v4

    steps, cpu = _timed(lambda: _bare_zoo(lambda: simple_spread_v4.parallel_env(**args), 100, 50))
    rows.append(("simple_spread N=2, bare loop (+ labelling)", 100, steps, cpu))
    print(f"{'case':44s} {'episodes':>8s} {'steps':>7s} {'CPU s':>7s} {'episodes/s':>10s} {'steps/s':>8s}")
    for name, episodes, steps, cpu in rows:
        print(f"{name:44s} {episodes:8d} {steps:7d} {cpu:7.2f} {episodes / cpu:10.0f} {steps / cpu:8.0f}")


if __name__ == "__main__":
    main()
