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

The induced chain of ``--exact`` has its own limits, in states and transitions
(:func:`verify.chain.induced_chain`), checked layer by layer before each expansion is allocated.
"""

from __future__ import annotations

from typing import Any

from tlkit.errors import WorkBudgetError

__all__ = ["DEFAULT_MAX_STEPS", "DEFAULT_MAX_ENV_STEPS", "episode_cap", "check_step_budget"]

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
