"""Reward settings and hyper-parameters: exploration schedules and validation on construction."""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from learners.model.scenario import load_scenario, parse_scenario
from learners.model.settings import Hyperparameters, RewardSettings, SiteRobustness
from tlkit.errors import ScenarioError

PAPER = tomllib.loads((resources.files("learners") / "scenarios" / "paper.toml").read_text())


def _linear(**kw):
    return Hyperparameters(epsilon_schedule="linear", epsilon_rate=None, **kw)


def test_constant_schedule_is_its_start():
    hp = Hyperparameters(epsilon_schedule="constant", epsilon_start=0.3, epsilon_end=None, epsilon_rate=None)
    assert hp.epsilons(4).tolist() == [0.3, 0.3, 0.3, 0.3]
    assert hp.epsilon_text() == "constant: eps_k = 0.3"


def test_linear_schedule_reaches_end_after_decay_episodes():
    hp = _linear(epsilon_start=1.0, epsilon_end=0.2, epsilon_decay_episodes=4)
    np.testing.assert_allclose(hp.epsilons(7), [1.0, 0.8, 0.6, 0.4, 0.2, 0.2, 0.2])


def test_exponential_schedule_is_a_per_episode_rate_with_a_floor():
    hp = Hyperparameters(epsilon_start=1.0, epsilon_end=0.05, epsilon_rate=0.99)
    eps = hp.epsilons(400)
    np.testing.assert_allclose(eps[:3], [1.0, 0.99, 0.99 ** 2])
    assert eps[298] == pytest.approx(max(0.05, 0.99 ** 298)) and eps[-1] == 0.05
    assert hp.epsilon_text() == "exponential: eps_k = max(0.05, 1 * 0.99^k)"


def test_exponential_with_zero_end_stays_geometric():
    eps = Hyperparameters(epsilon_start=0.5, epsilon_end=0.0, epsilon_rate=0.5).epsilons(5)
    np.testing.assert_allclose(eps, [0.5, 0.25, 0.125, 0.0625, 0.03125])


@given(st.floats(0, 1), st.floats(0, 1), st.floats(0.01, 1), st.integers(1, 300))
def test_exponential_matches_its_equation(start, end, rate, n):
    eps = Hyperparameters(epsilon_start=start, epsilon_end=end, epsilon_rate=rate).epsilons(n)
    for k in (0, n // 2, n - 1):
        assert eps[k] == pytest.approx(max(end, start * rate ** k), rel=1e-12, abs=1e-300)
    assert (np.diff(eps) <= 1e-15).all() or start < end


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"alpha": 7}, "alpha"), ({"alpha": 0.0}, "alpha"), ({"gamma": 2}, "gamma"), ({"gamma": 1.0}, "gamma"),
    ({"horizon": 0}, "horizon"), ({"episodes": 0}, "episodes"), ({"episodes": 2.5}, "episodes"),
    ({"q_init": math.nan}, "q_init"), ({"q_init_noise": -1.0}, "q_init_noise"), ({"memory_budget": 0}, "memory_budget"),
    ({"epsilon_start": 1.5}, "epsilon_start"), ({"epsilon_schedule": "cosine"}, "epsilon_schedule"),
    ({"epsilon_rate": 0.0}, "epsilon_rate"), ({"epsilon_rate": None}, "epsilon_rate"),
    ({"epsilon_decay_episodes": 10}, "epsilon_decay_episodes"),
    ({"epsilon_schedule": "linear", "epsilon_decay_episodes": 9}, "epsilon_rate"),
    ({"epsilon_schedule": "linear", "epsilon_rate": None}, "epsilon_decay_episodes"),
    ({"epsilon_schedule": "constant", "epsilon_rate": None}, "epsilon_end"),
])
def test_hyperparameters_refuse_bad_fields_by_name(kwargs, field):
    with pytest.raises(ScenarioError, match=f"^{field}: "):
        Hyperparameters(**kwargs)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"mode": "bogus", "rho_max": 0.0}, "mode"), ({"rho_max": 0.0}, "rho_max"), ({"rho_max": math.inf}, "rho_max"),
    ({"step_cost": -1.0}, "step_cost"), ({"shaping": "potential"}, "shaping"),
])
def test_reward_settings_refuse_bad_fields_by_name(kwargs, field):
    with pytest.raises(ScenarioError, match=f"^{field}: "):
        RewardSettings(**kwargs)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"threshold": -3.0, "metric": "taxi"}, "threshold"), ({"threshold": -3.0}, "threshold"),
    ({"threshold": 1.5}, "threshold"), ({"metric": "taxi"}, "metric"),
])
def test_site_robustness_refuses_bad_fields_by_name(kwargs, field):
    with pytest.raises(ScenarioError, match=f"^{field}: "):
        SiteRobustness(**kwargs)


def test_with_changes_validates_too():
    paper = load_scenario("paper")
    with pytest.raises(ScenarioError, match="^alpha: "):
        paper.with_changes(alpha=7)
    assert paper.with_changes(gamma=0.8).learning_for("centralized").gamma == 0.8


def _parse(epsilon, algo_epsilon=None):
    data = copy.deepcopy(PAPER)
    data["learning"]["epsilon"] = epsilon
    if algo_epsilon is not None:
        data["learning"]["centralized"]["epsilon"] = algo_epsilon
    return parse_scenario(data, source="t.toml")


def test_schedule_keys_in_toml():
    hp = _parse({"schedule": "exponential", "start": 1.0, "end": 0.0, "rate": 0.99}).learning
    assert (hp.epsilon_schedule, hp.epsilon_end, hp.epsilon_rate) == ("exponential", 0.0, 0.99)
    assert hp.to_dict()["epsilon"] == {"schedule": "exponential", "start": 1.0, "end": 0.0, "rate": 0.99}
    cen = _parse({"schedule": "linear", "start": 1.0, "end": 0.05, "decay_episodes": 100},
                 {"schedule": "constant", "start": 0.1}).learning_for("centralized")
    assert cen.epsilons(2).tolist() == [0.1, 0.1]


@pytest.mark.parametrize(("epsilon", "message"), [
    ({"decay_episodes": 5}, "learning.epsilon.decay_episodes: unknown key"),  # merged into the exponential default
    ({"schedule": "exponential", "start": 1.0, "end": 0.0}, "learning.epsilon.rate: missing"),
    ({"schedule": "exponential", "start": 1.0, "end": 0.1, "rate": 0.9, "decay_episodes": 5},
     "learning.epsilon.decay_episodes: unknown key"),
    ({"schedule": "linear", "start": 1.0, "end": 0.1}, "learning.epsilon.decay_episodes: missing"),
    ({"schedule": "linear", "start": 1.0, "end": 0.1, "decay_episodes": 5, "rate": 0.9},
     "learning.epsilon.rate: unknown key"),
    ({"schedule": "constant", "start": 1.0, "end": 0.1}, "learning.epsilon.end: unknown key"),
    ({"schedule": "exponential", "start": 1.0, "end": 0.1, "rate": 1.5}, "learning.epsilon.rate: must be in"),
])
def test_schedule_errors_name_the_key(epsilon, message):
    with pytest.raises(ScenarioError, match=message):
        _parse(epsilon)


def test_a_scenario_without_learning_or_reward_tables_has_the_dataclasses_defaults():
    # under defaults = "algorithm-1" (which paper.toml says) the parser's defaults are the
    # dataclasses' own: one place for each
    data = {k: v for k, v in copy.deepcopy(PAPER).items() if k not in ("learning", "reward")}
    assert data["defaults"] == "algorithm-1"
    scenario = parse_scenario(data)
    assert scenario.learning == Hyperparameters()
    assert scenario.learning_by_algo == {}
    assert scenario.reward == RewardSettings()
    assert parse_scenario({**data, "learning": {}, "reward": {}}).learning == Hyperparameters()


def _parse_alpha(alpha, semi_alpha=None, defaults=None):
    data = copy.deepcopy(PAPER)
    data["learning"]["alpha"] = alpha
    data["learning"]["centralized"].pop("alpha", None)
    data["learning"].setdefault("semi", {}).pop("alpha", None)
    if semi_alpha is not None:
        data["learning"]["semi"]["alpha"] = semi_alpha
    if defaults is not None:
        data["defaults"] = defaults
    return parse_scenario(data, source="t.toml")


def test_alpha_is_a_number_or_a_schedule_table():
    hp = _parse_alpha({"schedule": "linear", "start": 0.4, "end": 0.0, "decay_episodes": 4}).learning
    assert (hp.alpha, hp.alpha_schedule, hp.alpha_end, hp.alpha_decay_episodes) == (0.4, "linear", 0.0, 4)
    np.testing.assert_allclose(hp.alphas(6), [0.4, 0.3, 0.2, 0.1, 0.0, 0.0])
    assert hp.to_dict()["alpha"] == {"schedule": "linear", "start": 0.4, "end": 0.0, "decay_episodes": 4}
    assert hp.alpha_text() == "linear: alpha_k = 0.4 + (0 - 0.4) min(k / 4, 1)"
    again = parse_scenario({**copy.deepcopy(PAPER), "learning": hp.to_dict()}, source="t.toml").learning
    assert again == hp  # the file's structure reads back to the same settings
    exp = _parse_alpha({"schedule": "exponential", "start": 0.5, "end": 0.1, "rate": 0.5}).learning
    assert exp.alphas(4).tolist() == [0.5, 0.25, 0.125, 0.1]
    constant = _parse_alpha(0.3).learning
    assert constant.to_dict()["alpha"] == 0.3 and constant.alphas(3).tolist() == [0.3] * 3  # a number, as before
    assert constant.alpha_text() == "constant: alpha_k = 0.3"


def test_a_learners_alpha_table_without_a_schedule_updates_the_one_below():
    scenario = _parse_alpha({"schedule": "linear", "start": 0.4, "end": 0.0, "decay_episodes": 4},
                            semi_alpha={"end": 0.1})
    semi = scenario.learning_for("semi")
    assert (semi.alpha, semi.alpha_end, semi.alpha_decay_episodes) == (0.4, 0.1, 4)
    number = _parse_alpha({"schedule": "linear", "start": 0.4, "end": 0.0, "decay_episodes": 4}, semi_alpha=0.2)
    assert number.learning_for("semi").alpha_schedule == "constant"  # a number replaces the schedule
    assert number.learning_for("semi").alpha == 0.2


@pytest.mark.parametrize(("alpha", "message"), [
    ({"start": 0.5}, r"learning.alpha.schedule: missing \(one of constant, linear, exponential\)"),
    ({"schedule": "cosine", "start": 0.5}, "learning.alpha.schedule: must be one of"),
    ({"schedule": "linear", "start": 0.0, "end": 0.0, "decay_episodes": 4}, "learning.alpha.start: must be in"),
    ({"schedule": "linear", "start": 0.5, "end": 1.5, "decay_episodes": 4}, "learning.alpha.end: must be in"),
    ({"schedule": "linear", "start": 0.5, "end": 0.1}, "learning.alpha.decay_episodes: missing"),
    ({"schedule": "linear", "start": 0.5, "end": 0.1, "decay_episodes": 0}, "learning.alpha.decay_episodes: must be"),
    ({"schedule": "linear", "start": 0.5, "end": 0.1, "decay_episodes": 4, "rate": 0.9},
     "learning.alpha.rate: unknown key"),
    ({"schedule": "exponential", "start": 0.5, "end": 0.1, "rate": 0.0}, "learning.alpha.rate: must be in"),
    ("fast", r"learning.alpha: a number in \(0, 1\] or a table of a schedule \(constant, linear, exponential\) is expected, found .fast."),
    (True, "learning.alpha: a number in"),
])
def test_alpha_schedule_errors_name_the_key(alpha, message):
    with pytest.raises(ScenarioError, match=message):
        _parse_alpha(alpha)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"alpha_schedule": "cosine"}, "alpha_schedule"), ({"alpha_end": 0.1}, "alpha_end"),
    ({"alpha_schedule": "linear", "alpha_end": 0.1}, "alpha_decay_episodes"),
    ({"alpha_schedule": "linear", "alpha_end": -0.1, "alpha_decay_episodes": 3}, "alpha_end"),
    ({"alpha_schedule": "exponential", "alpha_end": 0.1, "alpha_rate": 1.5}, "alpha_rate"),
])
def test_hyperparameters_refuse_bad_alpha_schedules_by_name(kwargs, field):
    with pytest.raises(ScenarioError, match=f"^{field}: "):
        Hyperparameters(**kwargs)


def test_a_schedule_with_restarts_starts_again_every_restart_episodes():
    hp = _parse({"schedule": "linear", "start": 0.5, "end": 0.0, "decay_episodes": 2, "restart_episodes": 3}).learning
    assert hp.epsilons(9).tolist() == [0.5, 0.25, 0.0, 0.5, 0.25, 0.0, 0.5, 0.25, 0.0]
    # no restart within the last 3 episodes of a run: the last fall is whole, its end holds to the end
    assert hp.epsilons(11).tolist() == [0.5, 0.25, 0.0, 0.5, 0.25, 0.0, 0.5, 0.25, 0.0, 0.0, 0.0]
    assert hp.epsilons(2).tolist() == [0.5, 0.25]
    assert hp.epsilon_text() == ("linear: eps_k = 0.5 + (0 - 0.5) min(k / 2, 1), k from the last restart "
                                 "(every 3 episodes)")
    twice = _parse({"schedule": "linear", "start": 0.5, "end": 0.0, "decay_episodes": 2, "restart_episodes": 3,
                    "restarts": 1}).learning
    assert twice.epsilons(11).tolist() == [0.5, 0.25, 0.0, 0.5, 0.25] + [0.0] * 6  # one restart, then its end
    assert twice.to_dict()["epsilon"]["restarts"] == 1 and twice.epsilon_text().endswith("episodes, at most 1)")
    assert hp.to_dict()["epsilon"]["restart_episodes"] == 3
    again = parse_scenario({**copy.deepcopy(PAPER), "learning": hp.to_dict()}, source="t.toml").learning
    assert again == hp
    exp = Hyperparameters(epsilon_start=0.8, epsilon_end=0.1, epsilon_rate=0.5, epsilon_restart_episodes=2)
    assert exp.epsilons(6).tolist() == [0.8, 0.4, 0.8, 0.4, 0.8, 0.4]
    # without the key nothing changes, and the file's table has no such key (hashes of older runs stay)
    assert "restart_episodes" not in Hyperparameters().to_dict()["epsilon"]


def test_a_learners_epsilon_table_may_add_restarts_to_the_one_below():
    cen = _parse({"schedule": "linear", "start": 1.0, "end": 0.0, "decay_episodes": 4},
                 {"restart_episodes": 6}).learning_for("centralized")
    assert (cen.epsilon_decay_episodes, cen.epsilon_restart_episodes) == (4, 6)
    assert cen.epsilons(12).tolist() == [1.0, 0.75, 0.5, 0.25, 0.0, 0.0, 1.0, 0.75, 0.5, 0.25, 0.0, 0.0]


def test_a_restarting_rate_learns_again_so_its_seeds_stop_only_after_the_last_fall():
    hp = _parse_alpha({"schedule": "linear", "start": 0.4, "end": 0.0, "decay_episodes": 2,
                       "restart_episodes": 4}).learning
    assert hp.alphas(10).tolist() == pytest.approx([0.4, 0.2, 0.0, 0.0, 0.4, 0.2, 0.0, 0.0, 0.0, 0.0])
    assert hp.alphas(13).tolist() == pytest.approx([0.4, 0.2, 0.0, 0.0] * 3 + [0.0])
    assert hp.to_dict()["alpha"]["restart_episodes"] == 4
    assert hp.learning_until(10) == 6 and hp.learning_until(13) == 10 and hp.learning_until(3) == 2
    assert hp.alpha_text().endswith(", k from the last restart (every 4 episodes)")


@pytest.mark.parametrize(("epsilon", "message"), [
    ({"schedule": "constant", "start": 0.5, "restart_episodes": 4},
     "learning.epsilon.restart_episodes: unknown key"),
    ({"schedule": "linear", "start": 0.5, "end": 0.0, "decay_episodes": 4, "restart_episodes": 0},
     "learning.epsilon.restart_episodes: must be >= 1, found 0"),
    ({"schedule": "exponential", "start": 0.5, "end": 0.0, "rate": 0.9, "restart_episodes": 2.5},
     "learning.epsilon.restart_episodes: an integer is expected, found 2.5"),
    ({"schedule": "linear", "start": 0.5, "end": 0.0, "decay_episodes": 4, "restarts": 2},
     "learning.epsilon.restarts: counts restarts, so it needs restart_episodes beside it"),
    ({"schedule": "linear", "start": 0.5, "end": 0.0, "decay_episodes": 4, "restart_episodes": 5, "restarts": 0},
     "learning.epsilon.restarts: must be >= 1, found 0"),
])
def test_bad_restarts_name_the_key(epsilon, message):
    with pytest.raises(ScenarioError, match=message):
        _parse(epsilon)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"epsilon_schedule": "constant", "epsilon_end": None, "epsilon_rate": None, "epsilon_restart_episodes": 3},
     "epsilon_restart_episodes"),
    ({"epsilon_restart_episodes": 0}, "epsilon_restart_episodes"),
    ({"alpha_schedule": "linear", "alpha_end": 0.0, "alpha_decay_episodes": 3, "alpha_restart_episodes": 1.5},
     "alpha_restart_episodes"),
    ({"alpha_restart_episodes": 3}, "alpha_restart_episodes"),  # alpha is constant by default
    ({"epsilon_restarts": 2}, "epsilon_restarts"),  # without its period
    ({"epsilon_restart_episodes": 5, "epsilon_restarts": -1}, "epsilon_restarts"),
])
def test_hyperparameters_refuse_bad_restarts_by_name(kwargs, field):
    with pytest.raises(ScenarioError, match=f"^{field}: "):
        Hyperparameters(**kwargs)
