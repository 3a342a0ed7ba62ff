"""``verify.Settings`` validates itself on construction: a library user gets tlkit's error, naming the field."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tlkit.errors import SettingsError, TlkitError
from verify.verifier import Settings


@pytest.mark.parametrize(("field", "value"), [
    ("episodes", 0), ("episodes", -5), ("episodes", 2.5), ("episodes", True), ("episodes", "100"),
    ("batch", 0), ("keep", -1), ("max_states", 0), ("max_transitions", 0), ("max_episodes", 0), ("max_steps", 0),
    ("confidence", 0.0), ("confidence", 1.0), ("confidence", math.nan), ("alpha", 0.0), ("beta", 1.5),
    ("indifference", 0.0), ("min_probability", 1.01), ("min_probability", -0.1), ("min_probability", math.inf),
])
def test_out_of_range_is_refused_naming_the_field(field, value):
    with pytest.raises(SettingsError, match=rf"Settings\.{field} must be") as caught:
        Settings(**{field: value})
    assert isinstance(caught.value, TlkitError) and repr(value) in str(caught.value)


def test_alpha_and_beta_together():
    with pytest.raises(SettingsError, match="alpha \\+ beta must be below 1"):
        Settings(alpha=0.6, beta=0.5)


def test_accepted_values():
    Settings()
    Settings(episodes=np.int64(10), min_probability=0.0, max_episodes=None, max_steps=None, keep=0)
    Settings(min_probability=1.0, confidence=np.float64(0.999), episodes=10**18)  # an Okamoto size for tiny epsilon


@given(st.integers(min_value=1, max_value=10**20), st.floats(0.001, 0.999), st.none() | st.floats(0.0, 1.0))
def test_every_value_in_range_is_accepted(episodes, confidence, probability):
    s = Settings(episodes=episodes, confidence=confidence, min_probability=probability)
    assert (s.episodes, s.confidence, s.min_probability) == (episodes, confidence, probability)
