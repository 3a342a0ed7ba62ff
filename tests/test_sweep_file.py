"""Sweep files: validation naming the key at fault, cells and their ids, task planning."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from learners.runs.sweep import expand, load_sweep, parse_sweep
from learners.runs.sweep.schedule import plan_tasks
from tlkit.errors import SweepError


def _sweep(grid=None, **sweep):
    body = {"scenarios": ["paper"], "algos": ["semi"], "seeds": 2, **sweep}
    return {"sweep": body, **({"grid": grid} if grid is not None else {})}


def test_the_issue_example_expands_into_the_cross_product():
    sweep = parse_sweep(_sweep({"reward.mode": ["sparse", "dense"], "learning.alpha": [0.1, 0.5]},
                               scenarios=["paper", "paper-slip"], algos=["semi", "centralized"], seeds=20,
                               episodes=6000, verify={"episodes": 5000, "exact": True}))
    cells = expand(sweep)
    assert len(cells) == 2 * 2 * 2 * 2
    assert len({c.id for c in cells}) == 16
    first = cells[0]
    assert first.label == "paper semi reward.mode=sparse learning.alpha=0.1"
    scenario = first.build_scenario()
    assert scenario.seeds == tuple(range(20))
    assert scenario.learning_for("semi").episodes == 6000
    assert scenario.learning_for("centralized").episodes == 6000  # the per-learner override too
    assert scenario.reward.mode == "sparse" and scenario.learning.alpha == 0.1
    assert first.settings["verify"]["episodes"] == 5000
    assert cells[-1].label == "paper-slip centralized reward.mode=dense learning.alpha=0.5"
    assert cells[-1].build_scenario().slip == pytest.approx(0.1)


def test_grid_keys_reach_nested_and_per_learner_settings():
    sweep = parse_sweep(_sweep({"learning.epsilon.end": [0.0, 0.2], "learning.semi.alpha": [0.3], "grid.slip": [0.05]}))
    scenarios = [c.build_scenario() for c in expand(sweep)]
    assert [s.learning.epsilon_end for s in scenarios] == [0.0, 0.2]
    assert {s.learning_for("semi").alpha for s in scenarios} == {0.3}
    assert {s.slip for s in scenarios} == {0.05}


def test_unquoted_dotted_grid_keys_mean_the_same():
    quoted = expand(parse_sweep(_sweep({"reward.mode": ["dense"]})))
    nested = expand(parse_sweep(_sweep({"reward": {"mode": ["dense"]}})))
    assert [c.id for c in quoted] == [c.id for c in nested]


def test_no_grid_is_one_cell_per_scenario_and_learner():
    cells = expand(parse_sweep(_sweep(algos=["semi", "centralized"])))
    assert [c.label for c in cells] == ["paper semi", "paper centralized"]


def test_without_seeds_the_scenario_keeps_its_own():
    data = _sweep()
    del data["sweep"]["seeds"]
    assert expand(parse_sweep(data))[0].seeds == tuple(range(20))  # paper.toml: seeds = 20


def test_a_seed_list_is_kept_as_given():
    assert expand(parse_sweep(_sweep(seeds=[7, 3])))[0].seeds == (7, 3)


@pytest.mark.parametrize(("data", "message"), [
    ({"sweep": {"algos": ["semi"]}}, "sweep.scenarios: missing"),
    ({"grid": {}}, "sweep: missing"),
    ({**_sweep(), "other": 1}, "other: unknown key"),
    (_sweep(speed=3), "sweep.speed: unknown key"),
    (_sweep(algos=["semi", "greedy"]), "sweep.algos: must be among centralized, semi, found 'greedy'"),
    (_sweep(algos=[]), "sweep.algos: a non-empty list of names is expected"),
    (_sweep(algos=["semi", "semi"]), "sweep.algos: each name must appear once"),
    (_sweep(scenarios="paper"), "sweep.scenarios: a non-empty list of names is expected"),
    (_sweep(scenarios=["nowhere"]), "sweep.scenarios: no scenario file 'nowhere' and no built-in scenario 'nowhere'"),
    (_sweep(seeds=0), "sweep.seeds: must be >= 1, found 0"),
    (_sweep(seeds=True), "sweep.seeds: a count >= 1 or a list"),
    (_sweep(seeds=[1, 1]), "sweep.seeds: a count >= 1 or a list of distinct non-negative integers"),
    (_sweep(seeds=[-1]), "sweep.seeds: a count >= 1 or a list"),
    (_sweep(episodes=0), "sweep.episodes: must be >= 1, found 0"),
    (_sweep(episodes=1.5), "sweep.episodes: an integer is expected, found 1.5"),
    (_sweep(seeds_per_task=0), "sweep.seeds_per_task: must be >= 1"),
    (_sweep(verify={"runs": 3}), "sweep.verify.runs: unknown key"),
    (_sweep(verify={"exact": "yes"}), "sweep.verify.exact: true or false is expected, found 'yes'"),
    (_sweep(verify={"confidence": 1.0}), "sweep.verify.confidence: must be in (0.0, 1.0)"),
    (_sweep(verify={"episodes": 0}), "sweep.verify.episodes: must be >= 1"),
    (_sweep(verify=3), "sweep.verify: a table is expected, found 3"),
    (_sweep({"reward.mode": "dense"}), 'grid."reward.mode": a non-empty list of values is expected, found \'dense\''),
    (_sweep({"reward.mode": []}), 'grid."reward.mode": a non-empty list of values is expected'),
    (_sweep({"learning.alpha": [0.1, 0.1]}), 'grid."learning.alpha": each value must appear once'),
    (_sweep({"seeds": [1, 2]}), 'grid."seeds": a dotted scenario key starting with one of defaults, grid, sites'),
    (_sweep({"name": ["x"]}), 'grid."name": a dotted scenario key'),
    (_sweep({"reward..mode": ["dense"]}), 'grid."reward..mode": a dotted scenario key'),
])
def test_bad_sweep_files_name_the_key(data, message):
    with pytest.raises(SweepError) as caught:
        parse_sweep(data, source="s.toml")
    assert str(caught.value).startswith("s.toml: ")
    assert message in str(caught.value)


@pytest.mark.parametrize(("grid", "message"), [
    ({"reward.mode": ["sparse", "bogus"]},
     'grid."reward.mode" = bogus: builtin:paper: reward.mode: must be one of '),
    ({"learning.alpha": [0.5, 2.0]}, 'grid."learning.alpha" = 2.0: builtin:paper: learning.alpha: must be in'),
    ({"reward.colour": ["red"]}, "reward.colour: unknown key"),
    ({"grid.width.cells": [3]}, 'grid."grid.width.cells": grid.width is not a table in the scenario, found 5'),
])
def test_grid_values_the_scenario_refuses_name_the_grid_key(grid, message):
    with pytest.raises(SweepError) as caught:
        expand(parse_sweep(_sweep(grid), source="s.toml"))
    assert message in str(caught.value)


def test_load_sweep_resolves_scenarios_beside_the_file(tmp_path):
    scenario = (Path(__file__).resolve().parents[1] / "learners" / "scenarios" / "paper.toml").read_text()
    (tmp_path / "mine.toml").write_text(scenario.replace('name = "paper"', 'name = "mine"'))
    (tmp_path / "study.toml").write_text('[sweep]\nscenarios = ["mine.toml", "paper"]\nalgos = ["semi"]\nseeds = 1\n')
    sweep = load_sweep(tmp_path / "study.toml")
    assert sweep.scenarios == (str((tmp_path / "mine.toml").resolve()), "paper")
    assert [c.scenario_name for c in expand(sweep)] == ["mine", "paper"]


def test_load_sweep_errors(tmp_path):
    with pytest.raises(SweepError, match="cannot read the sweep file"):
        load_sweep(tmp_path / "absent.toml")
    (tmp_path / "bad.toml").write_text("[sweep\n")
    with pytest.raises(SweepError, match="bad.toml: not valid TOML"):
        load_sweep(tmp_path / "bad.toml")


@pytest.mark.parametrize("name", sorted(p.name for p in (Path(__file__).resolve().parents[1] / "learners" / "studies")
                                         .glob("*.toml")))
def test_every_shipped_study_loads_and_its_cells_build_their_scenarios(name):
    sweep = load_sweep(Path(__file__).resolve().parents[1] / "learners" / "studies" / name)
    cells = expand(sweep)
    assert cells
    for cell in (cells[0], cells[-1]):
        scenario = cell.build_scenario()
        assert scenario.learning_for(cell.algo).episodes >= 1


def test_the_shipped_ablation_study_is_valid():
    path = Path(__file__).resolve().parents[1] / "learners" / "studies" / "ablation.toml"
    cells = expand(load_sweep(path))
    assert {c.algo for c in cells} == {"centralized", "semi"}
    assert len(cells) >= 4


def test_a_changed_setting_is_a_new_cell_and_the_same_one_is_found_again():
    base = [c.id for c in expand(parse_sweep(_sweep({"learning.alpha": [0.1, 0.5]})))]
    assert base == [c.id for c in expand(parse_sweep(_sweep({"learning.alpha": [0.1, 0.5]})))]
    for changed in (_sweep({"learning.alpha": [0.1, 0.5]}, episodes=10),
                    _sweep({"learning.alpha": [0.1, 0.5]}, seeds=3),
                    _sweep({"learning.alpha": [0.1, 0.5]}, verify={"episodes": 10}),
                    _sweep({"learning.alpha": [0.1, 0.5]}, algos=["centralized"]),
                    _sweep({"learning.alpha": [0.2, 0.6]})):
        assert not set(base) & {c.id for c in expand(parse_sweep(changed))}
    # how the seeds are split is no setting: it does not change the results
    assert base == [c.id for c in expand(parse_sweep(_sweep({"learning.alpha": [0.1, 0.5]}, seeds_per_task=1)))]


@given(st.lists(st.sampled_from([0.1, 0.2, 0.3, 0.5, 0.9]), min_size=1, max_size=4, unique=True),
       st.lists(st.sampled_from(["dense", "sparse"]), min_size=1, max_size=2, unique=True), st.booleans())
def test_cells_do_not_depend_on_the_order_of_the_file(alphas, modes, swap):
    grid = {"learning.alpha": alphas, "reward.mode": modes}
    reordered = {"reward.mode": modes[::-1], "learning.alpha": alphas[::-1]} if swap else dict(reversed(grid.items()))
    cells = expand(parse_sweep(_sweep(grid)))
    assert len(cells) == len(alphas) * len(modes) == len({c.id for c in cells})
    assert {c.id for c in cells} == {c.id for c in expand(parse_sweep(_sweep(reordered)))}
    for cell in cells:  # the id is the hash of the settings, which hold the cell's own values
        changes = dict(cell.changes)
        assert cell.settings["changes"] == changes
        assert cell.settings["scenario"]["learning"]["alpha"] == changes["learning.alpha"]


@given(st.lists(st.integers(0, 50), min_size=1, max_size=12, unique=True), st.integers(1, 8),
       st.one_of(st.none(), st.integers(1, 5)), st.integers(1, 4))
def test_seed_groups_cover_each_seed_once_in_order(seeds, workers, per_task, n_cells):
    from learners.runs.sweep.cells import Cell

    cells = [Cell(f"c{k}", "paper", "semi", (), json.dumps({"scenario": {"seeds": seeds}})) for k in range(n_cells)]
    plan = plan_tasks(cells, workers, per_task)
    for cell in cells:
        groups = plan[cell.id]
        assert [s for g in groups for s in g] == seeds
        if per_task is not None:
            assert all(len(g) <= per_task for g in groups)
        else:  # the seeds shared among the workers a cell may have, in groups of at most equal size
            share = -(-workers // n_cells)
            assert len(groups) <= share
            assert all(len(g) <= -(-len(seeds) // share) for g in groups)


def test_a_shared_learning_key_reaches_learners_that_inherit_it_not_those_that_override_it():
    # paper.toml: [learning] alpha = 0.1, gamma = 0.95, epsilon = {..., end = 0.0, decay_episodes = 200};
    # [learning.centralized] alpha = 1.0, epsilon = {schedule = "linear", ..., end = 0.0, decay_episodes = 600}
    cells = expand(parse_sweep(_sweep({"learning.gamma": [0.8], "learning.alpha": [0.3],
                                       "learning.epsilon.end": [0.2]}, algos=["centralized", "semi"])))
    for cell in cells:
        scenario = cell.build_scenario()
        assert scenario.learning_for("centralized").gamma == scenario.learning_for("semi").gamma == 0.8
        assert scenario.learning_for("semi").epsilon_end == 0.2 and scenario.learning_for("semi").alpha == 0.3
        # its own choices stay, as they would with the same keys written in [learning] of the file
        assert scenario.learning_for("centralized").alpha == 1.0
        assert scenario.learning_for("centralized").epsilon_end == 0.0
    gammas = [expand(parse_sweep(_sweep({"learning.gamma": [g]}, algos=["centralized"])))[0] for g in (0.8, 0.95)]
    assert gammas[0].id != gammas[1].id
    assert gammas[0].settings["scenario"]["learning"]["centralized"]["gamma"] == 0.8
