"""``tlkit verify --env``: the user's environment and policy from the command line, and every bad input."""

import json

import numpy as np
import pytest

from tests.env_cli import refused, user_module
from tlkit.cli import main
from tlkit.errors import EnvError, ImportTargetError
from tlkit.objects import load_object
from verify.env.environment import parse_env_arg

LAKE = "gymnasium:FrozenLake-v1"
SPEC = "F goal & G !hole"




_module, _refused = user_module, refused


def test_frozen_lake_from_the_command_line(here, capsys):
    code = main(["verify", "--env", LAKE, "--env-arg", "is_slippery=true", "--policy", "lake.npy", "--labels",
                 "lake.toml", "--spec", SPEC, "--exact", "--episodes", "400", "--horizon", "40", "-o", "out", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == (0 if out["holds"] else 1) == 1
    assert out["episodes"] == 400 and out["source"] == LAKE and out["settings"]["env_args"] == {"is_slippery": True}
    assert out["ci"][0] <= out["exact_probability"] <= out["ci"][1]
    assert {p.name for p in (here / "out").iterdir()} == {"report.md", "report.json", "failures.json", "traces.csv",
                                                    "worst.png"}  # the worst trace's robustness step by step
    rows = (here / "out" / "traces.csv").read_text().splitlines()
    assert rows[0] == "policy,trace,accepted,robustness,length,first_accept,seed" and len(rows) == 401
    assert "robustness per trace" in (here / "out" / "report.md").read_text()


def test_a_policy_that_holds_exits_zero(here, capsys):
    name = _module(here, """
        PATH = {0: 1, 4: 1, 8: 2, 9: 2, 10: 1, 14: 2}   # down, down, right, right, down, right
        def policy(observation):
            return PATH.get(observation, 0)
    """)
    code = main(["verify", "--env", LAKE, "--env-arg", "is_slippery=false", "--policy", f"{name}:policy",
                 "--labels", "lake.toml", "--spec", SPEC, "--episodes", "30", "--exact"])
    out = capsys.readouterr().out
    assert code == 0 and "HOLDS" in out and "1.0000" in out


def test_a_labelling_module_attribute_and_a_labels_mapping(here, capsys):
    name = _module(here, """
        labels = {"goal": [15], "hole": [5, 7, 11, 12]}
        def labelling(observation, info):
            return {"goal": 1.0 if observation == 15 else -1.0, "hole": 1.0 if observation in (5, 7, 11, 12) else -1.0}
    """)
    results = []
    for labels in (f"{name}:labels", f"{name}:labelling", "lake.toml"):
        main(["verify", "--env", LAKE, "--policy", "lake.npy", "--labels", labels, "--spec", SPEC, "--episodes", "200",
              "--exact", "--json"])
        results.append(json.loads(capsys.readouterr().out))
    assert len({(r["satisfied"], r["exact_probability"], r["mean_robustness"]) for r in results}) == 1


@pytest.mark.parametrize(("body", "needles"), [
    ('return {"goal": "yes", "hole": -1.0}', ("signal 'goal' as str 'yes'", "expected a real number")),
    ('return {"goal": 1.0}', ("no signal 'hole'", "given: goal")),
    ('return [1.0, -1.0]', ("must return a mapping signal -> number, found list",)),
    ('return {"goal": float("nan"), "hole": 1.0}', ("signal 'goal' as nan", "finite")),
    ('return {"goal": True, "hole": 1.0}', ("as a bool",)),
    ('return {"goal": [1.0], "hole": 1.0}', ("signal 'goal' as list",)),
    ('return {"goal": 1 / 0, "hole": 1.0}', ("the labelling function raised ZeroDivisionError",)),
])
def test_bad_labelling_output(here, capsys, body, needles):
    name = _module(here, f"def labelling(observation, info):\n    {body}\n")
    _refused(capsys, ["verify", "--env", LAKE, "--policy", "lake.npy", "--labels", f"{name}:labelling",
                      "--spec", SPEC, "--episodes", "10", "-o", "out"], *needles)
    assert not (here / "out").exists()


@pytest.mark.parametrize(("body", "needles"), [
    ("return 7", ("returned action 7 for observation 0", "outside Discrete(4) (actions 0..3)")),
    ("return -1", ("returned action -1",)),
    ("return np.array([1, 2])", ("an array of shape (2,) for observation 0", "Discrete(4) takes one integer")),
    ("return 1.0", ("returned 1.0 (float)", "takes an integer")),
    ("return None", ("returned None (NoneType)",)),
    ("return observation / 0 if observation else [][1]", ("raised IndexError",)),
])
def test_bad_policy_output(here, capsys, body, needles):
    name = _module(here, f"import numpy as np\ndef policy(observation):\n    {body}\n")
    _refused(capsys, ["verify", "--env", LAKE, "--policy", f"{name}:policy", "--labels", "lake.toml",
                      "--spec", SPEC, "--episodes", "10", "-o", "out"], *needles)
    assert not (here / "out").exists()


def test_bad_action_tables(here, capsys):
    np.save(here / "short.npy", np.zeros(10, dtype=np.int64))
    np.save(here / "floats.npy", np.zeros(16))
    np.save(here / "wide.npy", np.zeros((16, 5), dtype=np.int64))
    np.save(here / "big.npy", np.full(16, 9))
    base = ["verify", "--env", LAKE, "--labels", "lake.toml", "--spec", SPEC, "--episodes", "10"]
    _refused(capsys, base + ["--policy", "short.npy"], "has 10 rows", "Discrete(16) has 16 observations")
    _refused(capsys, base + ["--policy", "floats.npy"], "integer actions, found dtype float64")
    _refused(capsys, base + ["--policy", "wide.npy"], "has 5 columns, the spec's automaton has 3 states")
    _refused(capsys, base + ["--policy", "big.npy"], "holds action 9, outside the action space Discrete(4)")
    _refused(capsys, base + ["--policy", "missing.npy"], "no action table file 'missing.npy'")
    (here / "junk.npy").write_text("not numpy")
    _refused(capsys, base + ["--policy", "junk.npy"], "junk.npy: not an action table")


def test_module_attribute_that_does_not_import(here, capsys):
    base = ["verify", "--env", LAKE, "--labels", "lake.toml", "--spec", SPEC, "--episodes", "10"]
    _refused(capsys, base + ["--policy", "no_such_module_xyz:policy"], "no module named 'no_such_module_xyz'",
             "current directory")
    name = _module(here, "def other(o):\n    return 0\n")
    _refused(capsys, base + ["--policy", f"{name}:policy"], f"module '{name}' has no attribute 'policy'", "other")
    broken = _module(here, "x = 1\nraise RuntimeError('boom')\n")
    _refused(capsys, base + ["--policy", f"{broken}:policy"], f"importing '{broken}' failed: RuntimeError: boom",
             f"{broken}.py, line 2")
    syntax = _module(here, "def policy(:\n")
    _refused(capsys, base + ["--policy", f"{syntax}:policy"], "SyntaxError", "line 1")
    needs = _module(here, "import no_such_dependency_xyz\n")
    _refused(capsys, base + ["--policy", f"{needs}:policy"], "No module named 'no_such_dependency_xyz'")
    _refused(capsys, base + ["--policy", "nocolon"], "expected module:attribute")
    _refused(capsys, ["verify", "--env", LAKE, "--spec", SPEC, "--labels", "no_such_module_xyz:labels", "--policy",
                      "lake.npy"],
             "no module named 'no_such_module_xyz'")


def test_labels_file_errors(here, capsys):
    (here / "far.toml").write_text("[labels]\ngoal = [15]\nhole = [5, 99]\n")
    (here / "short.toml").write_text("[labels]\ngoal = [15]\n")
    base = ["verify", "--env", LAKE, "--policy", "lake.npy", "--spec", SPEC, "--episodes", "10"]
    _refused(capsys, base + ["--labels", "far.toml"], "labels.hole[1]: 99 is not a state in [0, 16)")
    _refused(capsys, base + ["--labels", "short.toml"], "proposition 'hole', which the labels table does not label")
    _refused(capsys, base + ["--labels", "none.toml"], "no labels file 'none.toml'")
    _refused(capsys, ["verify", "--env", LAKE, "--policy", "lake.npy", "--episodes", "10", "--labels", "lake.toml",
                      "--spec", "F(goal > 0.5)"], "a labels table gives propositions only")


def test_exact_refused_without_an_explicit_model(here, capsys):
    name = _module(here, """
        def policy(observation):
            return 1 if observation[2] > 0 else 0
        def labelling(observation, info):
            return {"x": float(observation[0])}
    """)
    _refused(capsys, ["verify", "--env", "gymnasium:CartPole-v1", "--policy", f"{name}:policy", "--labels",
                      f"{name}:labelling", "--spec", "G(x < 2)", "--exact", "--episodes", "5", "-o", "out"],
             "--exact needs an explicit model", "CartPoleEnv", "exposes no env.unwrapped.P")
    assert not (here / "out").exists()
    # without --exact the same environment is verified by rollouts
    assert main(["verify", "--env", "gymnasium:CartPole-v1", "--policy", f"{name}:policy", "--labels",
                 f"{name}:labelling", "--spec", "G(x < 2.4)", "--episodes", "5"]) in (0, 1)
    capsys.readouterr()
    _refused(capsys, ["verify", "--env", "gymnasium:CartPole-v1", "--policy", "lake.npy", "--labels",
                      f"{name}:labelling", "--spec", "G(x < 2)", "--episodes", "5"],
             "observation space must be Discrete(n), found Box")
    _refused(capsys, ["verify", "--env", "gymnasium:CartPole-v1", "--policy", f"{name}:policy", "--labels",
                      "lake.toml", "--spec", "G !hole", "--episodes", "5"], "a labels table needs discrete observations")


def test_exact_refused_for_pettingzoo(here, capsys):
    name = _module(here, """
        def policy(observation):
            return 0
        def labelling(observations, infos):
            return {"d": 1.0}
    """)
    _refused(capsys, ["verify", "--env", "pettingzoo:mpe2.simple_spread_v4", "--env-arg", "N=2", "--policy",
                      f"{name}:policy", "--labels", f"{name}:labelling", "--spec", "G(d > 0)", "--horizon", "5",
                      "--exact", "--episodes", "2"], "is a PettingZoo environment, which exposes none")


def test_usage_errors(here, capsys):
    base = ["verify", "--env", LAKE, "--policy", "lake.npy", "--labels", "lake.toml", "--spec", SPEC, "--episodes", "5"]
    _refused(capsys, ["verify", "--env", LAKE, "--spec", SPEC], "--env needs --policy, --labels")
    _refused(capsys, ["verify", "--policy", "lake.npy", "--traces", "x.csv"], "go with --env ENV")
    _refused(capsys, base + ["--env-arg", "is_slippery=True"], "values are TOML literals; write true")
    _refused(capsys, base + ["--env-arg", "=3"], "--env-arg takes key=value")
    _refused(capsys, base + ["--env-arg", "wings=3"], "refuses the arguments {'wings': 3}")
    _refused(capsys, base + ["--env-arg", 'desc={"a": 1, "a": 2}'], "--env-arg desc: a list or object",
             'the key "a" is given twice')
    _refused(capsys, base + ["--env-arg", "desc=" + "[" * 100_000 + "]" * 100_000], "--env-arg desc",
             "nested too deep to read")
    _refused(capsys, base + ["--env-arg", "desc=[abc"], "--env-arg desc: a list or object", "found '[abc'")
    _refused(capsys, ["verify", "--env", "gymnasium:NoSuchEnv-v0"] + base[3:], "gymnasium:NoSuchEnv-v0")
    _refused(capsys, ["verify", "--env", "FrozenLake"] + base[3:], "--env takes gymnasium:ID")
    # simple_spread states its limit (max_cycles, read since); a bare FrozenLakeEnv states none
    bare = _module(here, """
        import gymnasium
        def make():
            return gymnasium.make("FrozenLake-v1").unwrapped
    """)
    _refused(capsys, ["verify", "--env", f"{bare}:make"] + base[3:], "states no step limit",
             "give the horizon")


def test_env_arg_values_are_toml_literals():
    assert parse_env_arg("is_slippery=true") == ("is_slippery", True)
    assert parse_env_arg("N=3") == ("N", 3)
    assert parse_env_arg("ratio=0.5") == ("ratio", 0.5)
    assert parse_env_arg('map_name="8x8"') == ("map_name", "8x8")
    assert parse_env_arg("map_name=8x8") == ("map_name", "8x8")
    assert parse_env_arg("desc=['SF', 'HG']") == ("desc", ["SF", "HG"])
    assert parse_env_arg('x={"a": 1}') == ("x", {"a": 1})
    with pytest.raises(EnvError, match="write false"):
        parse_env_arg("flag=False")


def test_load_object_forms(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_object("math:pi") == pytest.approx(3.14159265)
    assert load_object("os.path:join.__name__") == "join"
    (tmp_path / "pkg_dir").mkdir()
    (tmp_path / "pkg_dir" / "ctl.py").write_text("class A:\n    b = 3\n")
    assert load_object("pkg_dir/ctl.py:A.b") == 3
    with pytest.raises(ImportTargetError, match="no file"):
        load_object("pkg_dir/none.py:x")
    with pytest.raises(ImportTargetError, match="math:pi has no attribute 'nope'"):
        load_object("math:pi.nope")
    for bad in (":x", "math:", "math:1x", "math"):
        with pytest.raises(ImportTargetError, match="expected module:attribute"):
            load_object(bad)
