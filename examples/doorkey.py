"""MiniGrid DoorKey for ``tlkit verify --env``: a planning policy and a labelling that reads the environment.

MiniGrid's ``info`` is empty and what the spec talks about — the key carried, the door open, the
agent on the goal — lives in ``env.unwrapped``. A labelling with a parameter named ``env`` is given
the environment copy each step came from, so it reads them there, with no wrapper:

    tlkit verify --env examples/doorkey.py:make --policy examples/doorkey.py:policy \\
        --labels examples/doorkey.py:labelling --spec 'F(key & F(door & F goal))' --episodes 50

``make`` is DoorKey-5x5 fully observed (MiniGrid's ``FullyObsWrapper``: the grid as an image of
``(object, colour, state)`` per cell); its step limit, MiniGrid's ``max_steps``, is the horizon.
``policy`` plans on that image by breadth-first search over (cell, direction): to the key and
pick it up, to the door and open it, to the goal.
"""

from __future__ import annotations

from collections import deque

import gymnasium as gym
import numpy as np
from minigrid.core.constants import DIR_TO_VEC, OBJECT_TO_IDX, STATE_TO_IDX
from minigrid.core.world_object import Door, Goal, Key
from minigrid.wrappers import FullyObsWrapper

LEFT, RIGHT, FORWARD, PICKUP, TOGGLE = 0, 1, 2, 3, 5
AGENT, KEY, DOOR, GOAL = OBJECT_TO_IDX["agent"], OBJECT_TO_IDX["key"], OBJECT_TO_IDX["door"], OBJECT_TO_IDX["goal"]
OPEN = STATE_TO_IDX["open"]
PASSABLE = {OBJECT_TO_IDX["empty"], GOAL}


def make(size: int = 5, **options) -> gym.Env:
    """DoorKey of ``size`` x ``size``, fully observed (``options`` for MiniGrid, such as ``max_steps``)."""
    return FullyObsWrapper(gym.make(f"MiniGrid-DoorKey-{size}x{size}-v0", **options))


def labelling(observation, info, env) -> dict[str, float]:
    """``key``: the agent carries the key; ``door``: the door is open; ``goal``: the agent stands on the goal."""
    grid = env.unwrapped
    doors = [cell for cell in grid.grid.grid if isinstance(cell, Door)]
    here = grid.grid.get(*grid.agent_pos)
    return {"key": 1.0 if isinstance(grid.carrying, Key) else -1.0,
            "door": 1.0 if any(d.is_open for d in doors) else -1.0,
            "goal": 1.0 if isinstance(here, Goal) else -1.0}


def _find(image: np.ndarray, kind: int) -> tuple[int, int] | None:
    found = np.argwhere(image[:, :, 0] == kind)
    return (int(found[0][0]), int(found[0][1])) if found.size else None


def _plan(image: np.ndarray, start: tuple[int, int], direction: int, target: tuple[int, int], onto: bool) -> int:
    """The first action of a shortest path to face ``target`` (or, with ``onto``, stand on it)."""
    def free(x: int, y: int) -> bool:
        kind, _colour, state = image[x, y]
        return (int(kind) in PASSABLE or (int(kind) == DOOR and int(state) == OPEN)) or (x, y) == start

    queue = deque([(start, direction, None)])
    seen = {(start, direction)}
    while queue:
        (x, y), d, first = queue.popleft()
        dx, dy = DIR_TO_VEC[d]
        ahead = (x + int(dx), y + int(dy))
        if (not onto and ahead == target) or (onto and (x, y) == target):
            return first if first is not None else FORWARD
        moves = [(LEFT, (x, y), (d - 1) % 4), (RIGHT, (x, y), (d + 1) % 4)]
        if free(*ahead):
            moves.append((FORWARD, ahead, d))
        for action, cell, facing in moves:
            if (cell, facing) not in seen:
                seen.add((cell, facing))
                queue.append((cell, facing, action if first is None else first))
    return LEFT  # nothing reachable: turn (the episode runs out)


def policy(observation) -> int:
    """Key, door, goal, each by the shortest path on the fully observed grid."""
    image = observation["image"]
    agent = _find(image, AGENT)
    assert agent is not None  # the agent is always on its own grid
    direction = int(observation["direction"])
    dx, dy = DIR_TO_VEC[direction]
    ahead = (agent[0] + int(dx), agent[1] + int(dy))
    key, door = _find(image, KEY), _find(image, DOOR)
    if key is not None:  # not carried yet
        return PICKUP if ahead == key else _plan(image, agent, direction, key, onto=False)
    if door is not None and int(image[door][2]) != OPEN:
        return TOGGLE if ahead == door else _plan(image, agent, direction, door, onto=False)
    goal = _find(image, GOAL)
    return _plan(image, agent, direction, goal, onto=True) if goal is not None else FORWARD
