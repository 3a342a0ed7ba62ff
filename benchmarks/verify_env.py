"""Black-box verification speed: episodes/s of ``verify_env`` against a bare loop over the same environment,
and a Stable-Baselines3 policy asked in batches against the same model asked once per observation.

    PYTHONPATH=. python benchmarks/verify_env.py            # every case
    PYTHONPATH=. python benchmarks/verify_env.py --sb3      # only the neural policies (needs make setup-sb3)
    PYTHONPATH=. python benchmarks/verify_env.py --sb3 --episodes 500

Prints one row per case: episodes, environment steps, CPU seconds and episodes/s (CPU time,
so that other load on the machine does not count) of verify_env, and of a loop that only
resets and steps the environment with the same policy (what any rollout costs).

The neural cases: a PPO model (Stable-Baselines3, an MLP of 64 x 64, ``examples/lake_sb3.py``:
trained briefly on FrozenLake 8x8, slippery, then fitted to the greedy table of examples/lake.py,
so that its episodes are as long as a good policy's) verified on 32 copies of the environment in lockstep, once as
``sb3:PPO:model.zip`` (``model.predict`` on the 32 observations of a step at once), once as the
same model behind a per-observation callable (``model.predict(observation)``, what a user had to
write before), and once exported to ONNX (``torch.onnx.export``, as ``examples/lake_sb3.py`` does) and run by onnxruntime in
batches. The three verdicts are checked equal (same seeds, same actions) before the times are
printed side by side, CPU and wall-clock seconds and the speed-up over the per-observation
callable in each (on a loaded machine the wall clock mostly measures the other load). PyTorch runs on one thread in
every case.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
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


def _timed_wall(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.process_time() - cpu, time.perf_counter() - wall


def neural(episodes: int) -> None:
    """The SB3 PPO model on FrozenLake 8x8: batched, per observation, and as ONNX, side by side."""
    import lake_sb3
    import numpy as np

    from verify.env.policies import load_onnx, load_sb3

    args = {"map_name": "8x8", "is_slippery": True}
    labels = lake.labels(gymnasium.make("FrozenLake-v1", **args))
    with tempfile.TemporaryDirectory() as folder:
        model = lake_sb3.train("8x8")  # also puts PyTorch on one thread
        model.save(Path(folder) / "ppo.zip")
        onnx_path = Path(folder) / "ppo.onnx"
        lake_sb3.export_onnx(model, onnx_path)
        batched = load_sb3("PPO", Path(folder) / "ppo.zip")
        onnx = load_onnx(onnx_path)

    def one_by_one(observation):
        return int(batched.model.predict(observation, deterministic=True)[0])

    cases = [("SB3 PPO, sb3:PPO:model.zip (batched)", batched), ("SB3 PPO, per-observation callable", one_by_one),
             ("SB3 PPO as ONNX, onnx:model.onnx (batched)", onnx)]
    rows, verdicts = [], []
    for name, policy in cases:
        report, cpu, wall = _timed_wall(lambda policy=policy: verify_env(
            "gymnasium:FrozenLake-v1", policy, "F goal & G !hole", labels, episodes=episodes, horizon=200,
            env_args=args))
        rows.append((name, episodes, report.settings["env_steps"], cpu, wall))
        verdicts.append((report.aggregate.satisfied, report.settings["env_steps"],
                         np.asarray(report.aggregate.traces.robustness).tobytes()))
    assert verdicts[0] == verdicts[1] == verdicts[2], "the three ways of asking the same model disagree"
    print(f"FrozenLake 8x8 (slippery), {episodes} episodes, horizon 200, 32 copies; satisfied "
          f"{verdicts[0][0]} of {episodes} in every case")
    print(f"{'case':44s} {'episodes':>8s} {'steps':>7s} {'CPU s':>7s} {'wall s':>7s} {'CPU speed-up':>12s} "
          f"{'wall speed-up':>13s}")
    base_cpu, base_wall = rows[1][3], rows[1][4]
    for name, n, steps, cpu, wall in rows:
        print(f"{name:44s} {n:8d} {steps:7d} {cpu:7.2f} {wall:7.2f} {base_cpu / cpu:11.1f}x {base_wall / wall:12.1f}x")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sb3", action="store_true", help="only the neural policies")
    parser.add_argument("--episodes", type=int, default=2000, help="episodes of the neural cases (default 2000)")
    options = parser.parse_args()
    if options.sb3:
        neural(options.episodes)
        return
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
    print()
    neural(options.episodes)


if __name__ == "__main__":
    main()
