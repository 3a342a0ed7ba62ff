"""A Stable-Baselines3 PPO model for FrozenLake, saved as SB3 saves it and exported to ONNX, for ``tlkit verify``.

    python examples/lake_sb3.py lake-ppo              # 4x4, slippery: writes lake-ppo.zip and lake-ppo.onnx
    python examples/lake_sb3.py lake8-ppo 8x8

PPO is trained for a few updates and its action head is then fitted to the greedy table of
``examples/lake.py`` (cross-entropy on every cell), so that a model of a good policy exists in
seconds; a model of your own, however it was trained, is verified the same way. The ONNX file is
``torch.onnx.export`` of the policy's deterministic action (input ``observation``: a batch of
cells as floats; output: the actions), the recipe Stable-Baselines3's documentation gives.
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger

sys.path.insert(0, str(Path(__file__).resolve().parent))
import lake  # noqa: E402


def train(map_name: str = "4x4", seed: int = 0) -> PPO:
    """PPO on the slippery lake, trained briefly and fitted to the greedy table."""
    torch.set_num_threads(1)
    env = gymnasium.make("FrozenLake-v1", map_name=map_name, is_slippery=True)
    model = PPO("MlpPolicy", env, seed=seed, device="cpu", n_steps=256, verbose=0)
    model.set_logger(Logger(None, []))  # no log files: SB3's default logger makes an empty folder in the temp dir
    model.learn(512)
    table = torch.as_tensor(lake.greedy_policy(env))
    cells = model.policy.obs_to_tensor(np.arange(table.numel()))[0]
    optimizer = torch.optim.Adam(model.policy.parameters(), lr=1e-2)
    for _ in range(300):
        logits = model.policy.get_distribution(cells).distribution.logits
        loss = torch.nn.functional.cross_entropy(logits, table)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return model


class _Actions(torch.nn.Module):
    """The policy's deterministic action, as ONNX exports it."""

    def __init__(self, policy) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, observation):
        return self.policy(observation, deterministic=True)[0]


def export_onnx(model: PPO, path: str | Path) -> None:
    import warnings

    with warnings.catch_warnings():  # the TorchScript exporter's notes on tracing
        warnings.simplefilter("ignore")
        torch.onnx.export(_Actions(model.policy), torch.zeros(1), str(path), input_names=["observation"],
                          output_names=["action"], dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}},
                          dynamo=False)


def main(argv: list[str]) -> None:
    stem = argv[0] if argv else "lake-ppo"
    model = train(argv[1] if len(argv) > 1 else "4x4")
    model.save(f"{stem}.zip")
    export_onnx(model, f"{stem}.onnx")
    print(f"wrote {stem}.zip and {stem}.onnx")


if __name__ == "__main__":
    main(sys.argv[1:])
