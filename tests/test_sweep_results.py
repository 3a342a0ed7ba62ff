"""A study's table: convergence keys read by name, censored quantiles, rows, ratios; seed groups merged."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from learners import GridGame, Product, SemiDecentralizedQ, load_scenario
from learners.analysis.statistics import median_ratio_interval
from learners.runs.sweep import expand, parse_sweep
from learners.runs.sweep.results import cell_row, censored_quantiles, convergence_keys, ratios, write_csv
from learners.runs.sweep.tasks import merge, train_seeds


def _summary(**extra):
    base = {"seeds": [0, 1, 2, 3], "greedy_makespan": [9, 9, None, 10], "optimal_makespan": 9, "episodes": 50,
            "episodes_to_satisfy": [3, 5, None, 4], "steps_to_satisfy": [30, 50, None, 40],
            "episodes_to_optimal": [8, None, None, 6], "steps_to_optimal": [80, None, None, 60],
            "env_steps": 1000, "train_seconds": 0.5, "env_steps_per_seed": [1, 2, 3, 4]}
    return {**base, **extra}


def test_convergence_keys_are_found_by_name_flat_or_nested():
    summary = _summary(convergence={"k20": {"episodes_to_optimal": [1, 2, 3, 4], "note": "x"}},
                       steps_to_optimal_k20=[1, None, 3, 4], episodes_total=[1, 2, 3, 4], steps_to_x=[1, 2])
    assert convergence_keys(summary) == ["episodes_to_satisfy", "steps_to_satisfy", "episodes_to_optimal",
                                         "steps_to_optimal", "convergence.k20.episodes_to_optimal",
                                         "steps_to_optimal_k20"]


@given(st.lists(st.integers(0, 10_000), min_size=1, max_size=30), st.floats(0, 1))
def test_censored_quantiles_equal_numpy_when_every_seed_got_there(values, q):
    assert censored_quantiles(values, [q])[0] == pytest.approx(float(np.percentile(values, 100 * q)))


@given(st.lists(st.one_of(st.none(), st.integers(0, 100)), min_size=1, max_size=30))
def test_censored_quantiles_count_never_as_later_than_all(values):
    median = censored_quantiles(values, [0.5])[0]
    missing = sum(v is None for v in values)
    if 2 * missing > len(values):  # more than half never got there
        assert median is None
    if median is not None:
        finite = [v if v is not None else 10**9 for v in values]  # any later value gives the same median
        assert median == pytest.approx(float(np.percentile(finite, 50)))


def test_censored_quantiles_examples():
    assert censored_quantiles([None, None], [0.0, 0.5]) == [None, None]
    assert censored_quantiles([], [0.5]) == [None]
    assert censored_quantiles([4, None, 2], [0.0, 0.5, 1.0]) == [2.0, 4.0, None]


def test_a_row_has_settings_counts_convergence_and_verification():
    cell = expand(parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["semi"], "seeds": 4},
                               "grid": {"reward.mode": ["dense"]}}))[0]
    report = {"probability": 0.75, "ci": [0.5, 0.9], "exact_probability": 0.8, "optimal_probability": 1.0,
              "disagreements": 0, "holds": False}
    row = cell_row(cell, _summary(), report)
    assert row["cell"] == cell.id and row["scenario"] == "paper" and row["algo"] == "semi"
    assert row["reward.mode"] == "dense"
    assert (row["seeds"], row["seeds_satisfied"], row["seeds_optimal"]) == (4, 3, 2)
    assert row["episodes_to_satisfy_reached"] == 3
    assert row["episodes_to_satisfy_median"] == 4.5  # 3, 4, 5, never
    assert row["episodes_to_optimal_median"] is None  # 6, 8, never, never
    assert (row["verify_probability"], row["verify_ci_low"], row["verify_exact"]) == (0.75, 0.5, 0.8)
    assert "verify_probability" not in cell_row(cell, _summary(), None)
    table = list(csv.DictReader(io.StringIO(write_csv([row]))))
    assert table[0]["episodes_to_optimal_median"] == "" and table[0]["verify_holds"] == "false"


def test_a_row_says_whether_the_reward_design_was_aligned():
    cell = expand(parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["semi"], "seeds": 4}}))[0]
    aligned = {"checked": True, "aligned": True, "reward_optimal_makespan": 9, "optimal_makespan": 9}
    misaligned = {"checked": True, "aligned": False, "reward_optimal_makespan": 10, "optimal_makespan": 9}
    unchecked = {"checked": False, "aligned": None, "reason": "centralized product larger than 1,000 entries"}
    assert cell_row(cell, _summary(alignment=aligned), None)["reward_aligned"] is True
    assert cell_row(cell, _summary(alignment=misaligned), None)["reward_aligned"] is False
    assert cell_row(cell, _summary(alignment=unchecked), None)["reward_aligned"] is None
    assert cell_row(cell, _summary(), None)["reward_aligned"] is None  # a summary written without the check
    table = list(csv.DictReader(io.StringIO(write_csv([cell_row(cell, _summary(alignment=misaligned), None)]))))
    assert table[0]["reward_aligned"] == "false"


def test_a_summary_without_some_keys_still_makes_a_row():
    cell = expand(parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["semi"], "seeds": 2}}))[0]
    row = cell_row(cell, {"seeds": [0, 1]}, None)
    assert row["seeds"] == 2 and row["seeds_optimal"] is None
    assert not [k for k in row if k.endswith("_median")]


def test_ratios_pair_the_learners_of_each_setting_with_the_bootstrap():
    cells = expand(parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["centralized", "semi"], "seeds": 4},
                                "grid": {"reward.mode": ["dense", "sparse"]}}))
    slow = _summary(steps_to_optimal=[800, 600, 700, None])
    fast = _summary(steps_to_optimal=[100, 200, 300, 400], steps_to_satisfy=[None, None, None, None])
    summaries = {c.id: (slow if c.algo == "centralized" else fast) for c in cells}
    out = ratios(cells, summaries, ("centralized", "semi"))
    assert [(r["reward.mode"], r["key"]) for r in out] == [
        ("dense", "steps_to_satisfy"), ("dense", "steps_to_optimal"),
        ("sparse", "steps_to_satisfy"), ("sparse", "steps_to_optimal")]
    optimal = out[1]
    expected = median_ratio_interval(slow["steps_to_optimal"], fast["steps_to_optimal"])
    assert (optimal["ratio"], optimal["low"]) == pytest.approx((expected.ratio, expected.low))
    assert expected.high == float("inf") and optimal["high"] is None  # an open upper side: one seed never got there
    assert (optimal["numerator"], optimal["denominator"], optimal["numerator_reached"]) == ("centralized", "semi", 3)
    assert out[0]["ratio"] is None  # semi never satisfied stably: no ratio
    few = _summary(steps_to_optimal=[100, None, None, None])  # one seed of four got there: not reached
    assert ratios(cells, {c.id: (slow if c.algo == "centralized" else few) for c in cells},
                  ("centralized", "semi"))[1]["ratio"] is None
    assert ratios(cells, {cells[0].id: slow}, ("centralized", "semi")) == []  # a partner missing


def test_seed_groups_merge_to_the_tables_of_training_them_together():
    """The kernels' promise the sweep relies on: a seed's tables depend on its seed only."""
    cell = expand(parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["semi"], "seeds": [4, 1, 7],
                                         "episodes": 30}}))[0]
    product = Product(GridGame(cell.build_scenario()))
    merged = merge([train_seeds(cell, [4]), train_seeds(cell, [1, 7])], product)
    together = SemiDecentralizedQ(GridGame(load_scenario("paper").with_changes(episodes=30))).train([4, 1, 7])
    assert merged.seeds == (4, 1, 7)
    np.testing.assert_array_equal(merged.tables, together.tables)
    np.testing.assert_array_equal(merged.episode_rewards, together.episode_rewards)
    np.testing.assert_array_equal(merged.greedy_makespan, together.greedy_makespan)
    assert merged.episode_steps.shape == (3, 30) and merged.product is product


def test_seed_groups_that_stop_at_convergence_merge_to_training_them_together():
    # each part's history ends where its last seed stopped; merged, the shorter one is filled as the kernels fill
    # a stopped seed's episodes, and the per-seed tuples follow their seeds
    from learners.runs.rundir import known_optimum

    cell = expand(parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["semi"], "seeds": [4, 1, 16],
                                         "episodes": 1500}, "grid": {"learning.stop": ["converged"]}}))[0]
    product = Product(GridGame(cell.build_scenario()))
    parts = [train_seeds(cell, [4]), train_seeds(cell, [1, 16])]
    assert parts[0].episode_steps.shape[1] != parts[1].episode_steps.shape[1]  # they stopped at different episodes
    merged = merge(parts, product)
    learner = SemiDecentralizedQ(GridGame(cell.build_scenario()))
    together = learner.train([4, 1, 16], optimum=known_optimum(learner.product)[0])
    assert merged.seeds == (4, 1, 16) and merged.stopped_after == together.stopped_after
    assert merged.stopped_after[0] == parts[0].episode_steps.shape[1] < 1500  # seed 4 stopped, its part ended
    assert merged.kept_after == together.kept_after
    np.testing.assert_array_equal(merged.tables, together.tables)
    np.testing.assert_array_equal(merged.greedy_makespan, together.greedy_makespan)
    np.testing.assert_array_equal(merged.episode_steps, together.episode_steps)
    np.testing.assert_array_equal(merged.episode_rewards, together.episode_rewards)  # NaN where stopped, in both


def test_a_worker_of_another_tlkit_version_refuses_the_cell():
    import dataclasses
    import json

    from learners.runs.sweep.tasks import finish_cell
    from tlkit.errors import ClusterError

    cell = expand(parse_sweep({"sweep": {"scenarios": ["paper"], "algos": ["semi"], "seeds": 1, "episodes": 5}}))[0]
    settings = {**cell.settings, "tlkit": "0.0.0-other"}
    other = dataclasses.replace(cell, settings_json=json.dumps(settings))
    with pytest.raises(ClusterError, match="is for tlkit 0.0.0-other, but worker .* runs tlkit"):
        train_seeds(other, [0])
    with pytest.raises(ClusterError, match="install the same version on every worker"):
        finish_cell(other)


def test_ratio_values_are_read_from_a_tuple_or_named_fields_and_infinity_is_no_bound():
    from dataclasses import dataclass

    from learners.runs.sweep.results import _interval

    @dataclass(frozen=True)
    class Estimate:  # the shape of a ratio with named fields (ratio, low, high)
        ratio: float | None
        low: float
        high: float

    assert _interval((2.0, 1.0, 3.0)) == _interval(Estimate(2.0, 1.0, 3.0)) == (2.0, 1.0, 3.0)
    assert _interval({"ratio": 2.0, "low": 0.0, "high": float("inf")}) == (2.0, 0.0, None)
    assert _interval(Estimate(None, 0.0, float("inf"))) == (None, None, None)
    assert _interval(Estimate(float("inf"), 1.0, float("inf"))) == (None, None, None)
    assert _interval(Estimate(0.0, 0.0, 1.0)) == (None, None, None)
