"""The greedy rollout without slip and the automaton trajectory it takes.

A rollout follows the team's nominal moves (deterministic: no slip); its makespan is the number
of steps until the automaton first reaches an accepting state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tlkit.formula import Prop, atoms

__all__ = ["Rollout", "greedy_rollout", "automaton_trajectory"]


@dataclass(frozen=True, slots=True)
class Rollout:
    """A greedy rollout without slip.

    Attributes:
        cells: ``(T + 1, n)`` joint cells, the start first.
        q: ``(T + 1,)`` automaton states (``q[0]`` after reading the start).
        makespan: steps to the first accepting state, or None if not reached within the cap.
    """

    cells: np.ndarray
    q: np.ndarray
    makespan: int | None


#: Past this step cap a rollout ends at its first repeated (cells, automaton state): a deterministic policy on
#: nominal moves then repeats the same loop to the cap (a horizon of 10^12 steps would never end).
LOOP_CHECK_HORIZON = 10**6


def greedy_rollout(policy, product, horizon: int | None = None) -> Rollout:
    """Roll ``policy`` (anything with ``act(states, q)``) out from the start on nominal moves (no slip).

    A policy that acts on the cells and the automaton state alone (every greedy policy) repeats itself
    once a state repeats; past :data:`LOOP_CHECK_HORIZON` steps of cap the rollout ends there."""
    horizon = product.game.scenario.horizon if horizon is None else int(horizon)
    cells, q = product.initial(1)
    path, states = [cells[0]], [int(q[0])]
    seen: set[tuple[int, ...]] | None = set() if horizon > LOOP_CHECK_HORIZON else None
    for t in range(1, horizon + 1):  # one joint step per iteration (a single trajectory)
        actions = policy.act(cells, q)
        cells = product.nominal_step(cells, actions)
        q = product.advance(q, cells)
        path.append(cells[0])
        states.append(int(q[0]))
        if product.accepting[q[0]]:
            return Rollout(np.array(path), np.array(states), t)
        if product.trap[q[0]]:
            break
        if seen is not None:
            here = (*(int(c) for c in cells[0]), int(q[0]))
            if here in seen:
                break
            seen.add(here)
    return Rollout(np.array(path), np.array(states), None)


def automaton_trajectory(product, rollout: Rollout) -> str:
    """``q0 -c/A1-> q3 -b/A2-> q6 -a/A1-> qf``: each automaton move with who did what.

    A label lists the propositions of the taken edge's guard that hold at that step, each with
    the agents whose own robustness makes it hold (``-`` when the guard mentions none that hold).
    """
    fsa, names, team = product.fsa, product.proposition_names, product.team
    agents = team.agent_names
    parts = [fsa.states[int(rollout.q[0])].name]
    for t in range(1, len(rollout.q)):
        source, target = int(rollout.q[t - 1]), int(rollout.q[t])
        if source == target:
            continue
        guard = next((e.guard for e in fsa.edges if e.source == source and e.target == target), None)
        mentioned = {a.name for a in atoms(guard) if isinstance(a, Prop)} if guard is not None else set()
        cells = rollout.cells[t]
        labels = []
        for p, name in enumerate(names):
            doers = [agents[i] for i in range(len(agents)) if team.robustness[i][p, cells[i]] > 0]
            if doers and name in mentioned:
                labels.append(f"{name}/{'+'.join(doers)}")
        parts.append(f"-{','.join(labels) or '-'}-> {fsa.states[target].name}")
    return " ".join(parts)
