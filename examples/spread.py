"""A heuristic controller and a distance labelling for PettingZoo's ``simple_spread`` (the ``mpe2`` package).

Each agent observes ``[velocity (2), position (2), landmarks relative to it (2 N), other agents
relative to it (2 (N - 1)), communication (2 (N - 1))]``. The labelling turns the observations of
a step into distances:

* ``d0``, ``d1``, ...: how close the nearest agent is to landmark 0, 1, ...;
* ``dmin``: the distance between the two closest agents.

The controller sends each agent to a landmark of its own: of the assignments of agents to
landmarks (N! of them, N small), the one with the smallest total distance, which every agent
computes alike from its own observation; it then pushes along the axis with the larger error,
damped by its velocity.

    tlkit verify --env pettingzoo:mpe2.simple_spread_v4 --env-arg N=2 --env-arg max_cycles=50 \\
        --policy examples/spread.py:policy --labels examples/spread.py:labelling \\
        --spec 'F(d0 < 0.1) & F(d1 < 0.1) & G(dmin > 0.05)' --horizon 50 --episodes 200
"""

from __future__ import annotations

import itertools

import numpy as np

#: Velocity gain of the controller (how early it brakes).
DAMPING = 0.6
#: Closer than this to its landmark, an agent waits.
HOLD = 0.03


def _relative(observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Landmarks ``(N, 2)`` and other agents ``(N - 1, 2)`` relative to the observing agent."""
    n = len(observation) // 6
    landmarks = np.asarray(observation[4:4 + 2 * n], dtype=np.float64).reshape(n, 2)
    others = np.asarray(observation[4 + 2 * n:4 + 2 * n + 2 * (n - 1)], dtype=np.float64).reshape(n - 1, 2)
    return landmarks, others


def _target(observation: np.ndarray) -> np.ndarray:
    """The observing agent's landmark (relative to it) under the cheapest assignment."""
    landmarks, others = _relative(observation)
    agents = np.vstack([np.zeros((1, 2)), others])  # the observer first, all relative to it
    # the cheapest matching is the same from every agent's view, so no two agents pick one landmark
    best, choice = np.inf, 0
    for perm in itertools.permutations(range(len(landmarks))):
        cost = sum(np.linalg.norm(landmarks[perm[i]] - agents[i]) for i in range(len(agents)))
        if cost < best - 1e-12:
            best, choice = cost, perm[0]
    return landmarks[choice]


def policy(observation: np.ndarray) -> int:
    """A discrete action: 0 stay, 1 left, 2 right, 3 down, 4 up."""
    target = _target(observation)
    if np.linalg.norm(target) < HOLD:
        return 0
    error = target - DAMPING * np.asarray(observation[0:2], dtype=np.float64)
    axis = int(np.argmax(np.abs(error)))
    if axis == 0:
        return 2 if error[0] > 0 else 1
    return 4 if error[1] > 0 else 3


def labelling(observations: dict, infos: dict) -> dict[str, float]:
    """``d0``, ``d1``, ... (nearest agent to each landmark) and ``dmin`` (closest pair of agents)."""
    rows = list(observations.values())
    n = len(rows[0]) // 6
    signals = {}
    for j in range(n):
        signals[f"d{j}"] = float(min(np.linalg.norm(np.asarray(o[4 + 2 * j:6 + 2 * j], dtype=np.float64)) for o in rows))
    pairs = [np.linalg.norm(np.asarray(o[4 + 2 * n + 2 * k:6 + 2 * n + 2 * k], dtype=np.float64))
             for o in rows for k in range(n - 1)]
    signals["dmin"] = float(min(pairs)) if pairs else float("inf")
    return signals
