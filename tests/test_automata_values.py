"""FSA values: caches private to each instance, derived automata revalidated, copies and pickles."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

from automata import FSA, translate
from automata.delta import DenseDelta
from tlkit import InvalidAutomatonError


def test_replace_does_not_share_derived_tables():
    fsa = translate("F a & F b")
    fsa.accepts([{"a"}, {"b"}])  # fills the original's tables
    assert fsa.content_hash
    table = np.array(fsa.transition_table())
    qf = fsa.state_id("qf")
    table[fsa.initial] = qf  # the copy accepts every word at once
    changed = dataclasses.replace(fsa, delta=DenseDelta(table), given_edges=None)
    assert changed.accepts([set()]) and not fsa.accepts([set()])
    assert changed != fsa and changed.content_hash != fsa.content_hash


def test_cache_is_not_a_field_of_the_value():
    fsa = translate("F a")
    fields = {f.name: f for f in dataclasses.fields(FSA)}
    assert not fields["_cache"].init and not fields["_cache"].compare and not fields["_cache"].repr
    assert "_cache" not in repr(fsa)
    with pytest.raises(TypeError):
        FSA(None, None, {}, fsa.states, None, None, fsa.sinks, fsa.delta, None, {})  # type: ignore[call-arg]


def test_evolve_revalidates_and_recomputes_what_depends_on_the_change():
    fsa = translate("F a")
    named = fsa.evolve(formula="G a")
    assert named.formula == "G a" and named.cosafe is False and fsa.cosafe is True
    everything = fsa.evolve(delta=DenseDelta(np.zeros_like(fsa.transition_table())))
    assert everything.sinks == {0}
    fig1 = translate("F p2 & (!p2 U p1)")
    with pytest.raises(InvalidAutomatonError, match=r"states\[1\].trap"):
        # the trap is no longer a rejecting sink when every state goes to q0
        fig1.evolve(delta=DenseDelta(np.zeros_like(fig1.transition_table())))
    with pytest.raises(TypeError, match="no field 'bogus'"):
        fsa.evolve(bogus=1)


def test_evolve_refuses_a_state_list_that_breaks_the_invariants():
    fsa = translate("F a")
    doubled = tuple(dataclasses.replace(s, initial=True) for s in fsa.states)
    with pytest.raises(InvalidAutomatonError, match="exactly one state must be initial"):
        fsa.evolve(states=doubled)


def test_copies_and_pickles_are_equal_values_with_their_own_caches():
    fsa = translate("F a & F b & F c")
    fsa.transition_table()
    assert copy.copy(fsa) is fsa and copy.deepcopy(fsa) is fsa
    back = pickle.loads(pickle.dumps(fsa))
    assert back == fsa and hash(back) == hash(fsa) and back._cache is not fsa._cache
    assert back.accepts([{"a"}, {"b", "c"}])
