"""The experience ratio of two learners with its bootstrap interval, never-converged seeds censored."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from learners.analysis.convergence import first_run_of, stable_from
from learners.analysis.statistics import censored_median, median_ratio_interval


def test_median_ratio_interval_brackets_the_ratio_and_is_seeded():
    a = [10.0, 12.0, 14.0, 16.0]
    b = [4.0, 5.0, 6.0]
    est = median_ratio_interval(a, b, seed=3)
    assert est.ratio == pytest.approx(13.0 / 5.0)
    assert est.low <= est.ratio <= est.high
    assert est == median_ratio_interval(a, b, seed=3)
    # Every bootstrap median of a lies in [10, 16] and of b in [4, 6].
    assert 10 / 6 <= est.low and est.high <= 16 / 4
    assert (est.converged, est.seeds) == ((4, 3), (4, 3))
    one = median_ratio_interval([2.0], [1.0])
    assert (one.ratio, one.low, one.high) == (2.0, 2.0, 2.0)


def test_never_converged_seeds_are_censored_not_dropped():
    # Dropping the None would give median 2 / 1; censored, the median of [2, inf, inf] is inf.
    est = median_ratio_interval([2.0, None, None], [1.0, 1.0, 1.0])
    assert est.ratio == math.inf and est.high == math.inf
    assert est.converged == (1, 3)
    assert est.text().startswith("not reached by the numerator (1/3 vs 3/3 converged)")
    # One seed of three censored: the median is the larger converged value, not the mean of the two.
    assert median_ratio_interval([2.0, 4.0, None], [1.0, 1.0, 1.0]).ratio == 4.0
    assert median_ratio_interval([1.0], [None, None, 5.0]).ratio == 0.0
    both = median_ratio_interval([None], [None])
    assert both.ratio is None and (both.low, both.high) == (0.0, math.inf)
    assert both.text() == "not reached by either (0/1 vs 0/1 converged)"
    assert median_ratio_interval([1.0], [None]).text() == "not reached by the denominator (1/1 vs 0/1 converged)"
    with pytest.raises(ValueError, match="at least one seed"):
        median_ratio_interval([], [1.0])


def test_censored_median_with_exactly_half_unreached_is_not_reached():
    assert censored_median([1, 3]) == 2.0
    assert censored_median([1, None]) == math.inf
    assert censored_median([1, 2, None]) == 2.0


@given(st.lists(st.one_of(st.none(), st.integers(1, 1000)), min_size=1, max_size=15))
def test_censored_median_is_the_median_with_inf(values):
    expected = float(np.median([math.inf if v is None else v for v in values]))
    got = censored_median(values)
    assert got == expected or (math.isinf(got) and (math.isinf(expected) or math.isnan(expected)))


def test_two_convergence_rules():
    flags = np.array([
        [True, True, True, False, True, True],   # K=3: from 0; stable: from 4
        [False, True, True, True, True, True],   # both from 1
        [True, True, False, True, True, False],  # K=2: 0; never stable
        [False] * 6,                              # never
    ])
    assert first_run_of(flags, 3) == [0, 1, None, None]
    assert first_run_of(flags, 2) == [0, 1, 0, None]
    assert stable_from(flags) == [4, 1, None, None]
    assert first_run_of(flags[:, :2], 3) == [None] * 4
    with pytest.raises(ValueError, match="k must be >= 1"):
        first_run_of(flags, 0)


@given(st.lists(st.booleans(), min_size=1, max_size=30), st.integers(1, 8))
def test_first_run_of_matches_its_definition(row, k):
    expected = next((e for e in range(len(row) - k + 1) if all(row[e:e + k])), None)
    assert first_run_of(np.array([row]), k) == [expected]


@given(st.lists(st.integers(1, 1000), min_size=1, max_size=15))
def test_censored_quantiles_match_numpy_without_censoring(values):
    from learners.analysis.statistics import censored_quantiles

    np.testing.assert_allclose(censored_quantiles(values), np.percentile(values, [25, 50, 75]))


@given(st.lists(st.none() | st.integers(1, 1000), max_size=12), st.lists(st.floats(0, 1), min_size=1, max_size=4))
def test_the_results_table_reads_the_same_censored_rule(values, qs):
    # One rule for never-converged seeds: the sweep's table shows "not reached" (inf) as None.
    from learners.analysis.statistics import censored_quantiles
    from learners.runs.sweep.results import censored_quantiles as table_quantiles

    expected = [None] * len(qs) if not values else [None if math.isinf(x) else x
                                                    for x in censored_quantiles(values, qs)]
    assert table_quantiles(values, qs) == expected
