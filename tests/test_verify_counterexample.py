"""The most probable violating path of an induced chain (verify.counterexample), checked by hand and by enumeration."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.sparse as sp

from verify import counterexample
from verify.counterexample import most_probable_violation

# 0 start, 1 on the way, 2 accept (absorbing), 3 trap (absorbing)
HAND = sp.csr_matrix(np.array([[0.0, 0.9, 0.0, 0.1],
                               [0.0, 0.8, 0.1, 0.1],
                               [0.0, 0.0, 1.0, 0.0],
                               [0.0, 0.0, 0.0, 1.0]]))
ACCEPT = np.array([False, False, True, False])


def test_waiting_is_the_most_probable_violation_by_hand():
    # three moves: 0-1-1-1 has 0.9 * 0.8 * 0.8 = 0.576; 0-3 (then the trap) 0.1; 0-1-3 0.09; ...
    path = most_probable_violation(HAND, ACCEPT, 3)
    assert path is not None and path.states.tolist() == [0, 1, 1, 1]
    assert path.probability == pytest.approx(0.576) and path.steps.tolist() == pytest.approx([1.0, 0.9, 0.8, 0.8])


def test_a_path_into_the_trap_stops_there():
    # with 0 -> 1 at 0.3 and the trap at 0.7 the trap wins: reported up to the trap only
    chain = sp.csr_matrix(np.array([[0.0, 0.3, 0.0, 0.7], [0.0, 0.8, 0.1, 0.1], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]))
    path = most_probable_violation(chain, ACCEPT, 5)
    assert path is not None and path.states.tolist() == [0, 3] and path.probability == pytest.approx(0.7)


def test_no_violating_path_when_every_path_accepts():
    sure = sp.csr_matrix(np.array([[0.0, 0.0, 1.0, 0.0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]))
    assert most_probable_violation(sure, ACCEPT, 4) is None
    assert most_probable_violation(sure, ACCEPT, 0).states.tolist() == [0]  # no move made: the start violates


def _brute(matrix: np.ndarray, accepting: np.ndarray, horizon: int) -> float:
    best = 0.0
    for tail in itertools.product(range(matrix.shape[0]), repeat=horizon):
        path = (0,) + tail
        if accepting[path[-1]]:
            continue
        best = max(best, math.prod(matrix[a, b] for a, b in itertools.pairwise(path)))
    return best


@pytest.mark.parametrize("kept", [True, False])
@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("horizon", [1, 2, 4, 5, 7])
def test_it_is_the_maximum_over_every_path(seed, horizon, kept, monkeypatch):
    """Every path enumerated, on random chains, with every step's predecessors kept and with them
    recomputed from checkpoints (H = 5, 7: several segments)."""
    if not kept:
        monkeypatch.setattr(counterexample, "_KEPT", 0)
    rng = np.random.default_rng(seed)
    dense = rng.random((5, 5)) * (rng.random((5, 5)) < 0.6)
    dense[np.arange(5), rng.integers(0, 5, 5)] += 0.05  # every row has an entry
    dense /= dense.sum(axis=1, keepdims=True)
    accepting = rng.random(5) < 0.4
    found = most_probable_violation(sp.csr_matrix(dense), accepting, horizon)
    expected = _brute(dense, accepting, horizon)
    if expected == 0.0:
        assert found is None
        return
    assert found is not None and found.probability == pytest.approx(expected, rel=1e-12)
    states = found.states.tolist()
    assert states[0] == 0 and math.prod(dense[a, b] for a, b in itertools.pairwise(states)) == pytest.approx(expected)
