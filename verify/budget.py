"""The work a verification may do, checked before it starts.

Rollouts are budgeted in *simulated agent-steps*: the most episodes the run may roll out
(``episodes``, or with a requested probability the SPRT's cap ``max_episodes``, by default ten
times ``episodes``) × seeds × horizon (moves per episode) × agents. Episodes that end early (the
automaton decided) cost less, so this is an upper bound. The defaults:

* :data:`DEFAULT_MAX_STEPS` = 10^10 for tlkit's vectorized rollouts (10^5 episodes of the
  paper's two agents, 10^7 budgeted agent-steps, take about 0.4 s: minutes at the limit);
* :data:`DEFAULT_MAX_ENV_STEPS` = 10^8 for a user's environment stepped in Python
  (``tlkit verify --env``: about 3.5·10^4 steps per second with 32 copies of FrozenLake, under
  an hour at the limit).

``tlkit verify --max-steps N`` (``Settings.max_steps``) raises either.

The induced chain of ``--exact`` (and ``--export-prism``) is budgeted in *bytes*: a chain of
``S`` states and ``T`` transitions holds at its peak about :func:`chain_bytes` =
``S × (CHAIN_BYTES_PER_STATE + 8 × agents) + T × CHAIN_BYTES_PER_TRANSITION`` bytes, and by default
may take :data:`DEFAULT_EXACT_MEMORY` (8 GiB, a third of a 24 GiB machine). Per state: its
64-bit key in the breadth-first layers and the state list (16), the hash index of large key spaces
(at most 64), the automaton state and flags (10), the row pointer (4), and bounded reachability's
breadth-first order, depths, join steps and queue (about 90) and its two iterates and the
initial vector (24): 208 bytes, plus the joint cells (8 per agent). Per transition: the matrix's
probability and column (12) and, while the rows are assembled, the layers' parts of both (12): 24
bytes (the check's probability codes and reverse edges, 5 bytes, come after the parts are freed).
So the default budget holds a 10^7-state chain of the two-agent grids with slip (15 transitions
per state: 2.3 + 3.6 GB), or about 3.7·10^7 states of a policy's single path.
Transitions are counted before each breadth-first layer is expanded (from the agents' own
branching), states as each chunk of a layer is added: a chain over the budget is refused before
it is allocated. ``Settings.max_states`` / ``Settings.max_transitions`` (``--max-states`` /
``--max-transitions``) set explicit counts instead; ``Settings.memory_budget`` sets the bytes.
"""

from __future__ import annotations

from typing import Any

from tlkit.errors import WorkBudgetError

__all__ = ["DEFAULT_MAX_STEPS", "DEFAULT_MAX_ENV_STEPS", "DEFAULT_EXACT_MEMORY", "CHAIN_BYTES_PER_STATE",
           "CHAIN_BYTES_PER_AGENT", "CHAIN_BYTES_PER_TRANSITION", "chain_bytes", "chain_limits", "episode_cap",
           "check_step_budget"]

#: Default memory the induced chain of the exact analysis may hold (bytes): 8 GiB.
DEFAULT_EXACT_MEMORY = 8 << 30
#: Bytes an induced chain holds per state at its peak, besides the joint cells (see the module text).
CHAIN_BYTES_PER_STATE = 208
#: Bytes per state and agent: the state's cell of that agent (int64).
CHAIN_BYTES_PER_AGENT = 8
#: Bytes an induced chain holds per transition at its peak.
CHAIN_BYTES_PER_TRANSITION = 24


def chain_bytes(states: int, transitions: int, agents: int) -> int:
    """The peak bytes of an induced chain of ``states`` states and ``transitions`` transitions."""
    return int(states) * (CHAIN_BYTES_PER_STATE + CHAIN_BYTES_PER_AGENT * int(agents)) \
        + int(transitions) * CHAIN_BYTES_PER_TRANSITION


def chain_limits(memory: int, agents: int = 1) -> tuple[int, int]:
    """The most states (each with at least one transition, its own loop or a move) and the most
    transitions a chain may have within ``memory`` bytes."""
    per_state = CHAIN_BYTES_PER_STATE + CHAIN_BYTES_PER_AGENT * int(agents)
    return int(memory) // (per_state + CHAIN_BYTES_PER_TRANSITION), int(memory) // CHAIN_BYTES_PER_TRANSITION

#: Default limit of simulated agent-steps of a run's rollouts (all seeds).
DEFAULT_MAX_STEPS = 10**10
#: Default limit of agent-steps in a user's environment (``--env``).
DEFAULT_MAX_ENV_STEPS = 10**8


def episode_cap(settings: Any) -> int:
    """The most episodes one policy may roll out: ``episodes``, or the SPRT's cap when a probability is requested."""
    if settings.min_probability is None:
        return int(settings.episodes)
    return int(settings.max_episodes or 10 * settings.episodes)


def check_step_budget(settings: Any, *, seeds: int, horizon: int, agents: int, env: bool = False) -> int:
    """The agent-steps the rollouts may simulate, or a :class:`WorkBudgetError` before any is.

    Args:
        settings: a :class:`verify.Settings` (``episodes``, ``min_probability``, ``max_episodes``,
            ``max_steps``: None means :data:`DEFAULT_MAX_STEPS`, or :data:`DEFAULT_MAX_ENV_STEPS` with ``env``).
        seeds: policies rolled out; horizon: moves per episode; agents: agents moving each step.
        env: a user's environment stepped in Python (the smaller default).

    Raises:
        WorkBudgetError: the bound exceeds the limit; the message gives the size, its factors and the options.
    """
    limit = settings.max_steps if settings.max_steps is not None else (DEFAULT_MAX_ENV_STEPS if env else
                                                                        DEFAULT_MAX_STEPS)
    episodes = episode_cap(settings)
    steps = episodes * int(seeds) * int(horizon) * int(agents)
    if steps <= limit:
        return steps
    if settings.min_probability is None:
        what = f"{episodes:,} episodes"
        lower = "lower --episodes (or raise --epsilon)"
    else:
        what = f"{episodes:,} episodes (the SPRT's cap, --max-episodes)"
        lower = "lower --max-episodes or --episodes"
    raise WorkBudgetError(
        f"verification would simulate up to {steps:.3g} agent-steps ({what} x {seeds} seed(s) x {horizon} moves x "
        f"{agents} agent(s)), over the limit of {limit:,}; {lower}, or raise the limit with --max-steps N "
        "(Settings.max_steps)")
