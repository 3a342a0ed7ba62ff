"""What the two Q-learners share: the memory budget, table allocation, the chunked training loop.

Training runs in chunks of whole episodes (about a quarter second each), so a progress bar
advances between them. Splitting into chunks does not change the result: each run's state is
its table and its random stream.

Each chunk runs on the process's work thread while the main thread waits
(:func:`tlkit.interrupts.call_interruptibly`; the kernels hold no GIL), so Ctrl-C and SIGTERM are
seen at once, numba's first compilation (done before the first chunk) included. A chunk
that ends within half a second of the interrupt keeps every episode; one that does not (a long
episode, a horizon of 10^12 steps) is stopped at the kernel's next step: the episodes finished
are kept, the one under way is not recorded (its updates stay in the table). The interrupt is
honoured within a second wherever it lands.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from learners.model.policy import Policy
from learners.model.settings import Hyperparameters, check_steps, history_bytes, settled_window
from learners.qlearning.kernels import kernel_model, seed_states, workspace
from learners.spec.product import Product
from tlkit.errors import BudgetExceededError, ScenarioError
from tlkit.interrupts import call_interruptibly
from tlkit.jit import load_or_compile_for
from tlkit.units import format_bytes

__all__ = ["TrainingResult", "TabularQ"]


@dataclass(frozen=True, slots=True)
class TrainingResult:
    """Tables and learning history of a batch of independent runs.

    Attributes:
        algo: ``centralized`` or ``semi``.
        product: the product the runs learned on (``product.game.scenario`` is the scenario,
            ``product.team`` the team, also :attr:`team`).
        seeds: one per run.
        tables: ``(n_seeds, *table_shape)`` float64 (axis order: see the learner).
        episode_rewards: ``(n_seeds, episodes, k)`` undiscounted episode return; ``k`` is the number
            of agents (semi: each agent's own reward, eq. 4.14) or 1 (centralized: the global reward).
        episode_steps: ``(n_seeds, episodes)`` environment steps of each episode.
        greedy_makespan: ``(n_seeds, episodes)`` makespan of the greedy policy after each episode
            (no slip), -1 when it does not satisfy the spec within the step cap.
        hyperparameters: the settings used.
        episodes_planned: episodes asked for (more than ``episodes`` if interrupted).
        seconds: wall-clock training time.
        interrupted: stopped early by Ctrl-C.
        stopped_after: per seed, the episodes it trained before it stopped at convergence (``stop``
            ``converged``), or None: it trained every episode. A stopped seed's later history holds no
            steps, NaN rewards and its frozen greedy makespan; the arrays end when every seed has stopped.
        stop_target: the makespan a seed had to hold to stop (the optimum), -1: any satisfying one
            unchanged, None: no stopping.
        kept_after: per seed, under ``keep = "best"``, the episode after which its returned tables were
            checked (1-based) when they are not the last episode's, else None; empty under ``keep = "last"``.
    """

    algo: str
    product: Product
    seeds: tuple[int, ...]
    tables: np.ndarray
    episode_rewards: np.ndarray
    episode_steps: np.ndarray
    greedy_makespan: np.ndarray
    hyperparameters: Hyperparameters
    episodes_planned: int
    seconds: float
    interrupted: bool
    stopped_after: tuple[int | None, ...] = ()
    stop_target: int | None = None
    kept_after: tuple[int | None, ...] = ()

    @property
    def final_makespan(self) -> np.ndarray:
        """``(n_seeds,)`` the greedy makespan of each seed's returned tables (-1: unsatisfying, or no episode).

        The last episode's check, or under ``keep = "best"`` the check of the episode the tables were kept after.
        """
        if self.greedy_makespan.shape[1] == 0:
            return np.full(len(self.seeds), -1, np.int64)
        last = self.greedy_makespan[:, -1].copy()
        for s, kept in enumerate(self.kept_after):
            if kept is not None:
                last[s] = self.greedy_makespan[s, kept - 1]
        return last

    def extended(self, episodes: int) -> TrainingResult:
        """This result with its histories continued to ``episodes`` episodes as the kernels fill a stopped seed's
        (:attr:`stopped_after`): no steps, NaN rewards, the greedy makespan of its frozen tables (its last check).
        Itself if they are that long already (or hold no episode).

        Example:
            >>> r = TrainingResult("semi", None, (0,), np.zeros((1, 1)), np.ones((1, 2, 1)), np.ones((1, 2), np.int64),
            ...                    np.array([[9, 7]]), Hyperparameters(), 4, 0.0, False, (2,), 7)
            >>> e = r.extended(4)
            >>> e.episode_steps.tolist(), e.greedy_makespan.tolist(), e.episode_rewards[0, :, 0].tolist()
            ([[1, 1, 0, 0]], [[9, 7, 7, 7]], [1.0, 1.0, nan, nan])
        """
        missing = int(episodes) - self.episode_steps.shape[1]
        if missing <= 0 or self.episode_steps.shape[1] == 0:
            return self
        pad = ((0, 0), (0, missing))
        return replace(self, episode_steps=np.pad(self.episode_steps, pad),
                       episode_rewards=np.pad(self.episode_rewards, (*pad, (0, 0)), constant_values=np.nan),
                       greedy_makespan=np.pad(self.greedy_makespan, pad, mode="edge"))

    @property
    def team(self) -> Any:
        """The :class:`~learners.model.team.Team` the runs learned on."""
        return self.product.team

    @property
    def episodes(self) -> int:
        """Episodes completed by every run."""
        return int(self.episode_steps.shape[1])

    @property
    def env_steps(self) -> int:
        """Environment steps of all runs together (greedy evaluations not counted)."""
        return int(self.episode_steps.sum())

    @property
    def env_steps_per_second(self) -> float:
        return self.env_steps / self.seconds if self.seconds > 0 else 0.0

    @property
    def table_entries(self) -> int:
        """Entries of one run's table(s), all agents together."""
        return int(np.prod(self.tables.shape[1:]))

    def policy(self, seed_index: int = 0):
        """The greedy policy of run ``seed_index`` (:class:`learners.Policy`)."""
        return Policy.from_result(self, seed_index)


class TabularQ:
    """Base of :class:`~learners.CentralizedQ` and :class:`~learners.SemiDecentralizedQ`."""

    algo = ""
    _kernel: Callable[..., None]

    def __init__(self, game_or_product: Any, hyperparameters: Hyperparameters | None = None, *,
                 memory_budget: int | None = None) -> None:
        self.product = game_or_product if isinstance(game_or_product, Product) else Product(game_or_product)
        self.scenario = self.product.game.scenario
        self.team = self.product.team
        self.hyperparameters = hyperparameters or self.scenario.learning_for(self.algo)
        self.memory_budget = int(memory_budget if memory_budget is not None else self.hyperparameters.memory_budget)
        if self.hyperparameters.update == "optimistic" and not all(a.is_deterministic for a in self.team.agents):
            raise ScenarioError("update: the optimistic update (distributed Q-learning) assumes deterministic moves, "
                                f"found a team whose moves slip ({self.scenario.name}); use hysteretic or lenient")

    @property
    def table_shape(self) -> tuple[int, ...]:  # pragma: no cover - defined by subclasses
        raise NotImplementedError

    @property
    def table_entries(self) -> int:
        """Entries of one run's table(s), all agents together (exact, even when too large to allocate)."""
        return math.prod(self.table_shape)

    def table_bytes(self, n_seeds: int = 1) -> int:
        """Bytes of ``n_seeds`` tables, and as many again for each of: the lenient update's temperatures, the best
        tables kept (``keep = "best"``)."""
        hp = self.hyperparameters
        return self.table_entries * 8 * int(n_seeds) * (1 + (hp.update == "lenient") + (hp.keep == "best"))

    @property
    def history_width(self) -> int:
        """Reward curves kept per episode: one per agent (semi) or the global one (centralized)."""
        return self.team.n_agents if self.algo == "semi" else 1

    def history_bytes(self, n_seeds: int = 1, episodes: int | None = None) -> int:
        """Bytes of the per-episode arrays one training call allocates (exact, even when too large).

        Per seed and episode: the reward of each curve (float64), the environment steps and the
        greedy makespan (int64 each); per episode and curve: its epsilon (float64; semi: each agent's).
        """
        return history_bytes(n_seeds, self.hyperparameters.episodes if episodes is None else episodes,
                             self.history_width)

    def check_budget(self, n_seeds: int = 1, episodes: int | None = None) -> None:
        """Raise :class:`BudgetExceededError` if ``n_seeds`` tables, their per-episode history over
        ``episodes`` (default: the hyper-parameters') and the model exceed the memory budget, or if
        their worst-case environment steps (seeds x episodes x horizon) exceed :data:`learners.model.settings.MAX_STEPS`.

        Checked from the sizes alone, before anything is allocated.
        """
        need = self.table_bytes(n_seeds)
        model = self.product.model_bytes
        budget = self.memory_budget
        if need + model > budget:
            raise BudgetExceededError(
                f"{self.algo} Q-tables need {need:,} bytes ({format_bytes(need)}: {self.table_entries:,} float64 "
                f"entries x {n_seeds} seed(s)"
                f"{', x 2 for the lenient update temperatures' if self.hyperparameters.update == 'lenient' else ''}"
                f"{', x 2 for the best tables kept' if self.hyperparameters.keep == 'best' else ''}"
                f") beside the model's {model:,}, over the memory budget of "
                f"{budget:,} bytes ({format_bytes(budget)}); use fewer seeds, the "
                f"semi-decentralized learner, or a larger budget (--memory-budget, learning.memory_budget)")
        n_episodes = int(self.hyperparameters.episodes if episodes is None else episodes)
        history = self.history_bytes(n_seeds, n_episodes)
        if need + model + history > budget:
            raise BudgetExceededError(
                f"{self.algo} training of {n_seeds} seed(s) x {n_episodes:,} episodes keeps a per-episode history "
                f"of {history:,} bytes ({format_bytes(history)}: rewards of {self.history_width} curve(s), steps and "
                f"greedy makespans, {8 * self.history_width + 16} bytes per seed and episode) beside the Q-tables' "
                f"{need:,} and the model's {model:,}, over the memory budget of {budget:,} bytes "
                f"({format_bytes(budget)}); use fewer seeds or episodes, or a larger budget "
                f"(--memory-budget, learning.memory_budget)")
        check_steps(n_seeds, n_episodes, int(self.hyperparameters.horizon), f"{self.algo} training")

    def initial_tables(self, seeds: Sequence[int], episodes: int | None = None) -> np.ndarray:
        """``(n_seeds, *table_shape)`` tables: ``q_init``, plus the seeded noise if configured.

        The budget is checked first, for the tables and the history of ``episodes`` (default: the
        hyper-parameters').
        """
        self.check_budget(len(seeds), episodes)
        hp = self.hyperparameters
        start = -np.inf if hp.update == "optimistic" else hp.q_init  # optimistic: below every return
        tables = np.full((len(seeds), *self.table_shape), start, dtype=np.float64)
        if hp.q_init_noise > 0:
            for k, seed in enumerate(seeds):  # once per run, before training
                tables[k] += np.random.default_rng(int(seed)).random(self.table_shape) * hp.q_init_noise
        return tables

    def train(self, seeds: Sequence[int] | None = None, *, episodes: int | None = None, progress: Any = None,
              interruptible: bool = False, on_chunk: Callable[[int], None] | None = None,
              stop: str | None = None, optimum: int | None = None) -> TrainingResult:
        """Train one independent run per seed, all in one compiled computation.

        Args:
            seeds: the runs' seeds (default: the scenario's).
            episodes: episodes per run (default: the hyper-parameters').
            progress: a :class:`tlkit.progress.Progress`-like object with ``advance(n)``, or None.
            interruptible: on Ctrl-C, stop after the finished episodes and return them
                (``interrupted=True``) instead of raising ``KeyboardInterrupt``.
            on_chunk: called with the number of finished episodes after each chunk.
            stop: ``converged`` stops each seed once its greedy makespan has been ``optimum`` (None: any
                satisfying makespan, the same one) for the settled window of ``episodes`` in a row
                (:func:`learners.analysis.convergence.settled_window`); ``never`` trains every episode;
                None: the hyper-parameters' ``stop`` (``auto`` trains every episode here).
            optimum: the optimal makespan, if known.

        Raises:
            BudgetExceededError: the tables and the per-episode history would exceed the memory
                budget (checked before allocating).
        """
        n_episodes = int(episodes if episodes is not None else self.hyperparameters.episodes)
        if seeds is not None and hasattr(seeds, "__len__"):  # a range(10**9) is refused before it is listed
            self.check_budget(len(seeds), n_episodes)
        seeds = tuple(int(s) for s in (self.scenario.seeds if seeds is None else seeds))
        tables = self.initial_tables(seeds, n_episodes)
        rule = self.hyperparameters.stop if stop is None else stop
        if rule not in ("auto", "never", "converged"):
            raise ValueError(f"stop must be auto, never or converged, found {rule!r}")
        state = _RunState(self, tables, seeds, n_episodes,
                          stop_target=(-1 if optimum is None else int(optimum)) if rule == "converged" else None)
        start = time.perf_counter()
        interrupted = False
        try:
            state.run(progress, on_chunk)
        except KeyboardInterrupt:
            if not interruptible:
                raise
            interrupted = True
        return state.result(time.perf_counter() - start, interrupted)


class _RunState:
    """The arrays one training call fills, and its chunk loop."""

    def __init__(self, learner: TabularQ, tables: np.ndarray, seeds: tuple[int, ...], episodes: int,
                 stop_target: int | None = None) -> None:
        self.learner = learner
        self.tables = tables
        self.seeds = seeds
        self.episodes = episodes
        hp = learner.hyperparameters
        temperature = np.ones((len(seeds), learner.table_entries)) if hp.update == "lenient" else None
        self.stop_target = stop_target
        self.stop_state = np.zeros((len(seeds), 3), dtype=np.int64)
        self.stop_state[:, 1:] = -1
        self.abort = np.zeros(1, dtype=np.int64)  # set by an interrupt: the kernel returns at its next step
        self.best = np.empty((len(seeds), learner.table_entries)) if hp.keep == "best" else None
        self.best_state = np.full((len(seeds), 2), -1, dtype=np.int64)
        self.alphas = np.ascontiguousarray(hp.alphas(episodes))
        self.model = kernel_model(learner.product, hp.horizon, gamma=hp.gamma, crm=hp.crm,
                                  temperature=temperature, **hp.update_parameters(),
                                  stop_window=0 if stop_target is None else settled_window(episodes),
                                  stop_target=-1 if stop_target is None else stop_target, stop_state=self.stop_state,
                                  abort=self.abort, trace_decay=hp.trace_decay, best=self.best,
                                  best_state=self.best_state,
                                  learning_until=-1 if stop_target is None else hp.learning_until(episodes))
        self.scratch = workspace(self.model)  # the kernels' scratch rows, one per thread
        self.rng = seed_states(seeds)
        self.eps = np.ascontiguousarray(hp.agent_epsilons(learner.team.n_agents, episodes) if learner.algo == "semi"
                                        else hp.epsilons(episodes))
        width = learner.history_width
        self.rewards = np.zeros((len(seeds), episodes, width))
        self.steps = np.full((len(seeds), episodes), -1, dtype=np.int64)
        self.greedy = np.full((len(seeds), episodes), -1, dtype=np.int64)

    def _abort(self) -> None:
        self.abort[0] = 1

    def run(self, progress: Any, on_chunk: Callable[[int], None] | None) -> None:
        hp = self.learner.hyperparameters
        done, chunk = 0, 1
        # numba compiles (or loads from its cache) on the first call, seconds on a cold cache: done first, on
        # the work thread, so Ctrl-C then ends training at once (the compilation finishes in the background)
        call_interruptibly(_compile, self.learner._kernel, (self.tables, self.rng, self.eps, 0, 0, self.model,
                                                            self.alphas, hp.gamma, self.rewards, self.steps, self.greedy,
                                                            self.scratch),
                           stop=None)
        while done < self.episodes:
            stop = min(self.episodes, done + chunk)
            began = time.perf_counter()
            # On the work thread, so Ctrl-C is seen at once: a chunk that ends within the grace keeps its
            # episodes, else the kernel stops at its next step.
            call_interruptibly(self.learner._kernel, self.tables, self.rng, self.eps, done, stop, self.model,
                               self.alphas, hp.gamma, self.rewards, self.steps, self.greedy, self.scratch,
                               stop=self._abort)
            elapsed = time.perf_counter() - began
            if progress is not None:
                progress.advance(stop - done)
            per_episode = max(elapsed / (stop - done), 1e-7)
            done, chunk = stop, int(min(max(1, 0.25 / per_episode), 4 * chunk + 1))
            if on_chunk is not None:
                on_chunk(done)
            if self.stop_target is not None and (self.stop_state[:, 2] >= 0).all():
                if progress is not None:
                    progress.advance(self.episodes - done)
                break

    def result(self, seconds: float, interrupted: bool) -> TrainingResult:
        finished = self.steps >= 0
        done = int(np.argmin(finished.all(axis=0))) if not finished.all() else self.episodes
        stopped = self.stop_state[:, 2]
        if self.stop_target is not None and (stopped >= 0).all():
            done = min(done, int(stopped.max()) + 1)
        kept: tuple[int | None, ...] = ()
        if self.best is not None:
            kept = tuple(self._keep(s, done) for s in range(len(self.seeds)))
        return TrainingResult(
            algo=self.learner.algo, product=self.learner.product, seeds=self.seeds, tables=self.tables,
            episode_rewards=self.rewards[:, :done], episode_steps=self.steps[:, :done],
            greedy_makespan=self.greedy[:, :done], hyperparameters=self.learner.hyperparameters,
            episodes_planned=self.episodes, seconds=seconds, interrupted=interrupted,
            stopped_after=tuple(int(e) + 1 if e >= 0 and self.stop_target is not None else None for e in stopped),
            stop_target=self.stop_target, kept_after=kept,
        )

    def _keep(self, s: int, done: int) -> int | None:
        """Put run ``s``'s best tables in place of its last ones if they are shorter; the episode they were kept
        after (1-based), or None: the last tables stay."""
        assert self.best is not None
        best, episode = (int(v) for v in self.best_state[s])
        last = int(self.greedy[s, done - 1]) if done > 0 else -1
        if best < 0 or episode >= done or (0 <= last <= best):
            return None
        self.tables[s] = self.best[s].reshape(self.tables.shape[1:])
        return episode + 1


def _compile(kernel: Any, args: tuple[Any, ...]) -> None:
    """Compile ``kernel`` for ``args`` (or load it from numba's cache) without running it; a plain
    function (a test's stand-in) is left as it is."""
    if hasattr(kernel, "typeof_pyval") and hasattr(kernel, "compile"):
        load_or_compile_for(kernel, args)
