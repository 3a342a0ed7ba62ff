"""The grid's optional stay action (``[grid] stay = true``): a fifth action that keeps the agent in place.

Off by default (the paper's game has four moves); on, both learners run it exactly as the reference
implementations, the joint optimum is searched over five actions per agent, and slip draws from the five.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import learners
from learners.analysis.optimum import optimal_makespan
from learners.model.grid import ACTIONS, STAY_ACTIONS, GridGame, grid_model_bytes, grid_moves
from learners.model.scenario import load_scenario, parse_scenario
from tests.test_learners_learning import LEARNERS, reference
from tlkit.cli import main
from tlkit.errors import ScenarioError


def _corridor(stay=None, slip=0.0):
    """A 1 x 3 corridor, b to be reached after a (``F (a & F b)``), both agents at the far end from a."""
    grid = {"width": 3, "height": 1, "slip": slip, **({} if stay is None else {"stay": stay})}
    return {"name": "corridor", "defaults": "algorithm-1", "grid": grid, "sites": {"a": [0, 0], "b": [0, 2]},
            "agents": [{"name": "A1", "start": [0, 2], "capabilities": ["a"]},
                       {"name": "A2", "start": [0, 2], "capabilities": ["b"]}],
            "spec": {"formula": "F (a & F b)"}, "seeds": [0]}


def test_stay_is_off_by_default_and_the_paper_keeps_four_actions():
    scenario = load_scenario("paper")
    assert scenario.stay is False and "stay" not in scenario.to_dict()["grid"]
    game = GridGame(scenario)
    assert game.n_actions == 4 and game.team.action_shape == (4, 4)
    assert game.team.agents[0].action_names == ACTIONS
    assert learners.SemiDecentralizedQ(game).table_entries == 1600  # the paper's 2 x 25 x 8 x 4


def test_stay_adds_a_fifth_action_that_keeps_every_agent_in_place():
    scenario = parse_scenario(_corridor(stay=True))
    assert scenario.stay is True and scenario.to_dict()["grid"]["stay"] is True
    assert parse_scenario(scenario.to_dict()).stay is True  # it round-trips
    game = GridGame(scenario)
    assert game.n_actions == 5 and game.team.action_shape == (5, 5)
    assert game.team.agents[1].action_names == STAY_ACTIONS == ("up", "down", "left", "right", "stay")
    assert_array_equal(game.moves[:, 4], np.arange(3))
    assert_array_equal(game.moves[:, :4], grid_moves(3, 1))  # the four moves keep their indices
    assert grid_model_bytes(scenario, 2) > grid_model_bytes(parse_scenario(_corridor()), 2)


def test_stay_can_shorten_the_optimum_where_a_wait_needs_it():
    # 3 x 3: A2 starts on b in the centre, where no move bumps into anything; b counts only once a holds,
    # which A1 reaches in one step. Without stay A2 must step off b and back: 2 steps; with stay, 1.
    data = {"name": "wait", "grid": {"width": 3, "height": 3}, "sites": {"a": [0, 0], "b": [1, 1]},
            "agents": [{"name": "A1", "start": [0, 1], "capabilities": ["a"]},
                       {"name": "A2", "start": [1, 1], "capabilities": ["b"]}],
            "spec": {"formula": "F (a & F b)"}}
    assert optimal_makespan(learners.Product(GridGame(parse_scenario(data)))) == 2
    data["grid"]["stay"] = True
    assert optimal_makespan(learners.Product(GridGame(parse_scenario(data)))) == 1


def test_slip_draws_from_the_five_actions():
    game = GridGame(parse_scenario(_corridor(stay=True, slip=0.5)))
    dense = game.team.agents[0].dense()  # (cell, action, next)
    assert_allclose(dense.sum(axis=2), 1.0)
    # in the middle cell, "stay" happens with 1 - 0.5 + 0.5 / 5, and up/down (walls) also keep the agent
    assert_allclose(dense[1, 4], [0.1, 0.8, 0.1])


@pytest.mark.parametrize("algo", ["semi", "centralized"])
def test_kernels_with_stay_are_exactly_the_algorithm(algo):
    product = learners.Product(GridGame(parse_scenario(_corridor(stay=True))))
    result = LEARNERS[algo](product).train(seeds=[3], episodes=25)
    Q, returns = reference(product, algo, 3, 25)
    assert_allclose(result.tables[0], Q, rtol=0, atol=1e-12)
    assert_allclose(result.episode_rewards[0], returns, atol=1e-12)
    assert result.tables.shape[-1] == (5 if algo == "semi" else 25)


def test_stay_must_be_true_or_false(tmp_path, capsys):
    with pytest.raises(ScenarioError, match=r"grid\.stay: true or false is expected, found 1$"):
        parse_scenario(_corridor(stay=1))
    path = tmp_path / "bad.toml"
    path.write_text('name = "bad"\n[grid]\nwidth = 3\nheight = 1\nstay = "yes"\n[sites]\na = [0, 0]\n'
                    '[[agents]]\nname = "R"\nstart = [0, 2]\ncapabilities = ["a"]\n[spec]\nformula = "F a"\n')
    assert main(["train", str(path), "-o", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith("grid.stay: true or false is expected, found 'yes'"), err
    assert not (tmp_path / "run").exists()
