"""Hypothesis profiles: `default` for development, `ci` (selected when CI is set) deterministic; the `here` folder of the `--env` tests."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("default", deadline=None, max_examples=100)
settings.register_profile(
    "ci", deadline=None, max_examples=100, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("ci" if os.environ.get("CI") else os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture
def here(tmp_path, monkeypatch):
    """A fresh current directory holding a labels file (lake.toml) and an action table (lake.npy) of FrozenLake 4x4."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "lake.toml").write_text("[labels]\ngoal = [15]\nhole = [5, 7, 11, 12]\n")
    np.save(tmp_path / "lake.npy", np.array([1, 2, 1, 0, 1, 0, 1, 0, 2, 1, 1, 0, 0, 2, 2, 0]))
    return tmp_path
