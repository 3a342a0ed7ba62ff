"""``tlkit verify RUNDIR`` end to end on runs that ``tlkit train`` really wrote.

One tiny run of the paper scenario (two seeds, 300 episodes: about a second) is trained
through the command line and verified in its own scenario, in ``paper-slip``, with exports
and reports, and against mismatched scenarios and broken files. The exact probability is
also checked against the learners package's own simulator, so that verify's reading of a
run (start cell read by the automaton, ``H`` moves, slip) is the one training used.
"""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import learners
from tlkit.cli import main
from verify.stats import clopper_pearson

KEYS = ("episodes", "satisfied", "probability", "ci", "confidence", "disagreements", "mean_robustness",
        "min_robustness", "horizon", "exact_probability", "optimal_probability")
PAPER_TOML = Path(learners.__file__).parent / "scenarios" / "paper.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("train") / "run"
    assert main(["train", "paper", "--algo", "semi", "--seeds", "2", "--episodes", "300", "-o", str(folder)]) == 0
    return folder


def _verify_json(capsys, argv):
    code = main(["verify", *argv, "--json"])
    data = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    return code, data


def _error_line(capsys, argv):
    assert main(["verify", *argv]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("tlkit verify: error: ") and "Traceback" not in err, err
    return lines[0]


def test_own_scenario_two_seeds_json_exact(run, capsys):
    code, data = _verify_json(capsys, [str(run), "--exact", "--episodes", "3000", "--seed", "3"])
    assert all(key in data for key in KEYS)
    assert [s["label"] for s in data["seeds"]] == ["seed 0", "seed 1"]
    assert data["episodes"] == 6000 and data["horizon"] == 50 and data["settings"]["scenario"] == "paper"
    summary = json.loads((run / "summary.json").read_text())
    for seed, makespan in zip(data["seeds"], summary["greedy_makespan"], strict=True):
        # no slip: every episode is the greedy one, so the chain is a path and the value 0 or 1
        assert seed["exact_probability"] == (1.0 if makespan is not None else 0.0)
        assert seed["satisfied"] == seed["episodes"] * seed["exact_probability"]
        assert seed["ci"][0] <= seed["exact_probability"] <= seed["ci"][1]
        assert seed["chain"]["states"] == (makespan + 1 if makespan is not None else seed["chain"]["states"])
        assert seed["optimal_probability"] == 1.0
    assert data["disagreements"] == 0 and code == (0 if data["satisfied"] == data["episodes"] else 1)
    weighted = [(s["mean_first_accept"], s["satisfied"]) for s in data["seeds"] if s["satisfied"]]
    if weighted:  # the aggregate's mean first accepting step is over every satisfied trace
        assert data["mean_first_accept"] == pytest.approx(sum(m * k for m, k in weighted) / sum(k for _, k in weighted))


def test_paper_slip_interval_contains_the_exact_probability(run, capsys):
    # 99.9% intervals: two seeds and the aggregate at 95% would miss now and then by chance
    code, data = _verify_json(capsys, [str(run), "--scenario", "paper-slip", "--horizon", "12", "--exact",
                                       "--episodes", "4000", "--confidence", "0.999"])
    assert data["settings"]["scenario"] == "paper-slip" and data["settings"]["slip"] == 0.1 and data["horizon"] == 12
    for seed in data["seeds"]:
        assert 0.05 < seed["exact_probability"] < 0.95  # slips matter within 12 moves (9 are needed)
        assert seed["ci"][0] <= seed["exact_probability"] <= seed["ci"][1]
        assert seed["optimal_probability"] >= seed["exact_probability"] - 1e-12
        assert seed["chain"]["states"] > 100
    assert data["ci"][0] <= data["exact_probability"] <= data["ci"][1]
    assert data["disagreements"] == 0 and code == 1  # some traces fail, and no probability was asked for


def _scenario_file(tmp_path, edit, source: Path = PAPER_TOML) -> str:
    path = tmp_path / "variant.toml"
    path.write_text(edit(source.read_text()))
    assert path.read_text() != source.read_text()
    return str(path)


def _learners_successes(policy, scenario, horizon: int, episodes: int, seed: int) -> int:
    """Accepted episodes when the learners package itself simulates ``policy`` (its own slip sampling)."""
    product = learners.Product(learners.GridGame(scenario))
    rng = np.random.default_rng(seed)
    cells, q = product.initial(episodes)
    done = product.terminal_states[q].copy()
    for _ in range(horizon):
        live = np.flatnonzero(~done)
        if live.size == 0:
            break
        step = product.step(cells[live], q[live], policy.act(cells[live], q[live]), rng)
        cells[live], q[live], done[live] = step.cells, step.q, step.terminated
    return int(product.accepting[q].sum())


def _on_site(text: str) -> str:
    """paper-slip with A2 starting on site b (which A2 serves): the automaton must read the start."""
    return text.replace("start = [0, 4]", "start = [3, 2]")


@pytest.mark.parametrize(("horizon", "start_on_b"), [(10, False), (12, False), (12, True)])
def test_exact_probability_matches_the_learners_simulator(run, capsys, tmp_path, horizon, start_on_b):
    # An off-by-one in the horizon moves the exact value by several percent (0.83 at 12 moves),
    # and so does not reading the start cell when an agent starts on a site; the learners' own
    # Monte Carlo estimate must bracket verify's exact value.
    slip = PAPER_TOML.with_name("paper-slip.toml")
    scenario = _scenario_file(tmp_path, _on_site, slip) if start_on_b else "paper-slip"
    _, data = _verify_json(capsys, [str(run), "--scenario", scenario, "--horizon", str(horizon), "--exact",
                                    "--episodes", "200"])
    for index, seed in enumerate(data["seeds"]):
        exact, episodes = seed["exact_probability"], 20_000
        policy = learners.load_policy(run, seed_index=index)
        k = _learners_successes(policy, learners.load_scenario(scenario), horizon, episodes, seed=11 + index)
        assert 0.05 < exact < 0.95 and exact in clopper_pearson(k, episodes, 0.999), (index, exact, k / episodes)


def test_exit_codes_follow_the_requested_probability(run, capsys):
    base = [str(run), "--scenario", "paper-slip", "--horizon", "12", "--episodes", "2000"]
    assert main(["verify", *base, "--min-probability", "0.5"]) == 0
    assert "HOLDS" in capsys.readouterr().out
    assert main(["verify", *base, "--min-probability", "0.99"]) == 1
    assert "DOES NOT HOLD" in capsys.readouterr().out


def test_a_policy_file_instead_of_the_run_directory(run, capsys):
    code, data = _verify_json(capsys, [str(run / "policy.npz"), "--episodes", "100"])
    assert [s["label"] for s in data["seeds"]] == ["seed 0", "seed 1"] and data["episodes"] == 200


def test_export_and_report(run, tmp_path, capsys):
    import stormpy

    from verify.storm import environment

    out, exported = tmp_path / "report", tmp_path / "prism"
    _, data = _verify_json(capsys, [str(run), "--scenario", "paper-slip", "--horizon", "12", "--episodes", "500",
                                    "--exact", "--export-prism", str(exported), "-o", str(out)])
    assert sorted(p.name for p in exported.iterdir()) == ["seed-0", "seed-1"]
    for seed in data["seeds"]:
        folder = exported / seed["label"].replace(" ", "-")
        assert {p.name for p in folder.iterdir()} == {"product.tra", "product.lab", "product.sta", "product.props",
                                                      "product.drn"}
        model = stormpy.build_model_from_drn(str(folder / "product.drn"))
        prop = stormpy.parse_properties('P=? [ F<=12 "accept" ]')[0]
        value = stormpy.model_checking(model, prop, environment=environment()).get_value(0)
        assert abs(value - seed["exact_probability"]) <= 1e-9
    assert (out / "worst.svg").read_text().startswith("<svg ")
    text = (out / "report.md").read_text()
    assert "![worst trace](worst.svg)" in text
    # Grid positions read as (row, col); every trace starts at the agents' start cells (paper.toml).
    assert "| step | position (row, col) |" in text
    assert "| 0 | (4, 0) (0, 4) |" in text
    assert json.loads((out / "report.json").read_text())["exact_probability"] == data["exact_probability"]


def test_wrong_automaton(run, capsys):
    assert "trained for automaton" in _error_line(capsys, [str(run), "--scenario", "three-agents"])


def test_unknown_scenario(run, capsys):
    assert "no built-in scenario" in _error_line(capsys, [str(run), "--scenario", "nowhere"])


def test_scenario_with_a_larger_grid(run, capsys, tmp_path):
    # same spec, hence the same automaton, but 36 cells where the policy knows 25
    wider = _scenario_file(tmp_path, lambda text: text.replace("width = 5", "width = 6").replace("height = 5",
                                                                                                 "height = 6"))
    assert "does not fit the scenario" in _error_line(capsys, [str(run), "--scenario", wider, "--episodes", "10"])


def test_scenario_with_a_third_agent(run, capsys, tmp_path):
    third = '\n[[agents]]\nname = "A3"\nstart = [2, 2]\ncapabilities = ["c"]\nweight = 0.9\n'
    more = _scenario_file(tmp_path, lambda text: text.replace("[spec]", third + "\n[spec]"))
    assert "does not fit the scenario" in _error_line(capsys, [str(run), "--scenario", more, "--episodes", "10"])


def test_unreadable_policy(run, capsys, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(run, broken)
    (broken / "policy.npz").write_bytes(b"not a zip file")
    assert "not a readable policy" in _error_line(capsys, [str(broken)])


@pytest.mark.parametrize("name", ["paper", "paper-slip"])
def test_verify_reads_the_scenarios_team(name):
    # the team verify checks a run in moves as training did (the game's transitions), and the test
    # grid teams mean the same moves, so hand-written grid policies mean what a trained one does
    from tests.grid_policies import ACTIONS, grid_team
    from verify.sources import scenario_model

    scenario = learners.load_scenario(name)
    game = learners.GridGame(scenario)
    model = scenario_model(scenario)
    assert ACTIONS == tuple(learners.ACTIONS) and model.horizon == scenario.horizon
    assert model.team.start.tolist() == game.start.tolist() and model.team.propositions == game.fsa.proposition_names
    blocked = [cell for cells in scenario.obstacles.values() for cell in cells]
    hand = grid_team(scenario.width, scenario.height, game.start, {"x": (0,)}, {"x": ()}, slip=scenario.slip,
                     obstacles=blocked)
    for agent, mine in zip(model.team.agents, hand.agents, strict=True):
        for cell in range(game.n_cells):
            for action in range(4):
                succ, prob = agent.distribution(cell, action)
                np.testing.assert_allclose(game.transition[cell, action, succ], prob, atol=1e-15)
                assert np.isclose(prob.sum(), 1.0)
                other = mine.distribution(cell, action)
                assert succ.tolist() == other[0].tolist()
                np.testing.assert_allclose(prob, other[1], atol=1e-15)
    states = np.array([[c, (c * 7) % game.n_cells] for c in range(game.n_cells)])
    product = learners.Product(game)
    assert model.valuation(states).tolist() == product.valuation(states).tolist()
    np.testing.assert_array_equal(model.proposition_robustness(states), product.proposition_robustness(states))


def test_env_scenario_run_verified_exactly(tmp_path, capsys):
    # a run of a scenario whose team is read from Gymnasium's FrozenLake: verify builds the same
    # team (learners.model.game.make_game), so --exact works, its value inside the interval, below the optimum
    folder = tmp_path / "lake"
    assert main(["train", "frozenlake-two", "--algo", "semi", "--seeds", "1", "--episodes", "200",
                 "-o", str(folder)]) == 0
    capsys.readouterr()
    _code, data = _verify_json(capsys, [str(folder), "--exact", "--horizon", "20", "--episodes", "3000",
                                        "--confidence", "0.999"])
    seed = data["seeds"][0]
    assert data["settings"]["scenario"] == "frozenlake-two" and data["horizon"] == 20
    assert seed["ci"][0] <= seed["exact_probability"] <= seed["ci"][1]
    assert seed["exact_probability"] <= seed["optimal_probability"] + 1e-12 and seed["optimal_probability"] > 0.01
    assert seed["chain"]["states"] > 1 and data["disagreements"] == 0
