"""The reward-curve bands over seeds: numpy's nanpercentile, bit for bit, in array operations."""

import warnings

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from learners.analysis.statistics import curve_bands

# rewards, and NaN for the episodes after a seed stopped
_values = st.one_of(st.floats(min_value=-1e6, max_value=1e6), st.just(float("nan")))


@settings(max_examples=200, deadline=None)
@given(hnp.arrays(np.float64, hnp.array_shapes(min_dims=3, max_dims=3, max_side=12), elements=_values))
def test_the_bands_are_numpys_nan_percentiles(rewards):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column
        expected = np.nanpercentile(rewards, [50, 25, 75], axis=0)
    assert np.array_equal(curve_bands(rewards), expected, equal_nan=True)


def test_a_seed_that_stopped_early_leaves_the_others_bands():
    # seed 2 stopped after episode 1: from then on the bands are those of seeds 0 and 1
    rewards = np.array([[1.0, 2.0, 3.0], [3.0, 4.0, 5.0], [5.0, np.nan, np.nan]])[:, :, None]
    bands = curve_bands(rewards)[:, :, 0]
    assert bands.tolist() == [[3.0, 3.0, 4.0], [2.0, 2.5, 3.5], [4.0, 3.5, 4.5]]
