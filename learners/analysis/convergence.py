"""When each seed's greedy policy started to satisfy the spec (or be optimal) for good: the two rules.

The stable rule asks for more than "until the run ends": the checks must also succeed over a settled
window at the end of the run, the last :func:`settled_window` episodes (``max(200, 5%)`` of the
episodes planned). A seed whose greedy policy fails a check within that window has not settled and
counts as never converged (censored), however late its last failure.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from learners.model.settings import MIN_SETTLED_WINDOW, SETTLED_SHARE, settled_window

__all__ = ["stable_from", "first_run_of", "run_metrics", "settled_window", "DEFAULT_CONVERGENCE_K", "RULES",
           "MIN_SETTLED_WINDOW", "SETTLED_SHARE"]

def stable_from(flags: np.ndarray, window: int = 1) -> list[int | None]:
    """Per row of ``flags (S, E)``: the first index from which every later entry is True, provided at least the
    last ``window`` entries are (None if not: never converged, or not settled).

    Example:
        >>> stable_from(np.array([[False, True, True], [True, False, True], [True, True, False]]))
        [1, 2, None]
        >>> stable_from(np.array([[False, True, True], [True, False, True], [True, True, True]]), window=2)
        [1, None, 0]
    """
    flags = np.asarray(flags, dtype=bool)
    window = int(window)
    if window < 1:
        raise ValueError(f"window must be >= 1, found {window}")
    if flags.shape[1] < window:
        return [None] * flags.shape[0]
    last_bad = np.where(~flags, np.arange(flags.shape[1]), -1).max(axis=1)
    return [None if b >= flags.shape[1] - window else int(b + 1) for b in last_bad]


def first_run_of(flags: np.ndarray, k: int) -> list[int | None]:
    """Per row of ``flags (S, E)``: the first index starting ``k`` consecutive True entries (None if none).

    A run must fit: a row whose last ``k`` entries are not all True and that has no earlier such
    run gives None, however short the training.

    Example:
        >>> first_run_of(np.array([[True, False, True, True], [True, True, False, False]]), 2)
        [2, 0]
    """
    flags = np.asarray(flags, dtype=bool)
    k = int(k)
    if k < 1:
        raise ValueError(f"k must be >= 1, found {k}")
    if flags.shape[1] < k:
        return [None] * flags.shape[0]
    counts = np.zeros((flags.shape[0], flags.shape[1] + 1), dtype=np.int64)
    np.cumsum(flags, axis=1, out=counts[:, 1:])
    full = (counts[:, k:] - counts[:, :-k]) == k  # full[s, e]: entries e .. e+k-1 all True
    hit = full.any(axis=1)
    first = full.argmax(axis=1)
    return [int(f) if h else None for f, h in zip(first, hit, strict=True)]


#: Consecutive successful greedy checks of the K-rule (:func:`run_metrics`).
DEFAULT_CONVERGENCE_K = 20
#: The two convergence rules: the key suffix in a run's metrics and what it means.
RULES = {"": "stable to the end (every later greedy check succeeds, the last max(200, 5%) episodes included)",
         "_k": "first of K consecutive successful greedy checks"}


def run_metrics(result, optimal: int | None, k: int = DEFAULT_CONVERGENCE_K) -> dict[str, Any]:
    """Per seed: the greedy makespan of the returned tables (``final_makespan``: the last episode's, or under
    ``keep = "best"`` the best's), and episodes / env steps to satisfaction and optimality under both rules.

    The greedy policy is checked after every episode (:class:`~learners.TrainingResult` ``greedy_makespan``).
    Keys ``episodes_to_X`` / ``steps_to_X`` (X = ``satisfy``, ``optimal``) use the stable rule: the
    first episode from which every later check succeeds, which must include the settled window (the
    last :func:`settled_window` of the episodes planned, ``settled_window`` in the result; a seed
    trained for fewer episodes than the window, or failing within it, gets None; when every seed stopped,
    each one's later checks are its last, since its tables no longer change: :func:`_frozen_to_the_end`). Keys ``episodes_to_X_k`` / ``steps_to_X_k``
    use the K-rule: the first episode of K (``convergence_k``) consecutive successful checks.
    Episodes are counted 1-based (the number of training episodes after which the check ran);
    steps are that seed's environment steps up to and including that episode. None: never (within
    the episodes trained); with ``optimal`` None every optimality entry is None.
    """
    frozen = _frozen_to_the_end(result)
    greedy = frozen.greedy_makespan
    cumulative = np.cumsum(frozen.episode_steps, axis=1)
    n = len(result.seeds)

    def at(starts: list[int | None]) -> tuple[list, list]:
        episodes = [None if e is None else e + 1 for e in starts]
        steps = [None if e is None else int(cumulative[s, e]) for s, e in enumerate(starts)]
        return episodes, steps

    window = settled_window(result.episodes_planned)
    final = result.final_makespan  # the returned tables' (keep = "best" may return an earlier episode's)
    out: dict[str, Any] = {"greedy_makespan": [None if greedy.shape[1] == 0 or final[s] < 0 else int(final[s])
                                               for s in range(n)],
                           "convergence_k": int(k), "settled_window": window}
    checks = {"satisfy": greedy >= 0, "optimal": None if optimal is None else greedy == optimal}
    for what, flags in checks.items():
        for suffix, rule in (("", lambda f: stable_from(f, window)), ("_k", lambda f: first_run_of(f, k))):
            episodes, steps = at(rule(flags)) if flags is not None else ([None] * n, [None] * n)
            out[f"episodes_to_{what}{suffix}"], out[f"steps_to_{what}{suffix}"] = episodes, steps
    return out


def _frozen_to_the_end(result):
    """``result`` with its histories continued to the episodes planned when every seed stopped
    (``stopped_after``; the history then ends where the last one stopped, :meth:`TrainingResult.extended`): a
    stopped seed trains no more, so its later checks would all be its last one, as in a run that trained every
    episode on tables that can no longer change. Otherwise (a seed still training, or an interrupted run) as it
    is."""
    stopped = getattr(result, "stopped_after", ())
    if not stopped or any(e is None for e in stopped):
        return result
    return result.extended(result.episodes_planned)
