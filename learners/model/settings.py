"""A scenario's settings: what a site proposition means on the grid (``[grid] threshold, metric``), the
reward design (``[reward]``) and the learning hyper-parameters (``[learning]``).

A site proposition's robustness is part of the model (what verify checks), not of the reward: it
lives in :class:`SiteRobustness`. Files written before it moved give it in ``[reward]``
(``threshold``, ``metric``), which is still read, with the same result (:func:`parse_site_robustness`).

All are frozen dataclasses that validate themselves on construction, so a value built in code
(``Hyperparameters(alpha=7)``) is refused exactly as the same value in a scenario file is; the
error names the field.

Exploration schedules (``[learning] epsilon = {...}``), episode ``k`` counted from 0:

* ``constant``: ``eps_k = start`` (keys: ``start``);
* ``linear``: ``eps_k = start + (end - start) min(k / decay_episodes, 1)`` (keys: ``start``, ``end``,
  ``decay_episodes``);
* ``exponential``: ``eps_k = max(end, start rate^k)``, a per-episode rate (keys: ``start``, ``end``,
  ``rate``).

Each schedule takes exactly its keys: a missing one or one of another schedule is an error naming it.
A linear or exponential schedule may also start again every ``restart_episodes`` episodes (warm restarts:
``k`` above counts from the last restart), at most ``restarts`` times if given, so that a seed that has not
settled when its exploration ends explores again; a seed that has, stops before the restart under ``stop =
"converged"``, ``tlkit train``'s default. No restart starts within the last ``restart_episodes`` episodes of
the run: the last fall is whole, and its end holds to the end of the run, however many episodes it has.
The learning rate takes the same schedules (``[learning] alpha = {schedule = "linear", start = 0.15, end =
0.0, decay_episodes = 700}``, ``alpha_k`` in place of ``eps_k``); a number is a constant rate, as in
Algorithm 1 (the learning-rate decay of stochastic approximation: a falling rate lets estimates settle).

Update rules (``[learning] update``), for a table entry holding ``Q`` and a step's TD target ``y``
(``delta = y - Q``); the others are remedies for the miscoordination of independent learners in
cooperative games, and apply to either learner:

* ``plain`` (the default): ``Q += alpha delta``, Algorithm 1 and eq. 4.13 as written;
* ``hysteretic`` (Matignon, Laurent & Le Fort-Piat 2007): ``alpha_negative`` in place of ``alpha`` when
  ``delta < 0`` (key ``alpha_negative``, in (0, alpha]; default ``alpha / 10``; never above the episode's
  learning rate when ``alpha`` has a schedule);
* ``lenient`` (Wei & Luke 2016): a negative ``delta`` is ignored with probability
  ``1 - exp(-leniency T)``, where the entry's temperature ``T`` starts at 1 and is multiplied by
  ``leniency_decay`` after each of its updates (keys ``leniency`` > 0, default 5, and ``leniency_decay``
  in (0, 1), default 0.995): early on an agent forgives its partners' exploration, later it does not;
* ``optimistic`` (distributed Q-learning, Lauer & Riedmiller 2000): ``Q = max(Q, y)``; the tables start
  below every return (``-inf``), so ``q_init`` does not apply; for deterministic moves only.

A key of a rule other than the one chosen is an error naming it, as for the epsilon schedules.

Joint exploration (``[learning] exploration``), how the semi-decentralized learner's agents share the
schedule's ``eps_k`` (the centralized learner has one chooser of the joint action and always uses ``eps_k``):

* ``joint`` (the default, Algorithm 1 as written): every agent explores with ``eps_k``;
* ``turns``: the agents explore in turns of ``turn_episodes`` episodes (key ``turn_episodes``, an integer
  >= 1, default 50): in episode ``k`` agent ``(k // turn_episodes) mod n`` explores with ``eps_k`` and the
  others act greedily (epsilon 0), so each agent explores against partners that do not, and a better
  response of one agent to the others' current plan can be found and kept.

Returns (``[learning] trace_decay``, the lambda of the lambda-return, in [0, 1]; either learner):

* ``0`` (the default, Algorithm 1 and eq. 4.13 as written): each step's entry is updated at once toward the
  one-step target ``r + gamma max_a Q(s', q', a)``;
* ``> 0``: an episode's own steps are updated at its end, last step first, toward their lambda-returns
  ``G_t = r_t + gamma ((1 - lambda) max_a Q(s_{t+1}, q_{t+1}, a) + lambda G_{t+1})`` (``G_t = r_t`` at a
  terminal step, the one-step target at a truncated last step); ``1`` is the Monte Carlo return of the
  episode. The offline lambda-return algorithm (Sutton & Barto 2018, section 12.1); the returns are those of
  the actions taken, exploratory ones included, as Sarsa(lambda)'s, which finds good memoryless policies
  where states are aliased (Loch & Singh 1998): a semi agent's state (own cell, automaton state) does not
  hold its partners' cells, and one-step targets bootstrap from values estimated while they explored.
  CRM's counterfactual updates stay one-step and are made during the episode.

The tables returned (``[learning] keep``; either learner): ``last`` (the default, Algorithm 1 as written) returns
each seed's tables after its last episode; ``best`` returns those of the shortest satisfying greedy makespan the
check after each episode found (the first episode that found it; the last tables where they are as short). The
check rolls the greedy policy out on nominal moves, so on slipping moves ``best`` picks by the nominal makespan.
Training is the same either way; ``best`` keeps a second copy of each seed's tables.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from learners.model.tomlcheck import Table, check_keys, choice, flag, integer, number
from tlkit.errors import BudgetExceededError, ScenarioError
from tlkit.units import format_bytes, parse_bytes

__all__ = ["MAX_STEPS", "history_bytes", "check_steps", "check_seed_count", "SiteRobustness", "RewardSettings", "Hyperparameters", "parse_site_robustness", "parse_reward",
           "parse_learning", "DEFAULTS", "TLKIT_REWARD", "TLKIT_LEARNING", "TLKIT_NEVER_SLIPS", "METRICS", "REWARD_MODES", "SHAPINGS", "SCHEDULES", "RESTART_KEYS", "UPDATES", "EXPLORATIONS", "STOPS",
           "settled_window", "KEEPS", "MIN_SETTLED_WINDOW", "SETTLED_SHARE", "DEFAULT_MEMORY_BUDGET", "ALGOS"]

#: Distance metrics between a cell and a site: grid (L1), straight line (L2), king moves (L-inf), and the
#: shortest path around obstacles.
METRICS = ("manhattan", "euclidean", "chebyshev", "geodesic")
#: Reward designs, the one list every reader takes (``[reward] mode``, ``tlkit train --reward``, the wrappers'
#: ``reward=``): ``dense``, the robustness of the progress guard at the new step; ``sparse``, the drop in the
#: automaton's level (distance to acceptance) on an advance to a non-trap state; ``indicator``, 1 on such an
#: advance (:mod:`learners.spec.rewards` gives the equations).
REWARD_MODES = ("dense", "sparse", "indicator")
#: Shaping terms: ``none``, or ``automaton``: potential-based shaping ``gamma Phi(q') - Phi(q)``, ``Phi = -level``.
SHAPINGS = ("none", "automaton")
#: Exploration schedules and the keys of ``[learning] epsilon`` each one takes.
SCHEDULES = {"constant": ("start",), "linear": ("start", "end", "decay_episodes"),
             "exponential": ("start", "end", "rate")}
#: The keys a linear or exponential schedule may add: the period of its restarts, in episodes, and (with it) how
#: many restarts at most (without it, as many as the run holds).
RESTART_KEYS = ("restart_episodes", "restarts")
#: Update rules of a table entry (module docstring) and the keys each one takes.
UPDATES = {"plain": (), "hysteretic": ("alpha_negative",), "lenient": ("leniency", "leniency_decay"),
           "optimistic": ()}
#: When a seed's training stops (:attr:`Hyperparameters.stop`).
STOPS = ("auto", "never", "converged")
#: Which of a seed's greedy policies its training returns (:attr:`Hyperparameters.keep`).
KEEPS = ("last", "best")
#: The settled window of the stable rule: at least this many episodes ...
MIN_SETTLED_WINDOW = 200
#: ... or this share of the episodes planned, whichever is more.
SETTLED_SHARE = 0.05


def settled_window(episodes: int) -> int:
    """Episodes at the end of a run of ``episodes`` (planned) over which the stable rule's checks must all succeed.

    Example:
        >>> settled_window(2000), settled_window(6000), settled_window(100)
        (200, 300, 200)
    """
    return max(MIN_SETTLED_WINDOW, math.ceil(SETTLED_SHARE * int(episodes)))


#: Joint exploration modes of the semi-decentralized learner (module docstring) and the keys each one takes.
EXPLORATIONS = {"joint": (), "turns": ("turn_episodes",)}
#: Episodes of one agent's turn when ``turn_episodes`` is not given.
DEFAULT_TURN_EPISODES = 50
#: Default memory budget of one training call's Q-tables (all seeds together): 1 GiB.
DEFAULT_MEMORY_BUDGET = 1 << 30


#: The most environment steps a training call may take in the worst case (seeds x episodes x horizon):
#: about 6 hours at the kernels' 5e7 steps per second, and far above any run of the paper (100 x 6,000 x 50).
MAX_STEPS = 10**12


def history_bytes(n_seeds: int, episodes: int, curves: int) -> int:
    """Bytes of the per-episode arrays of a training call (exact, even when too large to allocate).

    Per seed and episode: the reward of each of ``curves`` curves (float64), the environment steps and
    the greedy makespan (int64 each); per episode and curve: its epsilon (float64).

    Example:
        >>> history_bytes(20, 2000, 2)
        1312000
    """
    return int(n_seeds) * int(episodes) * (8 * int(curves) + 16) + 8 * int(episodes) * int(curves)


def check_steps(n_seeds: int, episodes: int, horizon: int, who: str = "training") -> None:
    """Raise :class:`BudgetExceededError` if ``n_seeds`` x ``episodes`` x ``horizon`` (the worst-case
    environment steps of a training call) exceeds the time budget :data:`MAX_STEPS`."""
    worst = int(n_seeds) * int(episodes) * int(horizon)
    if worst > MAX_STEPS:
        raise BudgetExceededError(
            f"{who} of {n_seeds:,} seed(s) x {episodes:,} episodes x a horizon of {horizon:,} steps may take "
            f"{worst:,} environment steps, over the time budget of {MAX_STEPS:,} (hours of computation); use "
            f"fewer seeds or episodes, or a smaller learning.horizon")


def check_seed_count(n_seeds: int, learning: Hyperparameters, episodes: int | None = None, *,
                     steps: bool = True) -> None:
    """Refuse a count of seeds no training under ``learning`` could afford, from the numbers alone: before
    a seed is listed or anything allocated.

    The worst-case steps of ``episodes`` (default: the settings') must be within :data:`MAX_STEPS`
    (:func:`check_steps`; not with ``steps=False``) and the smallest per-episode history (one reward
    curve, :func:`history_bytes`) within ``learning.memory_budget``. The learner checks the rest (its
    tables, its curves) once the model is built. A scenario file's count is checked for its memory over
    one episode only: ``--seeds`` and ``--episodes`` may lower both before training.

    Example:
        >>> check_seed_count(10**9, Hyperparameters(), episodes=1)
        Traceback (most recent call last):
        ...
        tlkit.errors.BudgetExceededError: 1,000,000,000 seeds x 1 episode(s) keep a per-episode history of at least \
24,000,000,008 bytes (22.4 GiB: 24 per seed and episode), over the memory budget of 1,073,741,824 bytes (1.0 GiB); \
use fewer seeds, or a larger learning.memory_budget
    """
    n = int(n_seeds)
    n_episodes = int(learning.episodes if episodes is None else episodes)
    if steps:
        check_steps(n, n_episodes, learning.horizon)
    least = history_bytes(n, n_episodes, 1)
    budget = learning.memory_budget
    if least > budget:
        raise BudgetExceededError(
            f"{n:,} seeds x {n_episodes:,} episode(s) keep a per-episode history of at least {least:,} bytes "
            f"({format_bytes(least)}: 24 per seed and episode), over the memory budget of {budget:,} bytes "
            f"({format_bytes(budget)}); use fewer seeds{' or episodes' if n_episodes > 1 else ''}, or a larger "
            f"learning.memory_budget")


def _check(ok: bool, name: str, expected: str, value: Any) -> None:
    if not ok:
        raise ScenarioError(f"{name}: must be {expected}, found {value!r}")


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _whole(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


@dataclass(frozen=True, slots=True)
class SiteRobustness:
    """What a site proposition means on a grid: its robustness at a cell is ``threshold - distance`` to the
    site (paper Problem 5), so it holds (robustness > 0) exactly on the site when ``threshold`` is in (0, 1].

    A setting of the model (``[grid] threshold, metric``): the labels verify checks and the learners
    read. The reward reads it only through ``rho_max``'s default (:attr:`RewardSettings.rho_max`).

    Attributes:
        threshold: ``c`` in ``c - distance``; in (0, 1].
        metric: distance from a cell to a site (one of :data:`METRICS`).

    Raises:
        ScenarioError: a field out of range, naming it.
    """

    threshold: float = 0.5
    metric: str = "manhattan"

    def __post_init__(self) -> None:
        _check(_finite(self.threshold) and 0 < self.threshold <= 1, "threshold", "a number in (0, 1]",
               self.threshold)
        _check(self.metric in METRICS, "metric", f"one of {', '.join(METRICS)}", self.metric)

    def to_dict(self) -> dict[str, Any]:
        """The fields that differ from the defaults (a file without them, or one written before they moved to
        ``[grid]`` that gives them in ``[reward]``, reads back the same)."""
        default = asdict(SiteRobustness())
        return {k: v for k, v in asdict(self).items() if v != default[k]}


@dataclass(frozen=True, slots=True)
class RewardSettings:
    """The reward design of a scenario (paper eqs. 3.10, 3.11, 4.14; :mod:`learners.spec.rewards`).

    Attributes:
        mode: ``dense``: robustness of the progress guard ``D_phi^q`` at the new joint state;
            ``sparse``: the drop in the automaton's level (distance to acceptance) when it advances to a
            non-trap state, else 0; ``indicator``: 1 when it advances to a non-trap state, however many
            levels (one of :data:`REWARD_MODES`).
        rho_max: robustness of ``true`` in a guard; None means the site threshold ``c``
            (:class:`SiteRobustness`; the largest value a site proposition can reach, 0.5 in a scenario
            without a grid), which keeps a ``true`` guard's reward on the scale of a site visit.
        step_cost: ``c`` >= 0 subtracted from the global reward on every step (and ``c gamma / (1 - gamma)``
            more on the step into the trap, the cost of staying there; :mod:`learners.spec.rewards`).
        shaping: ``none``, or ``automaton``: add ``gamma Phi(q') - Phi(q)`` with ``Phi = -V`` (Ng et al. 1999);
            ``gamma`` is the learner's discount (:attr:`Hyperparameters.gamma`).

    Raises:
        ScenarioError: a field out of range, naming it.
    """

    mode: str = "dense"
    rho_max: float | None = None
    step_cost: float = 0.0
    shaping: str = "none"

    def __post_init__(self) -> None:
        _check(_finite(self.step_cost) and self.step_cost >= 0, "step_cost", "a number >= 0", self.step_cost)
        _check(self.shaping in SHAPINGS, "shaping", f"one of {', '.join(SHAPINGS)}", self.shaping)
        _check(self.mode in REWARD_MODES, "mode", f"one of {', '.join(REWARD_MODES)}", self.mode)
        _check(self.rho_max is None or (_finite(self.rho_max) and self.rho_max > 0), "rho_max",
               "None or a finite number > 0", self.rho_max)

    def true_robustness(self, sites: SiteRobustness) -> float:
        """``rho_max``, or when None the site threshold of ``sites``."""
        return sites.threshold if self.rho_max is None else self.rho_max

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        for key, default in (("rho_max", None), ("step_cost", 0.0), ("shaping", "none")):
            if out[key] == default:
                del out[key]
        return out

    def name(self) -> str:
        """``sparse``, ``sparse + step 0.05``, ``sparse + automaton shaping``: the design in a few words."""
        parts = [self.mode]
        if self.step_cost:
            parts.append(f"step {self.step_cost:g}")
        if self.shaping != "none":
            parts.append(f"{self.shaping} shaping")
        return " + ".join(parts)


@dataclass(frozen=True, slots=True)
class Hyperparameters:
    """Tabular Q-learning settings (paper eqs. 4.13, 4.17; Algorithm 1's inputs).

    Attributes:
        alpha: learning rate in (0, 1]; with a schedule, its start (episode 0).
        gamma: discount factor in (0, 1).
        episodes: training episodes ``n_E``.
        horizon: step cap of an episode ``n_s`` (an episode is truncated there, not terminated).
        epsilon_schedule: ``constant``, ``linear`` or ``exponential`` (module docstring).
        epsilon_start: exploration rate of episode 0, in [0, 1].
        epsilon_end: the floor (linear: the value reached after ``epsilon_decay_episodes``); None for constant.
        epsilon_decay_episodes: linear only: episodes from start to end.
        epsilon_rate: exponential only: per-episode factor in (0, 1].
        epsilon_restart_episodes, epsilon_restarts: linear or exponential only, optional (None): the schedule
            starts again every ``epsilon_restart_episodes`` episodes, at most ``epsilon_restarts`` times, never
            within the last ``epsilon_restart_episodes`` of the run (:func:`schedule_values`); integers >= 1.
        q_init: initial value of every table entry.
        q_init_noise: if > 0, add uniform noise in [0, q_init_noise) drawn from the run's seed
            (Algorithm 1, line 2: "randomly initialized").
        memory_budget: largest total size in bytes of the Q-tables of one training call.
        crm: counterfactual updates across automaton states (Toro Icarte et al., JAIR 2022): each
            step's experience also updates the table at every other non-terminal automaton state,
            with that state's reward and next automaton state.
        update: the update rule of a table entry (one of :data:`UPDATES`, module docstring); ``plain``
            is Algorithm 1 as written.
        alpha_negative: hysteretic only: the learning rate of negative TD errors, in (0, alpha]
            (None: ``alpha / 10``).
        leniency: lenient only: ``K`` in the leniency ``1 - exp(-K T)``, > 0 (None: 5).
        leniency_decay: lenient only: per-update factor of an entry's temperature, in (0, 1) (None: 0.995).
        stop: when a seed stops (one of :data:`STOPS`): ``never`` trains every episode; ``converged`` stops a
            seed once its greedy policy has been optimal (the optimum known), else satisfying with the same
            makespan, for the settled window (:func:`learners.analysis.convergence.settled_window`) in a row,
            or once no later episode learns (a schedule of ``alpha`` at 0: :meth:`learning_until`);
            ``auto``, the default: ``tlkit train`` stops at convergence (``--full`` trains every episode), the
            library's ``train`` calls train every episode unless told otherwise.
        exploration: how the semi learner's agents share ``eps_k`` (one of :data:`EXPLORATIONS`, module
            docstring); ``joint`` is Algorithm 1 as written.
        turn_episodes: ``turns`` only: episodes of one agent's turn, an integer >= 1 (None: 50).
        trace_decay: the lambda of the lambda-returns, in [0, 1] (module docstring); 0, the default, is the
            one-step update of Algorithm 1 and eq. 4.13.
        alpha_schedule: ``constant`` (the default: ``alpha`` throughout, Algorithm 1 as written), ``linear`` or
            ``exponential``: the learning rate of episode ``k`` follows the schedule from ``alpha``, as epsilon's
            does (module docstring; :meth:`alphas`), e.g. falling to 0 so that a policy stops drifting with its
            partners' exploration.
        alpha_end, alpha_decay_episodes, alpha_rate: the schedule's keys, in [0, 1], >= 1 and (0, 1], each
            given exactly when its schedule takes it.
        alpha_restart_episodes, alpha_restarts: restarts of alpha's schedule, as epsilon's.
        keep: which tables a seed's training returns (one of :data:`KEEPS`): ``last``, the default, those
            after its last episode (Algorithm 1 as written); ``best``, those of the shortest satisfying greedy
            makespan the checks after each episode found, its first episode (the last tables where they are
            as short). Learning is the same either way: only the tables returned differ.

    Raises:
        ScenarioError: a field out of range, or an epsilon field the schedule does not take or misses.
    """

    alpha: float = 0.1
    gamma: float = 0.95
    episodes: int = 2000
    horizon: int = 50
    epsilon_schedule: str = "exponential"
    epsilon_start: float = 1.0
    epsilon_end: float | None = 0.05
    epsilon_decay_episodes: int | None = None
    epsilon_rate: float | None = 0.999
    epsilon_restart_episodes: int | None = None
    epsilon_restarts: int | None = None
    q_init: float = 0.0
    q_init_noise: float = 0.0
    memory_budget: int = DEFAULT_MEMORY_BUDGET
    crm: bool = False
    update: str = "plain"
    alpha_negative: float | None = None
    leniency: float | None = None
    leniency_decay: float | None = None
    stop: str = "auto"
    exploration: str = "joint"
    turn_episodes: int | None = None
    trace_decay: float = 0.0
    keep: str = "last"
    alpha_schedule: str = "constant"
    alpha_end: float | None = None
    alpha_decay_episodes: int | None = None
    alpha_rate: float | None = None
    alpha_restart_episodes: int | None = None
    alpha_restarts: int | None = None

    def __post_init__(self) -> None:
        _check(isinstance(self.crm, bool), "crm", "true or false", self.crm)
        _check(_finite(self.alpha) and 0 < self.alpha <= 1, "alpha", "a number in (0, 1]", self.alpha)
        _check(_finite(self.gamma) and 0 < self.gamma < 1, "gamma", "a number in (0, 1)", self.gamma)
        _check(_whole(self.episodes) and self.episodes >= 1, "episodes", "an integer >= 1", self.episodes)
        _check(_whole(self.horizon) and self.horizon >= 1, "horizon", "an integer >= 1", self.horizon)
        _check(_finite(self.q_init), "q_init", "a finite number", self.q_init)
        _check(_finite(self.q_init_noise) and self.q_init_noise >= 0, "q_init_noise", "a number >= 0",
               self.q_init_noise)
        _check(_whole(self.memory_budget) and self.memory_budget > 0, "memory_budget", "an integer > 0 (bytes)",
               self.memory_budget)
        self._check_schedule("epsilon")
        self._check_schedule("alpha")
        self._check_update()
        _check(self.stop in STOPS, "stop", f"one of {', '.join(STOPS)}", self.stop)
        _check(self.exploration in EXPLORATIONS, "exploration", f"one of {', '.join(EXPLORATIONS)}", self.exploration)
        if self.turn_episodes is not None:
            if self.exploration != "turns":
                raise ScenarioError(f"turn_episodes: the {self.exploration} exploration does not take it, found "
                                    f"{self.turn_episodes!r} (it belongs to the turns exploration)")
            _check(_whole(self.turn_episodes) and self.turn_episodes >= 1, "turn_episodes", "an integer >= 1",
                   self.turn_episodes)
        _check(_finite(self.trace_decay) and 0 <= self.trace_decay <= 1, "trace_decay", "a number in [0, 1]",
               self.trace_decay)
        _check(self.keep in KEEPS, "keep", f"one of {', '.join(KEEPS)}", self.keep)

    def _check_update(self) -> None:
        rule = self.update
        _check(rule in UPDATES, "update", f"one of {', '.join(UPDATES)}", rule)
        for key in ("alpha_negative", "leniency", "leniency_decay"):
            value = getattr(self, key)
            if value is not None and key not in UPDATES[rule]:
                raise ScenarioError(f"{key}: the {rule} update does not take it, found {value!r} "
                                    f"(it belongs to the {next(r for r, keys in UPDATES.items() if key in keys)} "
                                    f"update)")
        if self.alpha_negative is not None:
            _check(_finite(self.alpha_negative) and 0 < self.alpha_negative <= self.alpha, "alpha_negative",
                   f"a number in (0, alpha = {self.alpha:g}]", self.alpha_negative)
        if self.leniency is not None:
            _check(_finite(self.leniency) and self.leniency > 0, "leniency", "a number > 0", self.leniency)
        if self.leniency_decay is not None:
            _check(_finite(self.leniency_decay) and 0 < self.leniency_decay < 1, "leniency_decay",
                   "a number in (0, 1)", self.leniency_decay)
        if rule == "optimistic" and (self.q_init != 0 or self.q_init_noise != 0):
            raise ScenarioError(f"q_init: the optimistic update starts every entry below every return (-inf), "
                                f"so it takes no q_init or q_init_noise, found q_init {self.q_init!r}, "
                                f"q_init_noise {self.q_init_noise!r}")

    def update_parameters(self) -> dict[str, Any]:
        """The update rule and its parameters with their defaults filled in (the kernels' arguments)."""
        return {"update": self.update,
                "alpha_negative": (self.alpha / 10 if self.alpha_negative is None else self.alpha_negative)
                if self.update == "hysteretic" else 0.0,
                "leniency": (5.0 if self.leniency is None else self.leniency) if self.update == "lenient" else 0.0,
                "leniency_decay": (0.995 if self.leniency_decay is None else self.leniency_decay)
                if self.update == "lenient" else 1.0}

    def _check_schedule(self, name: str) -> None:
        """The fields of schedule ``name`` (``epsilon`` or ``alpha``): each key its schedule takes, none other."""
        schedule = getattr(self, f"{name}_schedule")
        _check(schedule in SCHEDULES, f"{name}_schedule", f"one of {', '.join(SCHEDULES)}", schedule)
        if name == "epsilon":
            _check(_finite(self.epsilon_start) and 0 <= self.epsilon_start <= 1, "epsilon_start",
                   "a number in [0, 1]", self.epsilon_start)
        values = {key: getattr(self, f"{name}_{key}") for key in ("end", "decay_episodes", "rate")}
        for key, value in values.items():
            wanted = key in SCHEDULES[schedule]
            if wanted and value is None:
                raise ScenarioError(f"{name}_{key}: the {schedule} schedule needs it, found None")
            if not wanted and value is not None:
                raise ScenarioError(f"{name}_{key}: the {schedule} schedule does not take it, found {value!r} "
                                    f"(its keys: {', '.join(SCHEDULES[schedule])})")
        if values["end"] is not None:
            _check(_finite(values["end"]) and 0 <= values["end"] <= 1, f"{name}_end", "a number in [0, 1]",
                   values["end"])
        if values["decay_episodes"] is not None:
            _check(_whole(values["decay_episodes"]) and values["decay_episodes"] >= 1, f"{name}_decay_episodes",
                   "an integer >= 1", values["decay_episodes"])
        if values["rate"] is not None:
            _check(_finite(values["rate"]) and 0 < values["rate"] <= 1, f"{name}_rate", "a number in (0, 1]",
                   values["rate"])
        for key in RESTART_KEYS:
            value = getattr(self, f"{name}_{key}")
            if value is None:
                continue
            if schedule == "constant":
                raise ScenarioError(f"{name}_{key}: the constant schedule does not take it, found {value!r} "
                                    f"(its keys: {', '.join(SCHEDULES[schedule])})")
            _check(_whole(value) and value >= 1, f"{name}_{key}", "an integer >= 1", value)
        if getattr(self, f"{name}_restarts") is not None and getattr(self, f"{name}_restart_episodes") is None:
            raise ScenarioError(f"{name}_restarts: counts restarts, so it needs {name}_restart_episodes, found None")

    def epsilons(self, episodes: int | None = None) -> np.ndarray:
        """Exploration rate of each episode, shape ``(episodes,)``.

        Example:
            >>> Hyperparameters(epsilon_schedule="linear", epsilon_start=1.0, epsilon_end=0.0,
            ...                 epsilon_decay_episodes=4, epsilon_rate=None).epsilons(6).tolist()
            [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
            >>> Hyperparameters(epsilon_start=1.0, epsilon_end=0.2, epsilon_rate=0.5).epsilons(4).tolist()
            [1.0, 0.5, 0.25, 0.2]
        """
        return schedule_values(self.epsilon_schedule, self.epsilon_start, self.epsilon_end,
                               self.epsilon_decay_episodes, self.epsilon_rate,
                               self.episodes if episodes is None else int(episodes), self.epsilon_restart_episodes,
                               self.epsilon_restarts)

    def alphas(self, episodes: int | None = None) -> np.ndarray:
        """Learning rate of each episode, shape ``(episodes,)``: ``alpha`` throughout, or its schedule's
        values (the schedules of epsilon, from ``alpha``).

        Example:
            >>> Hyperparameters(alpha=0.2, alpha_schedule="linear", alpha_end=0.0,
            ...                 alpha_decay_episodes=4).alphas(6).round(3).tolist()
            [0.2, 0.15, 0.1, 0.05, 0.0, 0.0]
        """
        return schedule_values(self.alpha_schedule, self.alpha, self.alpha_end, self.alpha_decay_episodes,
                               self.alpha_rate, self.episodes if episodes is None else int(episodes),
                               self.alpha_restart_episodes, self.alpha_restarts)

    def learning_until(self, episodes: int | None = None) -> int:
        """The first episode from which no episode learns (every later learning rate 0): from there a seed's
        tables are final. -1 if the last episode learns, and always under the optimistic update, which takes
        no learning rate.

        Example:
            >>> Hyperparameters(alpha=0.2, alpha_schedule="linear", alpha_end=0.0, alpha_decay_episodes=4,
            ...                 episodes=10).learning_until()
            4
            >>> Hyperparameters().learning_until()
            -1
        """
        alphas = self.alphas(episodes)
        learning = np.flatnonzero(alphas > 0)
        if self.update == "optimistic" or not learning.size or learning[-1] == alphas.size - 1:
            return -1
        return int(learning[-1]) + 1

    def command_stop(self, full: bool = False) -> str:
        """The stop rule ``tlkit train`` uses (and the benchmarks that measure what it does): ``never`` with
        ``--full`` (``full``) or ``stop = "never"``, else ``converged`` (``auto`` included).

        Example:
            >>> Hyperparameters().command_stop(), Hyperparameters().command_stop(full=True)
            ('converged', 'never')
        """
        return "never" if full or self.stop == "never" else "converged"

    def agent_epsilons(self, n_agents: int, episodes: int | None = None) -> np.ndarray:
        """Each agent's exploration rate in each episode, shape ``(episodes, n_agents)``: the schedule's
        ``eps_k`` shared as :attr:`exploration` says (module docstring).

        Example:
            >>> Hyperparameters(epsilon_schedule="constant", epsilon_end=None, epsilon_rate=None, epsilon_start=0.5,
            ...                 exploration="turns", turn_episodes=2).agent_epsilons(2, 5).tolist()
            [[0.5, 0.0], [0.5, 0.0], [0.0, 0.5], [0.0, 0.5], [0.5, 0.0]]
        """
        eps = self.epsilons(episodes)
        out = np.repeat(eps[:, None], int(n_agents), axis=1)
        if self.exploration == "turns":
            block = DEFAULT_TURN_EPISODES if self.turn_episodes is None else self.turn_episodes
            explorer = (np.arange(eps.size) // block) % int(n_agents)
            out[np.arange(int(n_agents))[None, :] != explorer[:, None]] = 0.0
        return out

    def epsilon_text(self) -> str:
        """The schedule as its equation with the values filled in.

        Example:
            >>> Hyperparameters(epsilon_start=1.0, epsilon_end=0.0, epsilon_rate=0.99).epsilon_text()
            'exponential: eps_k = max(0, 1 * 0.99^k)'
        """
        return schedule_text("eps_k", self.epsilon_schedule, self.epsilon_start, self.epsilon_end,
                             self.epsilon_decay_episodes, self.epsilon_rate, self.epsilon_restart_episodes,
                             self.epsilon_restarts)

    def alpha_text(self) -> str:
        """The learning rate's schedule as its equation (:meth:`epsilon_text`'s form).

        Example:
            >>> Hyperparameters(alpha=0.15, alpha_schedule="linear", alpha_end=0.0, alpha_decay_episodes=700).alpha_text()
            'linear: alpha_k = 0.15 + (0 - 0.15) min(k / 700, 1)'
        """
        return schedule_text("alpha_k", self.alpha_schedule, self.alpha, self.alpha_end, self.alpha_decay_episodes,
                             self.alpha_rate, self.alpha_restart_episodes, self.alpha_restarts)

    def to_dict(self) -> dict[str, Any]:
        """The settings in the TOML file's structure (``epsilon`` a table of the schedule's keys; ``alpha`` a
        number when constant, as files and hashes of runs before schedules of alpha have it, else such a table)."""
        out = {k: v for k, v in asdict(self).items() if not k.startswith("epsilon_") and k not in _ALPHA_FIELDS}
        if out["stop"] == "auto":
            del out["stop"]
        for key in ("update",) + UPDATE_KEYS:  # absent when unused: files and hashes of plain runs stay as they were
            if out[key] in (None, "plain"):
                del out[key]
        for key in ("exploration", "turn_episodes"):  # likewise for the default joint exploration
            if out[key] in (None, "joint"):
                del out[key]
        if out["trace_decay"] == 0:  # and for one-step updates
            del out["trace_decay"]
        if out["keep"] == "last":  # and for the last tables
            del out["keep"]
        eps: dict[str, Any] = {"schedule": self.epsilon_schedule}
        for key in SCHEDULES[self.epsilon_schedule]:
            eps[key] = getattr(self, f"epsilon_{key}")
        for key in RESTART_KEYS:  # absent without restarts: files and hashes stay as they were
            if getattr(self, f"epsilon_{key}") is not None:
                eps[key] = getattr(self, f"epsilon_{key}")
        out["epsilon"] = eps
        if self.alpha_schedule != "constant":
            rate: dict[str, Any] = {"schedule": self.alpha_schedule, "start": self.alpha}
            for key in SCHEDULES[self.alpha_schedule][1:]:
                rate[key] = getattr(self, f"alpha_{key}")
            for key in RESTART_KEYS:
                if getattr(self, f"alpha_{key}") is not None:
                    rate[key] = getattr(self, f"alpha_{key}")
            out["alpha"] = rate
        return out


#: The fields of :class:`Hyperparameters` that hold alpha's schedule beside ``alpha`` (its start).
_ALPHA_FIELDS = ("alpha_schedule", "alpha_end", "alpha_decay_episodes", "alpha_rate", "alpha_restart_episodes",
                 "alpha_restarts")


def schedule_values(schedule: str, start: float, end: float | None, span: int | None, rate: float | None,
                    n: int, restart: int | None = None, restarts: int | None = None) -> np.ndarray:
    """Values of a schedule (:data:`SCHEDULES`) over episodes ``0 .. n - 1``: ``start`` throughout (constant),
    ``start`` to ``end`` in ``span`` episodes then ``end`` (linear), or ``max(end, start * rate**k)`` (exponential);
    with ``restart``, ``k`` counts from the last restart: the schedule starts again every ``restart`` episodes, at
    most ``restarts`` times if given, and never within the last ``restart`` episodes of the ``n`` (the last fall is
    whole, then its end holds to the end of the run).

    Example:
        >>> schedule_values("linear", 1.0, 0.0, 4, None, 6).tolist()
        [1.0, 0.75, 0.5, 0.25, 0.0, 0.0]
        >>> schedule_values("exponential", 1.0, 0.2, None, 0.5, 4).tolist()
        [1.0, 0.5, 0.25, 0.2]
        >>> schedule_values("linear", 1.0, 0.0, 2, None, 8, restart=3).tolist()
        [1.0, 0.5, 0.0, 1.0, 0.5, 0.0, 0.0, 0.0]
        >>> schedule_values("linear", 1.0, 0.0, 2, None, 10, restart=3, restarts=1).tolist()
        [1.0, 0.5, 0.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]
    """
    k = np.arange(int(n), dtype=np.float64)
    if restart is not None:
        period = int(restart)
        fit = max(int(n) // period - 1, 0)
        k -= period * np.minimum(k // period, fit if restarts is None else min(fit, int(restarts)))
    if schedule == "constant":
        return np.full(int(n), start)
    if schedule == "linear":
        assert end is not None and span is not None  # the linear schedule's keys, checked on construction
        return start + (end - start) * np.minimum(k / span, 1.0)
    assert end is not None and rate is not None  # the exponential schedule's keys, checked on construction
    return np.maximum(end, start * rate ** k)


def schedule_text(symbol: str, schedule: str, start: float, end: float | None, span: int | None,
                  rate: float | None, restart: int | None = None, restarts: int | None = None) -> str:
    """A schedule as its equation with the values filled in (:func:`schedule_values`).

    Example:
        >>> schedule_text("eps_k", "linear", 0.5, 0.0, 1000, None, restart=1200, restarts=2)
        'linear: eps_k = 0.5 + (0 - 0.5) min(k / 1000, 1), k from the last restart (every 1200 episodes, at most 2)'
    """
    first, last = f"{start:g}", f"{end:g}" if end is not None else ""
    if schedule == "constant":
        return f"constant: {symbol} = {first}"
    most = "" if restarts is None else f", at most {restarts}"
    again = "" if restart is None else f", k from the last restart (every {restart} episodes{most})"
    if schedule == "linear":
        return f"linear: {symbol} = {first} + ({last} - {first}) min(k / {span}, 1){again}"
    return f"exponential: {symbol} = max({last}, {first} * {rate:g}^k){again}"


#: Keys of ``[reward]`` that belong to :class:`SiteRobustness`, still read there from files written before
#: they moved to ``[grid]``.
LEGACY_REWARD_KEYS = ("threshold", "metric")


def parse_site_robustness(grid: Table, reward: Table) -> SiteRobustness:
    """``[grid] threshold, metric``, or for a file written before they moved, ``[reward] threshold, metric``.

    Raises:
        ScenarioError: a value out of range, or the same key in both tables.
    """
    for key in LEGACY_REWARD_KEYS:
        if key in grid and key in reward:
            raise ScenarioError(f"{reward.path(key)}: also given as {grid.path(key)}; keep it in [grid] only")
    where = {key: grid if key in grid else reward for key in LEGACY_REWARD_KEYS}
    return SiteRobustness(
        threshold=number(where["threshold"], "threshold", default=0.5, low=0.0, high=1.0, low_open=True),
        metric=choice(where["metric"], "metric", METRICS, default="manhattan"))


def parse_reward(table: Table, defaults: str = "algorithm-1") -> RewardSettings:
    """``[reward]``: the design's keys (``threshold`` and ``metric`` are :func:`parse_site_robustness`'s); a
    missing key takes :data:`TLKIT_REWARD`'s value under ``defaults`` ``tlkit``, else the dataclass's."""
    check_keys(table, ("mode", "rho_max", "step_cost", "shaping") + LEGACY_REWARD_KEYS, required=())
    if defaults == "tlkit":
        table = Table({**TLKIT_REWARD, **table.data}, table.prefix)
    rho_max = number(table, "rho_max", low=0.0, low_open=True) if "rho_max" in table else None
    return RewardSettings(
        mode=choice(table, "mode", REWARD_MODES, default=_DEFAULT_REWARD.mode),
        rho_max=rho_max,
        step_cost=number(table, "step_cost", default=_DEFAULT_REWARD.step_cost, low=0.0),
        shaping=choice(table, "shaping", SHAPINGS, default=_DEFAULT_REWARD.shaping),
    )


#: Learners that may override the shared ``[learning]`` settings in ``[learning.ALGO]``.
ALGOS = ("centralized", "semi")
#: The update rules' parameters (:data:`UPDATES`).
UPDATE_KEYS = ("alpha_negative", "leniency", "leniency_decay")
_LEARNING_KEYS = ("alpha", "gamma", "episodes", "horizon", "epsilon", "q_init", "q_init_noise", "memory_budget",
                  "crm", "update", "stop", "exploration", "turn_episodes", "trace_decay", "keep") + UPDATE_KEYS


def parse_learning(table: Table, defaults: str = "algorithm-1", *,
                   never_slips: bool = False) -> tuple[Hyperparameters, dict[str, Hyperparameters]]:
    """The shared ``[learning]`` settings and, per learner, those with its ``[learning.ALGO]`` overrides.

    ``horizon`` (the step cap) belongs to the scenario and cannot be overridden per learner. An
    override's ``epsilon`` table replaces the shared one when it names a ``schedule``, else it
    updates the shared table's keys. A missing key takes the dataclass's default, or under ``defaults``
    ``tlkit`` :data:`TLKIT_LEARNING`'s (then every learner has its own settings), with
    :data:`TLKIT_NEVER_SLIPS` over them where ``never_slips`` (the scenario's moves are known to go where they are
    chosen to).
    """
    check_keys(table, _LEARNING_KEYS + ALGOS, required=())
    given = {k: v for k, v in table.items() if k not in ALGOS}
    tlkit = defaults == "tlkit"
    shared = _hyperparameters(Table(_layers(given, {}, TLKIT_LEARNING["shared"] if tlkit else {}), table.prefix))
    per_algo: dict[str, Hyperparameters] = {}
    for algo in ALGOS:
        if algo not in table and not tlkit:
            continue
        override = table.table(algo) if algo in table else Table({}, table.path(algo))
        check_keys(override, tuple(k for k in _LEARNING_KEYS if k != "horizon"), required=())
        preset = {**TLKIT_LEARNING["shared"], **TLKIT_LEARNING[algo],
                  **(TLKIT_NEVER_SLIPS.get(algo, {}) if never_slips else {})} if tlkit else {}
        per_algo[algo] = _hyperparameters(Table(_layers(given, dict(override.items()), preset), override.prefix))
    return shared, per_algo


def _layers(given: dict[str, Any], override: dict[str, Any], preset: dict[str, Any]) -> dict[str, Any]:
    """A learner's keys, weakest first: ``preset`` (tlkit's defaults, or none), the file's ``[learning]``, its
    ``[learning.ALGO]``. An ``epsilon`` table without a ``schedule`` updates the keys of the schedule below it (at
    the bottom, the dataclass's). tlkit's ``q_init`` is not taken under the optimistic update, which starts every
    entry at -inf."""
    merged = dict(preset)
    for layer in (given, override):
        below = {key: merged.get(key, _DEFAULT.to_dict()[key]) for key in ("epsilon", "alpha")}
        merged.update(layer)
        for key in ("epsilon", "alpha"):
            mine = layer.get(key)
            if isinstance(mine, dict) and "schedule" not in mine and isinstance(below[key], dict):
                merged[key] = {**below[key], **mine}
    if merged.get("update") == "optimistic" and "q_init" not in given and "q_init" not in override:
        merged.pop("q_init", None)
    return merged


def _epsilon(table: Table) -> dict[str, Any]:
    """The ``epsilon`` table's fields; without one, the dataclass defaults (exponential, 1 -> 0.05, rate 0.999)."""
    if "epsilon" not in table:
        return {}
    return _schedule(table.table("epsilon"), "epsilon", low_open=False)


def _alpha(table: Table) -> dict[str, Any]:
    """``alpha``'s fields: a number (constant), or a table of a schedule (:data:`SCHEDULES`) whose ``start`` is
    ``alpha``; without it, the dataclass default (constant 0.1)."""
    if "alpha" not in table:
        return {}
    value = table.data["alpha"]
    if not isinstance(value, dict):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ScenarioError(f"{table.path('alpha')}: a number in (0, 1] or a table of a schedule "
                                f"({', '.join(SCHEDULES)}) is expected, found {value!r}")
        return {"alpha": number(table, "alpha", low=0.0, high=1.0, low_open=True)}
    fields = _schedule(table.table("alpha"), "alpha", low_open=True)
    fields["alpha"] = fields.pop("alpha_start")
    return fields


def _schedule(sub: Table, name: str, low_open: bool) -> dict[str, Any]:
    """The fields ``{name}_schedule``, ``{name}_start`` and the schedule's own of the table ``sub``: ``schedule``
    (one of :data:`SCHEDULES`) and exactly its keys, the values in [0, 1] (``start`` above 0 if ``low_open``), and
    for a linear or exponential schedule, if given, ``restart_episodes`` and ``restarts`` (:data:`RESTART_KEYS`)."""
    if "schedule" not in sub:
        raise ScenarioError(f"{sub.path('schedule')}: missing (one of {', '.join(SCHEDULES)})")
    schedule = choice(sub, "schedule", tuple(SCHEDULES), default="")
    keys = SCHEDULES[schedule]
    check_keys(sub, ("schedule",) + keys + (() if schedule == "constant" else RESTART_KEYS), required=keys)
    out: dict[str, Any] = {f"{name}_schedule": schedule, f"{name}_end": None, f"{name}_rate": None,
                           f"{name}_start": number(sub, "start", low=0.0, high=1.0, low_open=low_open)}
    if "end" in keys:
        out[f"{name}_end"] = number(sub, "end", low=0.0, high=1.0)
    if "decay_episodes" in keys:
        out[f"{name}_decay_episodes"] = integer(sub, "decay_episodes", low=1)
    if "rate" in keys:
        out[f"{name}_rate"] = number(sub, "rate", low=0.0, high=1.0, low_open=True)
    for key in RESTART_KEYS:
        out[f"{name}_{key}"] = integer(sub, key, low=1) if key in sub else None
    if RESTART_KEYS[1] in sub and RESTART_KEYS[0] not in sub:
        raise ScenarioError(f"{sub.path('restarts')}: counts restarts, so it needs restart_episodes beside it")
    return out


#: The defaults of the dataclasses: Algorithm 1 and eq. 4.13 as written, the dense reward (one place for each).
_DEFAULT = Hyperparameters()
_DEFAULT_REWARD = RewardSettings()

#: What a scenario file's missing keys take (its top-level ``defaults``): ``tlkit``, the settings chosen on the
#: random layouts (:data:`TLKIT_REWARD`, :data:`TLKIT_LEARNING`), or ``algorithm-1``, the dataclasses' own.
DEFAULTS = ("tlkit", "algorithm-1")
#: ``defaults = "tlkit"``: the reward keys a file leaves out (over :class:`RewardSettings`' own). The level
#: reward with a step cost is aligned with the makespan on 93 of 96 random layouts where the dense reward is on
#: 54 (docs/studies.md, "The defaults").
TLKIT_REWARD: dict[str, Any] = {"mode": "sparse", "step_cost": 0.05}
#: ``defaults = "tlkit"``: the learning keys a file leaves out, in ``[learning]``'s structure: ``shared`` for both
#: learners, then each learner's own (over :class:`Hyperparameters`' own; a key the file gives in ``[learning]``
#: wins over both). Chosen on the 24 train layouts, checked on held-out ones; the centralized learner's 6,000
#: episodes after three more sets, checked on a fifth; the semi learner's exploration (from 0.5 over 1,000
#: episodes, alpha 0.15) on the train layouts and the teams, checked on five more sets, and its restarts on all
#: seven and the teams (docs/studies.md, "The defaults", "The semi learner's exploration" and "Exploration that
#: starts again"); its falls every 600 episodes, twelve in 7,200 (every 400, nine in 3,600 before), on seventeen
#: sets: 7,321 of 7,680 (layout, seed) optimal against 7,295, no set losing more than one, the step ratios as
#: before. The settled window (5% of 7,200 episodes, 360) still fits between two falls (docs/studies.md, "Falls
#: every 600 episodes, and three more sets"). Where the moves never slip, :data:`TLKIT_NEVER_SLIPS` goes over it.
TLKIT_LEARNING: dict[str, dict[str, Any]] = {
    "shared": {"alpha": 1.0, "episodes": 3000, "q_init": 0.5, "crm": True, "keep": "best",
               "epsilon": {"schedule": "linear", "start": 1.0, "end": 0.0, "decay_episodes": 1500}},
    "centralized": {"episodes": 6000,
                    "epsilon": {"schedule": "linear", "start": 1.0, "end": 0.0, "decay_episodes": 6000}},
    "semi": {"alpha": 0.15, "trace_decay": 1.0, "episodes": 7200,
             "epsilon": {"schedule": "linear", "start": 0.5, "end": 0.0, "decay_episodes": 200,
                         "restart_episodes": 600, "restarts": 11}},
}
#: ``defaults = "tlkit"`` where the moves never slip (a grid scenario's ``slip`` is 0), over
#: :data:`TLKIT_LEARNING`: the semi learner's rate rises from 0.15 to 0.6 over 1,600 episodes, so the seeds a
#: restart of its exploration reaches (those not settled yet) learn with larger steps. On the eleven sets of
#: random layouts (falls every 400 episodes then) 4,555 of 4,800 (layout, seed) end optimal against 4,474 at a
#: constant 0.15, and on three sets drawn after it was chosen 1,363 of 1,440 against 1,349; where moves slip a
#: step of 0.4-0.6 follows each slip's outcome (`paper-slip`'s exact probability falls to 0.86 in one of ten
#: seeds), so there the rate stays 0.15 (docs/studies.md, "A learning rate that rises").
TLKIT_NEVER_SLIPS: dict[str, dict[str, Any]] = {
    "semi": {"alpha": {"schedule": "linear", "start": 0.15, "end": 0.6, "decay_episodes": 1600}},
}


def _hyperparameters(table: Table) -> Hyperparameters:
    budget = table.data.get("memory_budget", _DEFAULT.memory_budget)
    try:
        budget_bytes = parse_bytes(budget)
    except ValueError as error:
        raise ScenarioError(f"{table.path('memory_budget')}: {error}") from None
    fields: dict[str, Any] = dict(
        alpha=_DEFAULT.alpha,
        gamma=number(table, "gamma", default=_DEFAULT.gamma, low=0.0, high=1.0, low_open=True, high_open=True),
        episodes=integer(table, "episodes", default=_DEFAULT.episodes, low=1),
        horizon=integer(table, "horizon", default=_DEFAULT.horizon, low=1),
        q_init=number(table, "q_init", default=_DEFAULT.q_init),
        q_init_noise=number(table, "q_init_noise", default=_DEFAULT.q_init_noise, low=0.0),
        memory_budget=budget_bytes,
        crm=flag(table, "crm", default=_DEFAULT.crm),
        update=choice(table, "update", tuple(UPDATES), default=_DEFAULT.update),
        stop=choice(table, "stop", STOPS, default=_DEFAULT.stop),
        exploration=choice(table, "exploration", tuple(EXPLORATIONS), default=_DEFAULT.exploration),
        trace_decay=number(table, "trace_decay", default=_DEFAULT.trace_decay, low=0.0, high=1.0),
        keep=choice(table, "keep", KEEPS, default=_DEFAULT.keep),
    )
    fields.update(_alpha(table))
    if "turn_episodes" in table:
        if fields["exploration"] != "turns":
            raise ScenarioError(f"{table.path('turn_episodes')}: a parameter of the turns exploration, but "
                                f"exploration is {fields['exploration']!r}")
        fields["turn_episodes"] = integer(table, "turn_episodes", low=1)
    rule = fields["update"]
    for key in UPDATE_KEYS:
        if key not in table:
            continue
        if key not in UPDATES[rule]:
            owner = next(r for r, keys in UPDATES.items() if key in keys)
            raise ScenarioError(f"{table.path(key)}: a parameter of the {owner} update, but update is {rule!r}")
        high = {"alpha_negative": fields["alpha"], "leniency": None, "leniency_decay": 1.0}[key]
        fields[key] = number(table, key, low=0.0, high=high, low_open=True, high_open=key == "leniency_decay")
    return Hyperparameters(**fields, **_epsilon(table))


