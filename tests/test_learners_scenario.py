"""Scenarios: the built-ins, the TOML format, and an error naming the key for every bad input."""

import copy

import pytest

import learners
from learners.model.scenario import load_scenario, parse_scenario
from tlkit.errors import ScenarioError

PAPER = load_scenario("paper").to_dict()


def test_every_public_name_imports():
    for name in learners.__all__:
        assert getattr(learners, name) is not None


def test_builtins_load_with_their_documented_shapes():
    assert set(learners.builtin_names()) >= {"paper", "paper-slip", "three-agents", "four-agents", "eight-agents"}
    sizes = {name: (s.n_agents, s.width, s.height, len(s.sites))
             for name in ("three-agents", "four-agents", "eight-agents") for s in [load_scenario(name)]}
    assert sizes == {"three-agents": (3, 6, 6, 4), "four-agents": (4, 8, 8, 5), "eight-agents": (8, 10, 10, 6)}
    paper, slip = load_scenario("paper"), load_scenario("paper-slip")
    assert (paper.slip, slip.slip) == (0.0, 0.1)
    assert paper.spec == "F a & F b & F c" and paper.agent_names == ("A1", "A2")
    assert paper.agents[0].capabilities == ("a", "c") and paper.agents[1].capabilities == ("b", "c")
    assert paper.obstacles == {"d": (2,)} and paper.sites == {"a": (3,), "b": (17,), "c": (0,)}
    assert paper.horizon == paper.learning.horizon == 50 and len(paper.seeds) == 20


def test_paper_table_sizes_are_the_papers():
    game = learners.GridGame(load_scenario("paper"))
    assert learners.CentralizedQ(game).table_entries == 80_000
    assert learners.SemiDecentralizedQ(game).table_entries == 1_600


def test_to_dict_round_trips_and_learner_overrides_apply():
    paper = load_scenario("paper")
    again = parse_scenario(paper.to_dict())
    assert again.to_dict() == paper.to_dict()
    assert paper.learning_for("centralized").alpha == 1.0 and paper.learning_for("semi").alpha == 0.1
    changed = paper.with_changes(episodes=7, seeds=[3, 4])
    assert changed.learning_for("centralized").episodes == changed.learning_for("semi").episodes == 7
    assert changed.seeds == (3, 4)


def test_toml_file_and_spec_file(tmp_path):
    import automata

    automata.save(automata.translate("F a & F b"), tmp_path / "spec.json")
    (tmp_path / "s.toml").write_text(
        'name = "mini"\nseeds = [5, 7]\n[grid]\nwidth = 3\nheight = 2\n[sites]\na = [0, 2]\nb = [[1, 0], [1, 1]]\n'
        '[[agents]]\nname = "R"\nstart = [0, 0]\ncapabilities = ["a", "b"]\n[spec]\nfile = "spec.json"\n')
    s = load_scenario(tmp_path / "s.toml")
    assert s.spec == "F a & F b" and s.spec_file == str((tmp_path / "spec.json").resolve())
    assert s.sites["b"] == (3, 4) and s.seeds == (5, 7) and s.reward.mode == "sparse"  # tlkit's defaults


def _with(change):
    data = copy.deepcopy(PAPER)
    change(data)
    return data


BAD = {
    "capability naming no site": (lambda d: d["agents"][0].update(capabilities=["a", "z"]),
                                  "agents[0].capabilities: 'z' names no site"),
    "proposition no site provides": (lambda d: d["spec"].update(formula="F a & F z"),
                                     "proposition 'z' is provided by no site"),
    "proposition no agent can serve": (lambda d: [a.update(capabilities=["a"]) for a in d["agents"]],
                                       "proposition 'b' can be served by no agent"),
    "SITE.AGENT with an incapable agent": (lambda d: d["spec"].update(formula="F b.A1"),
                                           "proposition 'b.A1' can be served by no agent"),
    "SITE.AGENT naming no agent": (lambda d: d["spec"].update(formula="F b.A9"), "'b.A9' names no agent"),
    "start on an obstacle": (lambda d: d["agents"][1].update(start=[0, 2]), "agents[1].start: [0, 2] is on obstacle d"),
    "start outside the grid": (lambda d: d["agents"][0].update(start=[5, 0]),
                               "agents[0].start: [5, 0] is outside the 5x5 grid"),
    "site on an obstacle": (lambda d: d["sites"].update(a=[0, 2]), "sites.a: [0, 2] is on obstacle d"),
    "malformed cell": (lambda d: d["sites"].update(a=[0]), "sites.a: a cell is [row, col]"),
    "unknown key": (lambda d: d["grid"].update(slipp=0.1), "grid.slipp: unknown key"),
    "slip out of range": (lambda d: d["grid"].update(slip=1.5), "grid.slip: must be in [0.0, 1.0]"),
    "weight zero": (lambda d: d["agents"][0].update(weight=0.0), "agents[0].weight: must be in (0.0, 1.0]"),
    "duplicate agent": (lambda d: d["agents"][1].update(name="A1"), "agents[1].name: agent name 'A1' is used twice"),
    "no agents": (lambda d: d.update(agents=[]), "agents: at least one agent"),
    "bad spec text": (lambda d: d["spec"].update(formula="F (a &"), "spec.formula:"),
    "predicate in spec": (lambda d: d["spec"].update(formula="F (x <= 2)"), "spec.formula: predicates"),
    "formula and file": (lambda d: d["spec"].update(file="x.json"), "spec: give exactly one"),
    "threshold above 1": (lambda d: d["grid"].update(threshold=1.5), "grid.threshold: must be in (0.0, 1.0]"),
    "unknown metric": (lambda d: d["grid"].update(metric="taxi"), "grid.metric: must be one of"),
    "threshold above 1, in [reward] as before": (lambda d: d["reward"].update(threshold=1.5),
                                                 "reward.threshold: must be in (0.0, 1.0]"),
    "unknown metric, in [reward] as before": (lambda d: d["reward"].update(metric="taxi"),
                                              "reward.metric: must be one of"),
    "threshold in [grid] and [reward]": (lambda d: (d["grid"].update(threshold=0.5), d["reward"].update(threshold=0.5)),
                                         "reward.threshold: also given as grid.threshold; keep it in [grid] only"),
    "gamma of 1": (lambda d: d["learning"].update(gamma=1.0), "learning.gamma: must be in (0.0, 1.0)"),
    "bad epsilon schedule": (lambda d: d["learning"]["epsilon"].update(schedule="cosine"),
                             "learning.epsilon.schedule: must be one of"),
    "horizon overridden per learner": (lambda d: d["learning"]["centralized"].update(horizon=3),
                                       "learning.centralized.horizon: unknown key"),
    "bad memory budget": (lambda d: d["learning"].update(memory_budget="lots"), "learning.memory_budget:"),
    "duplicate seeds": (lambda d: d.update(seeds=[1, 1]), "seeds: each seed must appear once"),
    "bool as integer": (lambda d: d["grid"].update(width=True), "grid.width: an integer is expected"),
    "missing grid": (lambda d: d.pop("grid"), "grid: missing"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_scenario_error_names_the_key(case):
    change, message = BAD[case]
    with pytest.raises(ScenarioError) as error:
        parse_scenario(_with(change), source="test.toml")
    assert message in str(error.value)
    assert str(error.value).startswith("test.toml: ")


def test_file_level_errors(tmp_path):
    with pytest.raises(ScenarioError, match="no scenario file 'nope' and no built-in"):
        load_scenario("nope")
    (tmp_path / "bad.toml").write_text("name = [\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(tmp_path / "bad.toml")
    (tmp_path / "f.toml").write_text('name = "x"\n[grid]\nwidth = 2\nheight = 1\n[sites]\na = [0, 1]\n'
                                     '[[agents]]\nname = "R"\nstart = [0, 0]\ncapabilities = ["a"]\n'
                                     '[spec]\nfile = "missing.json"\n')
    with pytest.raises(ScenarioError, match="spec.file: no FSA file"):
        load_scenario(tmp_path / "f.toml")


def test_start_already_accepting_is_refused():
    data = _with(lambda d: d["spec"].update(formula="F a") or d["agents"][0].update(start=[0, 3]))
    with pytest.raises(ScenarioError, match="accepting state already at the start"):
        learners.Product(learners.GridGame(parse_scenario(data)))


def _legacy(data):
    """The scenario as files wrote it before the site robustness moved: ``threshold``, ``metric`` in [reward]."""
    old = copy.deepcopy(data)
    old["reward"].update(threshold=old["grid"].pop("threshold", 0.5), metric=old["grid"].pop("metric", "manhattan"))
    return old


@pytest.mark.parametrize("name", ["paper", "paper-slip", "three-agents", "four-agents", "eight-agents"])
def test_reward_threshold_and_metric_of_older_files_give_the_same_scenario(name):
    new = parse_scenario(load_scenario(name).to_dict(), source="s.toml")
    old = parse_scenario(_legacy(new.to_dict()), source="s.toml")
    assert old == new
    for a, b in zip(learners.GridGame(old).team.robustness, learners.GridGame(new).team.robustness, strict=True):
        assert (a == b).all()


def test_the_site_robustness_is_the_grids_and_the_reward_does_not_carry_it():
    data = copy.deepcopy(PAPER)
    data["grid"].update(threshold=0.25, metric="geodesic")
    s = parse_scenario(data)
    assert (s.site_robustness.threshold, s.site_robustness.metric) == (0.25, "geodesic")
    assert "threshold" not in s.reward.to_dict() and "metric" not in s.reward.to_dict()
    assert s.rho_max == 0.25  # rho_max defaults to the site threshold
    assert parse_scenario(s.to_dict()) == s and s.to_dict()["grid"]["metric"] == "geodesic"
    assert parse_scenario(_legacy(s.to_dict())) == s
    different_reward = s.with_changes(reward=learners.RewardSettings("dense", step_cost=0.3, rho_max=2.0))
    for a, b in zip(learners.GridGame(s).team.robustness, learners.GridGame(different_reward).team.robustness,
                    strict=True):
        assert (a == b).all()  # the model's labels (what verify checks) do not read the reward


def test_an_env_scenarios_reward_threshold_still_sets_rho_max():
    data = load_scenario("frozenlake-two").to_dict()
    assert load_scenario("frozenlake-two").rho_max == 0.5
    data["reward"].update(threshold=0.7, metric="euclidean")
    s = parse_scenario(data)
    assert s.rho_max == 0.7 and s.reward.rho_max == 0.7
    assert parse_scenario(s.to_dict()) == s
