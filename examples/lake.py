"""FrozenLake: a labels table and a policy of one's own, as files ``tlkit verify --env`` reads.

The policy is greedy in discounted value iteration on the environment's explicit model
(``env.unwrapped.P``) — any other way of getting an action per observation would do.

    python examples/lake.py 8x8 lake8      # writes lake8.npy (actions) and lake8.toml (labels)
"""

from __future__ import annotations

import sys

import gymnasium
import numpy as np


def labels(env) -> dict[str, list[int]]:
    """``goal`` and ``hole`` as the observations (cells) where they hold."""
    desc = env.unwrapped.desc.ravel()
    return {"goal": np.flatnonzero(desc == b"G").tolist(), "hole": np.flatnonzero(desc == b"H").tolist()}


def greedy_policy(env, gamma: float = 0.99, sweeps: int = 1000) -> np.ndarray:
    """``(n_obs,)`` actions greedy in value iteration (reward 1 on entering the goal)."""
    P = env.unwrapped.P
    n, m = len(P), len(P[0])
    prob = np.zeros((n, m, n))
    reward = np.zeros((n, m))
    done = np.zeros((n, m, n), dtype=bool)
    for s in range(n):
        for a in range(m):
            for p, t, r, d in P[s][a]:
                prob[s, a, t] += p
                reward[s, a] += p * r
                done[s, a, t] |= d
    value = np.zeros(n)
    for _ in range(sweeps):
        q = reward + gamma * np.einsum("sat,sat,t->sa", prob, ~done, value)
        value = q.max(axis=1)
    return q.argmax(axis=1).astype(np.int64)


if __name__ == "__main__":
    map_name, stem = sys.argv[1], sys.argv[2]
    env = gymnasium.make("FrozenLake-v1", map_name=map_name, is_slippery=True)
    np.save(f"{stem}.npy", greedy_policy(env))
    table = labels(env)
    with open(f"{stem}.toml", "w", encoding="utf-8") as out:
        out.write("[labels]\n" + "".join(f"{k} = {v}\n" for k, v in table.items()))
