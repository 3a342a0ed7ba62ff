"""``tlkit train`` through the front door: the run directory, errors as one line, Ctrl-C."""

import json

import numpy as np
import pytest

import learners
from learners.qlearning.semi import SemiDecentralizedQ
from tlkit.cli import main

SUMMARY_KEYS = {"algo", "scenario", "table_entries", "optimal_makespan", "seeds", "greedy_makespan",
                "episodes_to_satisfy", "steps_to_satisfy", "episodes_to_optimal", "env_steps", "env_steps_per_second",
                "episodes_to_satisfy_k", "steps_to_satisfy_k", "episodes_to_optimal_k", "steps_to_optimal_k",
                "convergence_k", "epsilon_schedule", "reward"}
FILES = {"summary.json", "policy.npz", "policy.json", "fsa.json", "scenario.json", "history.npz", "curves.csv",
         "curves.svg", "trajectory.svg"}


def test_train_writes_a_complete_run_directory(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "paper", "--algo", "semi", "--seeds", "3", "--episodes", "6000", "--full", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "automaton trajectory (seed 0): q0 -c/A1-> q3 -b/A2-> q6 -a/A1-> qf" in printed
    assert "to optimality, first of 20 in a row: episodes " in printed and "(3/3 converged)" in printed
    assert "epsilon linear: eps_k = 1 + (0 - 1) min(k / 200, 1)" in printed  # paper.toml's semi schedule
    assert {p.name for p in out.iterdir()} == FILES
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["algo"] == "semi" and summary["scenario"] == "paper" and summary["table_entries"] == 1600
    assert summary["optimal_makespan"] == 9 and summary["seeds"] == [0, 1, 2]
    assert summary["greedy_makespan"] == [9, 9, 9] and not summary["interrupted"]
    for s in range(3):  # the K-rule's window starts no later than the stable rule's tail
        assert summary["episodes_to_optimal_k"][s] <= summary["episodes_to_optimal"][s]
    assert summary["convergence_k"] == 20
    with np.load(out / "history.npz", allow_pickle=False) as history:
        assert history["episode_steps"].sum() == summary["env_steps"]
    header = (out / "curves.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["episode", "env_steps_median", "A1_median"] and "share_optimal" in header
    assert len((out / "curves.csv").read_text().splitlines()) == 6001
    assert (out / "curves.svg").read_text().startswith("<svg ")
    assert learners.load_policy(out, seed_index=2).seed == 2


def test_centralized_run_and_the_table_size(tmp_path):
    out = tmp_path / "c"
    assert main(["train", "paper", "--algo", "centralized", "--seeds", "2", "--episodes", "300", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["table_entries"] == 80_000 and summary["env_steps"] > 0
    assert len(summary["greedy_makespan"]) == 2


@pytest.mark.parametrize(("argv", "message"), [
    (["train", "nowhere.toml", "-o", "X"], "no scenario file 'nowhere.toml'"),
    (["train", "four-agents", "--algo", "centralized", "-o", "X"], "bytes"),
])
def test_errors_are_one_line_and_exit_2(tmp_path, capsys, argv, message):
    argv = [a if a != "X" else str(tmp_path / "run") for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_usage_errors_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["train", "paper", "--seeds", "0", "-o", str(tmp_path / "run")])
    assert exit_.value.code == 2 and "--seeds: expected a positive integer, found '0'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["train", "paper", "--memory-budget", "lots", "-o", str(tmp_path / "run")])
    assert exit_.value.code == 2 and "--memory-budget: expected a size in bytes" in capsys.readouterr().err


def test_bad_scenario_file_names_the_key(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('name = "x"\n[grid]\nwidth = 3\nheight = 3\n[sites]\na = [0, 1]\n'
                    '[[agents]]\nname = "R"\nstart = [0, 0]\ncapabilities = ["q"]\n[spec]\nformula = "F a"\n')
    assert main(["train", str(path), "-o", str(tmp_path / "run")]) == 2
    assert "agents[0].capabilities: 'q' names no site" in capsys.readouterr().err


def test_a_schedule_of_alpha_is_printed_kept_in_the_run_and_read_back(tmp_path, capsys):
    from importlib import resources

    from learners.model.scenario import parse_scenario

    text = (resources.files("learners") / "scenarios" / "paper.toml").read_text()
    path = tmp_path / "falling.toml"
    path.write_text(text.replace("\nalpha = 0.1\n", '\nalpha = { schedule = "linear", start = 0.2, end = 0.0, '
                                                     'decay_episodes = 50 }\n', 1))
    out = tmp_path / "run"
    assert main(["train", str(path), "--algo", "semi", "--seeds", "2", "--episodes", "80", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "settings: alpha linear 0.2 -> 0 over 50 episodes, gamma 0.95" in printed
    # no 200-episode window fits in 80 episodes; from episode 50 on nothing is learnt, so both seeds stop there
    assert "2 seeds x 50 episodes; 2/2 seeds stopped once their learning rate reached 0 (episode 50)" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped_after"] == [50, 50] and summary["learning_until"] == 50
    assert summary["hyperparameters"]["alpha"] == {"schedule": "linear", "start": 0.2, "end": 0.0,
                                                   "decay_episodes": 50}
    again = parse_scenario(json.loads((out / "scenario.json").read_text()), source="scenario.json").learning_for("semi")
    assert (again.alpha, again.alpha_schedule, again.alpha_end, again.alpha_decay_episodes) == (0.2, "linear", 0.0, 50)


def test_the_semi_learners_restarting_exploration_is_printed_kept_and_read_back(tmp_path, capsys):
    from importlib import resources

    from learners.model.scenario import parse_scenario

    layout = resources.files("learners") / "layouts" / "train" / "layout-0003.toml"  # no [learning] table
    out = tmp_path / "run"
    assert main(["train", str(layout), "--algo", "semi", "--seeds", "2", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert ("epsilon linear: eps_k = 0.5 + (0 - 0.5) min(k / 200, 1), k from the last restart "
            "(every 600 episodes, at most 11)") in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hyperparameters"]["epsilon"] == {"schedule": "linear", "start": 0.5, "end": 0.0,
                                                     "decay_episodes": 200, "restart_episodes": 600, "restarts": 11}
    assert summary["hyperparameters"]["episodes"] == 7200 and summary["stop"] == "converged"
    again = parse_scenario(json.loads((out / "scenario.json").read_text()), source="scenario.json").learning_for("semi")
    assert (again.epsilon_restart_episodes, again.epsilon_restarts) == (600, 11)


def test_a_bad_restart_is_one_line_naming_the_key(tmp_path, capsys):
    from importlib import resources

    text = (resources.files("learners") / "scenarios" / "paper.toml").read_text()
    line = 'epsilon = { start = 1.0, end = 0.0, schedule = "linear", decay_episodes = 200 }'
    assert line in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(line, line[:-2] + ", restarts = 2 }", 1))
    out = tmp_path / "run"
    assert main(["train", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "epsilon.restarts: counts restarts, so it needs restart_episodes beside it" in err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


def test_a_bad_schedule_of_alpha_is_one_line_naming_the_key(tmp_path, capsys):
    from importlib import resources

    text = (resources.files("learners") / "scenarios" / "paper.toml").read_text()
    path = tmp_path / "bad.toml"
    path.write_text(text.replace("\nalpha = 0.1\n", '\nalpha = { schedule = "linear", start = 0.2 }\n', 1))
    out = tmp_path / "run"
    assert main(["train", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "learning.alpha.end: missing" in err and "Traceback" not in err
    assert not out.exists()  # nothing written


def test_set_changes_a_setting_as_the_file_would_and_the_options_apply_after(tmp_path, capsys):
    from importlib import resources

    from learners.model.scenario import parse_scenario

    layout = resources.files("learners") / "layouts" / "train" / "layout-0003.toml"  # no [learning] table
    out = tmp_path / "run"
    assert main(["train", str(layout), "--seeds", "1", "--episodes", "60", "--set", "learning.semi.alpha=0.3",
                 "--set", "learning.semi.epsilon={start = 0.7}", "--set", 'reward.mode="dense"',
                 "--reward", "sparse", "-o", str(out)]) == 0
    assert "settings: alpha 0.3, gamma 0.95" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["hyperparameters"]["alpha"] == 0.3
    # an epsilon table without a schedule changes the keys of the one the learner has (tlkit's restarting fall)
    assert summary["hyperparameters"]["epsilon"] == {"schedule": "linear", "start": 0.7, "end": 0.0,
                                                     "decay_episodes": 200, "restart_episodes": 600, "restarts": 11}
    assert summary["reward"]["mode"] == "sparse"  # --reward after --set
    again = parse_scenario(json.loads((out / "scenario.json").read_text()), source="scenario.json").learning_for("semi")
    assert (again.alpha, again.epsilon_start, again.epsilon_restarts) == (0.3, 0.7, 11)


@pytest.mark.parametrize(("change", "message"), [
    ("grid.width.cells=3", '--set "grid.width.cells": grid.width is not a table in the scenario, found 5'),
    ("learning.semi.alpha=-1", "learning.semi.alpha: must be in (0.0, 1.0], found -1"),
    ("bogus.key=1", "bogus: unknown key (expected one of: name, description, defaults"),
])
def test_a_bad_set_is_one_line_naming_the_key_and_writes_nothing(tmp_path, capsys, change, message):
    out = tmp_path / "run"
    assert main(["train", "paper", "--seeds", "1", "--set", change, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize(("change", "message"), [
    ("reward.mode=sparse", "argument --set: expected a TOML value after reward.mode= (a string in quotes: "
                           "reward.mode=\"sparse\"), found 'sparse' (invalid value)"),
    ("learning.alpha", "argument --set: expected KEY=VALUE, a dotted key of the scenario file"),
    ("learning..alpha=1", "argument --set: expected KEY=VALUE"),
    ("=1", "argument --set: expected KEY=VALUE"),
])
def test_a_set_that_is_not_key_equals_toml_is_a_usage_error(tmp_path, capsys, change, message):
    out = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_:
        main(["train", "paper", "--set", change, "-o", str(out)])
    assert exit_.value.code == 2 and message in capsys.readouterr().err
    assert not out.exists()


def test_ctrl_c_leaves_a_valid_run_directory(tmp_path, monkeypatch, capsys):
    calls = []
    real = SemiDecentralizedQ._kernel

    def interrupted_after_two_chunks(*args):
        calls.append(1)
        if len(calls) > 2:
            raise KeyboardInterrupt
        real(*args)

    monkeypatch.setattr(SemiDecentralizedQ, "_kernel", staticmethod(interrupted_after_two_chunks))
    out = tmp_path / "run"
    assert main(["train", "paper", "--seeds", "2", "-o", str(out)]) == 130
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and 0 < summary["episodes"] < summary["episodes_planned"]
    assert {p.name for p in out.iterdir()} == FILES
    policy = learners.load_policy(out, seed_index=1)
    assert policy.act(np.array([[20, 4]]), np.array([0])).shape == (1, 2)
    assert "interrupted" in capsys.readouterr().out


def test_help_has_an_example(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    assert "tlkit train paper --algo semi" in capsys.readouterr().out
