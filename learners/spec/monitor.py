"""A spec's automaton run on the signals a labelling function reads off any environment.

The environment is a black box: after every reset and step a labelling function turns what it
returns into named real signals. The spec's atoms are evaluated on them at that single step with
tlkit's semantics (:mod:`tlkit.semantics`): a bare proposition ``a`` has robustness equal to
its signal and holds iff that is > 0; a predicate such as ``d1 < 0.1`` (the automaton's ``p0``,
its text kept in ``fsa.propositions``) has robustness ``0.1 - d1`` and holds iff the comparison
does. The automaton reads the valuation; the progress guard ``D_phi^q`` of the state before the
step, evaluated on the atoms' robustness, is the dense reward (paper eq. 3.10).

Several rows of signals (one per agent, :class:`~learners.SpecParallelEnv`) combine as on the
grid (paper Problem 5): an atom's robustness is the max over the rows that carry all of its
signals, and it holds iff it holds in one of them.

Example:
    >>> monitor = SpecMonitor.of("F goal & G !hole", reward="sparse")
    >>> rho, holds = monitor.read({"goal": 1.0, "hole": -1.0})
    >>> q = monitor.start(holds)
    >>> monitor.fsa.states[q].name, bool(monitor.accepting[q])
    ('q1', True)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from numbers import Real
from typing import TYPE_CHECKING

import numpy as np

from automata.fsa import FSA
from automata.translation import translate
from automata.valuation import valuation_of
from learners.model.settings import REWARD_MODES, SHAPINGS, RewardSettings
from learners.spec.rewards import RewardDesign
from tlkit.errors import InvalidAutomatonError, LabellingError
from tlkit.formula import And, Const, Formula, Iff, Implies, Not, Or, Predicate, Prop
from tlkit.parser import parse
from tlkit.semantics import atom_holds
from tlkit.trace import signal_number

if TYPE_CHECKING:
    from automata.fsa import FSA

#: A truth row or a robustness row of the atoms: a list or an array.
Holds = Sequence[bool] | np.ndarray
Rhos = Sequence[float] | np.ndarray

#: ``REWARD_MODES`` and ``SHAPINGS`` are :mod:`learners.model.settings`'s, re-exported.
__all__ = ["SpecMonitor", "Atom", "REWARD_MODES", "SHAPINGS"]


@dataclass(frozen=True, slots=True)
class Atom:
    """One proposition of the automaton, as a linear function of signals at one step.

    Attributes:
        name: the automaton's proposition name (``goal``, or ``p0`` for a predicate).
        text: what it stands for (``goal``, ``d1 < 0.1``).
        terms: ``(coefficient, signal)`` pairs of the left-hand side (``((1.0, name),)`` for a proposition).
        bound: the right-hand side (0 for a proposition).
        kind: ``prop`` (robustness = signal, holds iff > 0), ``upper`` (``<=``/``<``: robustness
            ``bound - lhs``) or ``lower`` (``>=``/``>``: ``lhs - bound``).
        strict: ``<``/``>`` (and a bare proposition): robustness 0 does not hold.
    """

    name: str
    text: str
    terms: tuple[tuple[float, str], ...]
    bound: float
    kind: str
    strict: bool

    @property
    def signals(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(name for _, name in self.terms))

    def evaluate(self, signals: Mapping[str, float]) -> tuple[float, bool]:
        """Robustness and truth at one step (tlkit's rules: the left-hand side summed as written)."""
        (coef, name), *rest = self.terms
        lhs = signals[name] * coef
        for coef, name in rest:
            lhs += coef * signals[name]
        if not math.isfinite(lhs):
            raise LabellingError(f"{self.text!r}: its left side is not finite in float64 ({lhs}) on signals "
                                 + ", ".join(f"{n} = {signals[n]!r}" for n in self.signals))
        if self.kind == "prop":
            return lhs, atom_holds(lhs, False)
        rho = self.bound - lhs if self.kind == "upper" else lhs - self.bound
        return rho, atom_holds(rho, not self.strict)


def _atom(name: str, text: str) -> Atom:
    if text == name:
        return Atom(name, text, ((1.0, name),), 0.0, "prop", True)
    predicate = parse(text)
    if isinstance(predicate, Prop):  # a renamed plain proposition
        return Atom(name, text, ((1.0, predicate.name),), 0.0, "prop", True)
    if not isinstance(predicate, Predicate):
        raise LabellingError(f"proposition {name!r} stands for {text!r}, which is neither a signal nor a predicate")
    return Atom(name, text, predicate.terms, predicate.bound, "upper" if predicate.upper else "lower", predicate.strict)


def _check_number(name: str, value: object, ok: Callable[[float], bool], expected: str) -> None:
    if isinstance(value, bool) or not isinstance(value, Real) or not ok(float(value)):
        raise ValueError(f"{name} must be {expected}, found {value!r}")


def _compile(f: Formula, index: Mapping[str, int], rho_max: float) -> Callable[[np.ndarray], float]:
    """A guard's robustness as a function of the atoms' robustness (paper eq. 2.5, one step)."""
    if isinstance(f, Const):
        value = rho_max if f.value else -rho_max
        return lambda rho: value
    if isinstance(f, Prop):
        i = index[f.name]
        return lambda rho: rho[i]
    if isinstance(f, Not):
        inner = _compile(f.arg, index, rho_max)
        return lambda rho: -inner(rho)
    if isinstance(f, Implies):
        return _compile(Or(Not(f.left), f.right), index, rho_max)
    if isinstance(f, Iff):
        return _compile(Or(And(f.left, f.right), And(Not(f.left), Not(f.right))), index, rho_max)
    if not isinstance(f, And | Or):
        raise InvalidAutomatonError(f"a progress guard must be Boolean over propositions, found {type(f).__name__}")
    parts = tuple(_compile(g, index, rho_max) for g in f.operands)
    pick = min if isinstance(f, And) else max
    if len(parts) == 2:
        left, right = parts
        return lambda rho: pick(left(rho), right(rho))
    return lambda rho: pick([p(rho) for p in parts])


@dataclass(frozen=True, slots=True)
class SpecMonitor:
    """The automaton of a spec, its atoms, its progress guards and its rewards.

    Build one with :meth:`of`. Attributes:
        fsa: the automaton (:class:`automata.FSA`).
        reward: ``dense``, ``sparse`` or ``indicator`` (eq. 3.10 read three ways; :data:`REWARD_MODES`).
        rho_max: robustness of ``true`` in a guard.
        step_cost: ``c >= 0`` subtracted from the reward on every step.
        shaping: ``none`` or ``automaton`` (potential-based, Ng, Harada & Russell 1999).
        gamma: the discount of the learner, in the shaping term ``gamma Phi(q') - Phi(q)`` and, below 1, in
            the step cost's share on the step into the trap, ``step_cost gamma / (1 - gamma)`` (in (0, 1]).
        design: the reward design these make on the automaton (:class:`~learners.spec.rewards.RewardDesign`).
        atoms: one per proposition, in the automaton's bit order.
        signals: every signal the atoms read, in order of first use.
        texts: what each proposition stands for (``goal``, ``d1 < 0.1``), in bit order.
        delta: ``(n_states, 2**n_props)`` transition table.
        accepting, trap, terminal: ``(n_states,)`` bool masks; an episode ends in a ``terminal``
            state (the trap, or an accepting state of an automaton whose accepting states are absorbing).
    """

    fsa: FSA
    reward: str = "dense"
    rho_max: float = 1.0
    step_cost: float = 0.0
    shaping: str = "none"
    gamma: float = 1.0
    atoms: tuple[Atom, ...] = field(init=False)
    signals: tuple[str, ...] = field(init=False)
    texts: tuple[str, ...] = field(init=False)
    delta: np.ndarray = field(init=False, repr=False)
    accepting: np.ndarray = field(init=False, repr=False)
    trap: np.ndarray = field(init=False, repr=False)
    terminal: np.ndarray = field(init=False, repr=False)
    _guards: tuple = field(init=False, repr=False)
    _next: list = field(init=False, repr=False)  # delta, trap and terminal as Python lists: one step at a time
    _trap: list = field(init=False, repr=False)
    _terminal: list = field(init=False, repr=False)
    design: RewardDesign = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.reward not in REWARD_MODES:
            raise ValueError(f"reward must be one of {', '.join(REWARD_MODES)}, found {self.reward!r}")
        if self.shaping not in SHAPINGS:
            raise ValueError(f"shaping must be one of {', '.join(SHAPINGS)}, found {self.shaping!r}")
        _check_number("rho_max", self.rho_max, lambda x: 0 < x < math.inf, "a finite number > 0")
        _check_number("step_cost", self.step_cost, lambda x: 0 <= x < math.inf, "a finite number >= 0")
        _check_number("gamma", self.gamma, lambda x: 0 < x <= 1, "a number in (0, 1]")
        fsa = self.fsa
        put = object.__setattr__
        atoms = tuple(_atom(name, text) for name, text in fsa.propositions.items())
        n = fsa.n_states
        accepting, trap, terminal = fsa.state_masks()
        index = {a.name: i for i, a in enumerate(atoms)}
        guards = tuple(_compile(fsa.progress_guard(q), index, float(self.rho_max)) for q in range(n))
        signals = tuple(dict.fromkeys(s for a in atoms for s in a.signals))
        for name, value in (("atoms", atoms), ("texts", tuple(a.text for a in atoms)), ("signals", signals),
                            ("delta", fsa.transition_table()), ("accepting", accepting), ("trap", trap),
                            ("terminal", terminal), ("_guards", guards), ("_trap", trap.tolist()),
                            ("_terminal", terminal.tolist())):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            put(self, name, value)
        put(self, "_next", self.delta.tolist())
        settings = RewardSettings(self.reward, rho_max=float(self.rho_max), step_cost=float(self.step_cost),
                                  shaping=self.shaping)
        put(self, "design", RewardDesign.build(self, settings, gamma=float(self.gamma), rho_max=float(self.rho_max)))

    @classmethod
    def of(cls, spec: str | Formula | FSA, *, reward: str = "dense", rho_max: float = 1.0, step_cost: float = 0.0,
           shaping: str = "none", gamma: float = 1.0) -> SpecMonitor:
        """A monitor of ``spec``: formula text, a :class:`tlkit.Formula` (translated by
        :func:`automata.translate`) or an :class:`automata.FSA`."""
        if not isinstance(spec, FSA):
            spec = translate(spec)
        return cls(spec, reward, rho_max, step_cost, shaping, gamma)

    @property
    def n_states(self) -> int:
        return int(self.delta.shape[0])

    # -- reading signals ----------------------------------------------------------------
    def read(self, values: object) -> tuple[np.ndarray, np.ndarray]:
        """``(n_props,)`` robustness and truth of every atom on one labelling output.

        Raises:
            LabellingError: not a mapping, a missing signal, a value that is not a finite real number.
        """
        values = self._check(values, "the labelling", require=True)
        pairs = [a.evaluate(values) for a in self.atoms]
        return np.array([p[0] for p in pairs], dtype=np.float64), np.array([p[1] for p in pairs], dtype=bool)

    def read_one(self, values: object) -> tuple[list[float], list[bool]]:
        """:meth:`read` as Python lists (cheaper for one step of one environment)."""
        values = self._check(values, "the labelling", require=True)
        pairs = [a.evaluate(values) for a in self.atoms]
        return [p[0] for p in pairs], [bool(p[1]) for p in pairs]

    def read_rows(self, rows: Mapping[str, object]) -> tuple[np.ndarray, np.ndarray]:
        """``(k, n_props)`` robustness (``-inf`` where a row lacks an atom's signals) and truth of
        ``k`` labelling outputs, keyed by who made them (an agent).

        Raises:
            LabellingError: as :meth:`read`, or a signal no row carries.
        """
        checked = {who: self._check(values, f"the labelling of {who!r}", require=False) for who, values in rows.items()}
        rho = np.full((len(checked), len(self.atoms)), -np.inf)
        holds = np.zeros(rho.shape, dtype=bool)
        for r, values in enumerate(checked.values()):
            for p, atom in enumerate(self.atoms):
                if all(s in values for s in atom.signals):
                    rho[r, p], holds[r, p] = atom.evaluate(values)
        carried = {s for values in checked.values() for s in values}
        missing = [s for s in self.signals if s not in carried]
        if missing:
            raise LabellingError(f"no agent's labelling gives signal {missing[0]!r}, which the spec reads "
                                 f"(given: {', '.join(sorted(carried)) or 'none'})")
        for atom in self.atoms:
            if not any(all(s in values for s in atom.signals) for values in checked.values()):
                raise LabellingError(f"{atom.text!r} reads signals {', '.join(atom.signals)}, which no one agent's "
                                     "labelling gives together; label the joint state instead (per_agent=False)")
        return rho, holds

    def _check(self, values: object, who: str, *, require: bool) -> dict[str, float]:
        if not isinstance(values, Mapping):
            raise LabellingError(f"{who} must return a mapping signal -> number, found {type(values).__name__}")
        if require:
            missing = [s for s in self.signals if s not in values]
            if missing:
                given = ", ".join(sorted(map(str, values))) or "none"
                raise LabellingError(f"{who} gave no signal {missing[0]!r}, which the spec reads (given: {given})")
        out = {}
        for name in self.signals:
            if name not in values:
                continue
            value = values[name]
            if type(value) is float and math.isfinite(value):  # the common case, kept cheap
                out[name] = value
                continue
            out[name] = signal_number(who, name, value)
        return out

    # -- the automaton and its rewards ----------------------------------------------------
    def valuation(self, holds: Holds) -> int:
        """The valuation index of a truth row (bit i: proposition i holds; :func:`automata.valuation.valuation_of`)."""
        return valuation_of(holds)

    def start(self, holds: Holds) -> int:
        """``delta(q0, L(s0))``: the automaton state once the reset observation is read."""
        return int(self.delta[self.fsa.initial, self.valuation(holds)])

    def is_terminal(self, q: int) -> bool:
        """Whether an episode ends in automaton state ``q``."""
        return self._terminal[q]

    def advance(self, q: int, holds: Holds) -> int:
        return int(self.delta[q, self.valuation(holds)])

    def guard_robustness(self, q: int, rho: Rhos) -> float:
        """Robustness of the progress guard ``D_phi^q`` at atom robustness ``rho``."""
        return float(self._guards[q](rho))

    def global_reward(self, q: int, rho: Rhos, holds: Holds) -> float:
        """Eq. 3.10 for a step out of automaton state ``q`` onto atoms ``(rho, holds)``."""
        return self.transition(q, rho, holds)[0]

    def transition(self, q: int, rho: Rhos, holds: Holds) -> tuple[float, int]:
        """The reward (eq. 3.10) and the next automaton state of a step out of ``q`` onto ``(rho, holds)``.

        A terminal state (reached only by a reset that lands in it) stays put and rewards 0.
        """
        if self._terminal[q]:
            return 0.0, q
        nxt = self._next[q][self.valuation(holds)]
        design = self.design
        if design.dense:
            return design.global_reward_one(q, nxt, float(self._guards[q](rho))), nxt
        return design.global_reward_one(q, nxt), nxt
