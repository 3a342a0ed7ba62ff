"""What a scenario file's missing keys take: tlkit's defaults (``defaults = "tlkit"``, when the key is absent) or the
dataclasses' own (``defaults = "algorithm-1"``), and how files tlkit wrote before the key existed are read."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

import learners
from learners.model.policy import load_policy
from learners.model.scenario import builtin_names, load_scenario, parse_scenario, parse_stored_scenario
from learners.model.settings import (
    TLKIT_LEARNING,
    TLKIT_NEVER_SLIPS,
    TLKIT_REWARD,
    Hyperparameters,
    RewardSettings,
    settled_window,
)
from learners.runs.rundir import train_run
from tlkit.errors import ScenarioError

LAYOUT = Path(learners.__file__).parent / "layouts" / "train" / "layout-0000.toml"


def _layout(**top) -> dict:
    """The layout's document as written (no [learning] or [reward] table), with ``top`` added."""
    import tomllib

    return {**tomllib.loads(LAYOUT.read_text()), **top}


def test_a_file_without_learning_or_reward_tables_takes_tlkits_defaults_per_learner():
    scenario = load_scenario(LAYOUT)
    assert "learning" not in _layout() and "reward" not in _layout()
    assert scenario.reward == RewardSettings(mode="sparse", step_cost=0.05)
    semi, cen = scenario.learning_for("semi"), scenario.learning_for("centralized")
    for hp in (semi, cen):
        assert (hp.q_init, hp.crm, hp.keep, hp.gamma, hp.horizon) == (0.5, True, "best", 0.95, 50)
        assert (hp.epsilon_schedule, hp.epsilon_end) == ("linear", 0.0)
        assert hp.update == "plain" and hp.exploration == "joint"
    # the semi learner explores in short falls: from 0.5 over 200 of every 600 episodes, twelve times in its 7,200
    assert (semi.alpha, semi.trace_decay, semi.episodes) == (0.15, 1.0, 7200)
    # and, its moves never slipping, takes larger steps in the later falls: 0.15 rising to 0.6 over 1,600 episodes
    assert semi.alphas()[[0, 800, 1600, 7199]].tolist() == pytest.approx([0.15, 0.375, 0.6, 0.6])
    assert (semi.epsilon_start, semi.epsilon_decay_episodes, semi.epsilon_restart_episodes, semi.epsilon_restarts) \
        == (0.5, 200, 600, 11)
    assert semi.epsilons()[[0, 199, 200, 599, 600, 6600, 6799, 7199]].tolist() == pytest.approx(
        [0.5, 0.0025, 0.0, 0.0, 0.5, 0.5, 0.0025, 0.0])
    assert semi.epsilons(30_000)[6_800:].max() == 0.0  # a longer run explores no more after its twelfth fall
    # the settled window fits in the greedy episodes between two falls, so a seed that holds there stops first
    assert settled_window(semi.episodes) == 360 <= semi.epsilon_restart_episodes - semi.epsilon_decay_episodes
    assert (cen.alpha, cen.trace_decay, cen.episodes) == (1.0, 0.0, 6000)
    assert (cen.epsilon_start, cen.epsilon_decay_episodes, cen.epsilon_restart_episodes) == (1.0, 6000, None)
    # the values come from the one table that states them
    assert TLKIT_REWARD == {"mode": "sparse", "step_cost": 0.05}
    assert semi.alpha == TLKIT_LEARNING["semi"]["alpha"] and cen.alpha == TLKIT_LEARNING["shared"]["alpha"]
    assert (semi.alpha_schedule, semi.alpha_end, semi.alpha_decay_episodes) == tuple(
        TLKIT_NEVER_SLIPS["semi"]["alpha"][key] for key in ("schedule", "end", "decay_episodes"))
    assert (cen.alpha_schedule, cen.alphas(10).tolist()) == ("constant", [1.0] * 10)


def test_where_moves_slip_the_semi_learners_rate_stays_constant():
    semi = parse_scenario(_layout(grid={**_layout()["grid"], "slip": 0.1})).learning_for("semi")
    assert (semi.alpha, semi.alpha_schedule) == (0.15, "constant")
    assert semi.alphas(7200).max() == 0.15
    # everything else as without slip
    plain = load_scenario(LAYOUT).learning_for("semi")
    assert (semi.trace_decay, semi.episodes, semi.epsilon_restarts) == (plain.trace_decay, plain.episodes, 11)


def test_a_gymnasium_environments_moves_count_as_slipping_for_the_defaults():
    import tomllib

    data = tomllib.loads((Path(learners.__file__).parent / "scenarios" / "frozenlake-two.toml").read_text())
    data = {key: value for key, value in data.items() if key not in ("defaults", "learning", "reward")}
    data["env"]["args"] = {**data["env"]["args"], "is_slippery": False}  # not read before its team is built
    semi = parse_scenario(data).learning_for("semi")
    assert (semi.alpha, semi.alpha_schedule, semi.trace_decay) == (0.15, "constant", 1.0)


def test_a_rate_the_file_gives_wins_over_the_rising_one():
    semi = parse_scenario(_layout(learning={"semi": {"alpha": 0.3}})).learning_for("semi")
    assert (semi.alpha, semi.alpha_schedule) == (0.3, "constant")
    shared = parse_scenario(_layout(learning={"alpha": 0.4})).learning_for("semi")
    assert (shared.alpha, shared.alpha_schedule) == (0.4, "constant")
    # a table without a schedule changes the rising rate's keys
    later = parse_scenario(_layout(learning={"semi": {"alpha": {"end": 0.8}}})).learning_for("semi")
    assert (later.alpha_schedule, later.alpha, later.alpha_end, later.alpha_decay_episodes) == \
        ("linear", 0.15, 0.8, 1600)
    # the dataclasses' defaults know no rising rate
    assert parse_scenario(_layout(defaults="algorithm-1")).learning_for("semi").alpha_schedule == "constant"


def test_defaults_algorithm_1_gives_the_dataclasses_defaults():
    scenario = parse_scenario(_layout(defaults="algorithm-1"))
    assert scenario.reward == RewardSettings() and scenario.reward.mode == "dense"
    assert scenario.learning == Hyperparameters() and scenario.learning_by_algo == {}
    assert scenario.learning_for("semi") == scenario.learning_for("centralized") == Hyperparameters()


def test_a_key_the_file_gives_wins_over_both_learners_defaults():
    data = _layout(learning={"alpha": 0.2, "epsilon": {"decay_episodes": 500}, "semi": {"crm": False}},
                   reward={"step_cost": 0.0})
    scenario = parse_scenario(data)
    semi, cen = scenario.learning_for("semi"), scenario.learning_for("centralized")
    assert semi.alpha == cen.alpha == 0.2  # [learning] is for both learners, over each one's own default
    # an epsilon table without a schedule changes the keys of the schedule it would have had
    assert semi.epsilon_decay_episodes == cen.epsilon_decay_episodes == 500
    assert semi.epsilon_schedule == cen.epsilon_schedule == "linear"
    assert semi.crm is False and cen.crm is True
    assert semi.trace_decay == 1.0  # a default the file did not touch
    assert scenario.reward == RewardSettings(mode="sparse", step_cost=0.0)


def test_the_optimistic_update_does_not_take_tlkits_initial_value_but_refuses_a_given_one():
    scenario = parse_scenario(_layout(learning={"update": "optimistic"}))
    assert scenario.learning_for("semi").q_init == scenario.learning_for("centralized").q_init == 0.0
    with pytest.raises(ScenarioError, match=r"q_init: the optimistic update .* found q_init 0\.5"):
        parse_scenario(_layout(learning={"update": "optimistic", "q_init": 0.5}))


@pytest.mark.parametrize("value", ["paper", 1, ""])
def test_an_unknown_defaults_is_refused_naming_the_key(value):
    with pytest.raises(ScenarioError, match=r"^<dict>: defaults: "):
        parse_scenario(_layout(defaults=value))


def test_the_command_line_refuses_an_unknown_defaults_in_one_line(tmp_path, capsys):
    from tlkit.cli import main

    path = tmp_path / "bad.toml"
    path.write_text('defaults = "paper"\n' + LAYOUT.read_text())
    assert main(["train", str(path), "-o", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith("defaults: must be one of tlkit, algorithm-1, found 'paper'"), err
    assert not (tmp_path / "run").exists()


def test_a_written_scenario_says_algorithm_1_and_reads_back_the_same():
    scenario = load_scenario(LAYOUT)
    data = scenario.to_dict()
    assert data["defaults"] == "algorithm-1"
    assert set(data["learning"]) >= {"semi", "centralized"}  # each learner's settings written out
    again = parse_scenario(json.loads(json.dumps(data)))
    assert again.reward == scenario.reward and again.learning == scenario.learning
    assert dict(again.learning_by_algo) == dict(scenario.learning_by_algo)
    assert again.to_dict() == data


def test_a_scenario_written_before_the_key_existed_is_read_with_the_dataclasses_defaults():
    # written by the previous to_dict: every setting that differs from the dataclasses', and no "defaults"
    old = parse_scenario(_layout(defaults="algorithm-1"))
    data = old.to_dict()
    del data["defaults"]
    assert "step_cost" not in data["reward"] and "trace_decay" not in data["learning"]
    stored = parse_stored_scenario(copy.deepcopy(data))
    assert stored.reward == old.reward and stored.learning_for("semi") == old.learning_for("semi")
    as_written = parse_scenario(copy.deepcopy(data))  # read as a file a person wrote: tlkit's defaults
    assert as_written.reward.step_cost == 0.05 and as_written.learning_for("semi").trace_decay == 1.0


def test_a_run_directory_written_before_the_key_existed_still_loads(tmp_path):
    old = parse_scenario(_layout(defaults="algorithm-1", seeds=[0])).with_changes(episodes=20)
    run = tmp_path / "run"
    train_run(old, "semi", run)
    for name in ("scenario.json", "policy.json"):  # as the previous version wrote them
        document = json.loads((run / name).read_text())
        (document if name == "scenario.json" else document["scenario"]).pop("defaults")
        (run / name).write_text(json.dumps(document))
    policy = load_policy(run / "policy.npz")
    assert policy.scenario.learning_for("semi") == old.learning_for("semi")
    assert policy.scenario.reward == old.reward and policy.scenario.reward.step_cost == 0.0


def test_every_shipped_scenario_keeps_the_settings_its_results_were_measured_with():
    for name in builtin_names():
        data = __import__("tomllib").loads((Path(learners.__file__).parent / "scenarios" / f"{name}.toml").read_text())
        assert data["defaults"] == "algorithm-1", name
    four = load_scenario("four-agents")
    assert four.reward == RewardSettings(mode="sparse") and four.learning_for("semi").q_init == 0.0
    assert four.learning_for("semi").trace_decay == 0.0 and four.learning_for("semi").keep == "last"


def test_an_epsilon_table_without_a_schedule_changes_the_schedule_below_it():
    # under the dataclasses' defaults: the exponential schedule, in [learning] or in a learner's own table
    data = _layout(defaults="algorithm-1", learning={"semi": {"epsilon": {"rate": 0.99}}})
    semi = parse_scenario(data).learning_for("semi")
    assert (semi.epsilon_schedule, semi.epsilon_start, semi.epsilon_end, semi.epsilon_rate) == \
        ("exponential", 1.0, 0.05, 0.99)
    # under tlkit's: each learner's own schedule, then [learning]'s keys, then its own table's
    data = _layout(learning={"epsilon": {"end": 0.1}, "centralized": {"epsilon": {"start": 0.5}}})
    scenario = parse_scenario(data)
    semi, cen = scenario.learning_for("semi"), scenario.learning_for("centralized")
    assert (semi.epsilon_schedule, semi.epsilon_start, semi.epsilon_end, semi.epsilon_decay_episodes,
            semi.epsilon_restart_episodes) == ("linear", 0.5, 0.1, 200, 600)
    assert (cen.epsilon_schedule, cen.epsilon_start, cen.epsilon_end, cen.epsilon_decay_episodes) == \
        ("linear", 0.5, 0.1, 6000)
    # a key of another schedule is refused, naming it
    with pytest.raises(ScenarioError, match=r"learning\.semi\.epsilon\.rate: unknown key"):
        parse_scenario(_layout(learning={"semi": {"epsilon": {"rate": 0.99}}}))


def test_with_tlkits_defaults_both_learners_end_optimal_and_semi_needs_under_a_third_of_the_steps_under_both_rules():
    """Three train layouts, three seeds, each stopping as ``tlkit train``'s do: the defaults' claim in small
    (docs/studies.md, "Exploration that starts again"). Under 0.4.0's semi exploration (one fall over 1,000 of
    3,000 episodes) the stable rule's ratio here is 0.57."""
    from learners.analysis.convergence import run_metrics
    from learners.analysis.optimum import optimal_makespan
    from learners.model.grid import GridGame
    from learners.runs.rundir import LEARNERS
    from learners.spec.product import Product

    ratios: dict[str, list[float]] = {"steps_to_optimal": [], "steps_to_optimal_k": []}
    for name in ("layout-0001", "layout-0002", "layout-0005"):
        scenario = load_scenario(LAYOUT.with_name(f"{name}.toml")).with_changes(seeds=(0, 1, 2))
        game = GridGame(scenario)
        optimum = optimal_makespan(Product(game))
        medians: dict[str, dict[str, float]] = {}
        for algo in ("centralized", "semi"):
            learner = LEARNERS[algo](game)
            result = learner.train(list(scenario.seeds), stop=learner.hyperparameters.command_stop(), optimum=optimum)
            metrics = run_metrics(result, optimum)
            assert metrics["greedy_makespan"] == [optimum] * 3, (name, algo)
            medians[algo] = {key: float(np.median(metrics[key])) for key in ratios}
        for key in ratios:
            ratios[key].append(medians["semi"][key] / medians["centralized"][key])
    for key, values in ratios.items():
        assert float(np.median(values)) <= 1 / 3, (key, values)
