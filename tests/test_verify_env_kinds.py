"""Every environment kind or one line: AEC envs, step limits read from the environment, labellings that read the
environment or each agent, and user code that fails, exits or hangs (exit 2, never 1, nothing written)."""

import json
from pathlib import Path

import numpy as np
import pytest

from tests.env_cli import refused, user_module
from tlkit.cli import main
from tlkit.errors import EnvError, LabellingError
from verify.env.blackbox import verify_env
from verify.env.environment import env_source, step_limit

LAKE = "gymnasium:FrozenLake-v1"
SPEC = "F goal & G !hole"
SPREAD = "pettingzoo:mpe2.simple_spread_v4"
SPREAD_SPEC = "F(d0 < 0.1) & F(d1 < 0.1) & G(dmin > 0.05)"
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _example(name):
    """examples/NAME.py as a module (loaded from its file, as --policy examples/NAME.py:ATTR does)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module




_module, _refused = user_module, refused


def _nothing_written(folder):
    assert not (folder / "out").exists()


# -- AEC environments ---------------------------------------------------------------------------------------------

def test_an_aec_env_is_converted_by_pettingzoo(here, capsys):
    """mpe2's env() is AEC: converted with aec_to_parallel, it gives what parallel_env gives, episode for episode."""
    args = ["--env-arg", "N=2", "--policy", str(EXAMPLES / "spread.py") + ":policy", "--labels",
            str(EXAMPLES / "spread.py") + ":labelling", "--spec", SPREAD_SPEC, "--episodes", "6", "--horizon", "10",
            "--json"]
    code_aec = main(["verify", "--env", f"{SPREAD}:env", *args])
    aec = json.loads(capsys.readouterr().out)
    code_par = main(["verify", "--env", SPREAD, *args])
    parallel = json.loads(capsys.readouterr().out)
    assert code_aec == code_par and aec["satisfied"] == parallel["satisfied"]
    assert aec["mean_robustness"] == pytest.approx(parallel["mean_robustness"])
    assert aec["settings"]["env_kind"] == "pettingzoo"


def test_an_aec_env_that_cannot_be_parallel_is_one_line(here, capsys):
    name = _module(here, """
        def policy(observation):
            return 0
        def labelling(observations, infos):
            return {"x": 1.0}
    """)
    _refused(capsys, ["verify", "--env", "pettingzoo:pettingzoo.classic.tictactoe_v3:env", "--policy", f"{name}:policy",
                      "--labels", f"{name}:labelling", "--spec", "G x", "--episodes", "2", "--horizon", "3", "-o", "out"],
             "is a PettingZoo AEC environment that PettingZoo's aec_to_parallel cannot convert",
             "is_parallelizable", "give a ParallelEnv")
    _nothing_written(here)


# -- step limits ------------------------------------------------------------------------------------------------------

def test_step_limits_are_read_from_the_environment():
    assert step_limit(env_source(LAKE).instance, "gymnasium") == (100, "max_episode_steps")
    assert step_limit(env_source(SPREAD, {"N": 2, "max_cycles": 40}).instance, "pettingzoo") == (40, "max_cycles")
    assert step_limit(env_source(f"{SPREAD}:env", {"N": 2}).instance, "pettingzoo") == (25, "max_cycles")
    assert step_limit(env_source("gymnasium:minigrid:MiniGrid-DoorKey-5x5-v0").instance, "gymnasium") == (250, "max_steps")
    import gymnasium

    assert step_limit(gymnasium.make("FrozenLake-v1").unwrapped, "gymnasium") == (None, None)


def test_the_horizon_defaults_to_max_cycles_and_a_longer_one_raises_it():
    spread = _example("spread")

    report = verify_env(SPREAD, spread.policy, SPREAD_SPEC, spread.labelling, episodes=3, env_args={"N": 2,
                                                                                                    "max_cycles": 12})
    assert report.settings["horizon"] == 12
    longer = verify_env(SPREAD, spread.policy, "G(dmin > 0.05)", spread.labelling, episodes=2, horizon=30,
                        env_args={"N": 2, "max_cycles": 12})
    assert longer.settings["env_args"]["max_cycles"] == 30 and longer.settings["truncated_early"] == 0
    assert longer.aggregate.traces.lengths.max() == 31  # not cut at 12


def test_the_horizon_defaults_to_minigrids_max_steps_and_horizon_overrides_it():
    doorkey = _example("doorkey")

    report = verify_env(doorkey.make, doorkey.policy, "F goal", doorkey.labelling, episodes=2)
    assert report.settings["horizon"] == 250
    short = verify_env(doorkey.make, doorkey.policy, "F goal", doorkey.labelling, episodes=2, horizon=4)
    assert short.settings["horizon"] == 4 and not short.holds  # no path to the goal in 4 moves
    longer = verify_env(doorkey.make, doorkey.policy, "G !goal", doorkey.labelling, episodes=1, horizon=300)
    assert longer.settings["env_args"] == {"max_steps": 300}


# -- labellings that read the environment, or each agent -------------------------------------------------------------

def test_a_labelling_reads_the_environment_through_its_env_parameter():
    seen = []

    def labelling(observation, info, env):
        seen.append(env)
        return {"goal": 1.0 if env.unwrapped.s == 15 else -1.0, "hole": -1.0 if observation not in (5, 7, 11, 12) else 1.0}

    table = np.array([1, 2, 1, 0, 1, 0, 1, 0, 2, 1, 1, 0, 0, 2, 2, 0])
    report = verify_env(LAKE, table, SPEC, labelling, episodes=40, seed=1, horizon=30, env_args={"is_slippery": True})
    reference = verify_env(LAKE, table, SPEC, {"goal": [15], "hole": [5, 7, 11, 12]}, episodes=40, seed=1, horizon=30,
                           env_args={"is_slippery": True})
    assert report.aggregate.satisfied == reference.aggregate.satisfied
    assert np.array_equal(report.aggregate.traces.robustness, reference.aggregate.traces.robustness)
    assert len({id(env) for env in seen}) == 32  # each step's own copy
    with pytest.raises(EnvError, match="a labelling that reads the environment"):
        verify_env(LAKE, table, SPEC, labelling, episodes=2, horizon=5, exact=True)


def test_the_minigrid_doorkey_example_holds_and_its_labels_are_those_of_the_environment():
    import gymnasium

    doorkey = _example("doorkey")

    report = verify_env(doorkey.make, doorkey.policy, "F(key & F(door & F goal))", doorkey.labelling, episodes=20)
    assert report.holds and report.aggregate.satisfied == 20
    # a key is carried only after a pickup, the door is open only after a toggle, and the goal ends the episode
    env = doorkey.make()
    observation, info = env.reset(seed=3)
    assert info == {} and doorkey.labelling(observation, info, env) == {"key": -1.0, "door": -1.0, "goal": -1.0}
    history = []
    for _ in range(250):
        action = doorkey.policy(observation)
        observation, _r, terminated, truncated, info = env.step(action)
        history.append((action, doorkey.labelling(observation, info, env)))
        if terminated or truncated:
            break
    first = {name: next(i for i, (_a, labels) in enumerate(history) if labels[name] > 0) for name in ("key", "door", "goal")}
    assert history[first["key"]][0] == doorkey.PICKUP and history[first["door"]][0] == doorkey.TOGGLE
    assert first["key"] < first["door"] < first["goal"] == len(history) - 1 and terminated
    assert isinstance(gymnasium.make("MiniGrid-DoorKey-5x5-v0").unwrapped.max_steps, int)


def test_a_per_agent_labelling_from_the_command_line(here, capsys):
    """The (agent, observation, info) form: each agent's distance to each landmark, the max over agents,
    the same verdicts as the joint labelling that takes the nearest agent."""
    name = _module(here, """
        import numpy as np

        def landmark(observation, k):
            return float(np.linalg.norm(observation[4 + 2 * k:6 + 2 * k]))

        def per_agent(agent, observation, info):
            return {"d0": -landmark(observation, 0), "d1": -landmark(observation, 1)}

        def joint(observations, infos):
            return {"d0": max(-landmark(o, 0) for o in observations.values()),
                    "d1": max(-landmark(o, 1) for o in observations.values())}
    """)
    args = ["--env", SPREAD, "--env-arg", "N=2", "--policy", str(EXAMPLES / "spread.py") + ":policy", "--spec",
            "F(d0 > -0.1) & F(d1 > -0.1)", "--episodes", "8", "--horizon", "15", "--json"]
    code_agent = main(["verify", *args, "--labels", f"{name}:per_agent"])
    agent = json.loads(capsys.readouterr().out)
    code_joint = main(["verify", *args, "--labels", f"{name}:joint"])
    joint = json.loads(capsys.readouterr().out)
    assert code_agent == code_joint and agent["satisfied"] == joint["satisfied"]
    assert agent["mean_robustness"] == pytest.approx(joint["mean_robustness"])


def test_a_per_agent_labelling_serves_atoms_only_with_the_signals_it_gives():
    spread = _example("spread")

    def labelling(agent, observation, info):
        return {"d0": 1.0} if agent == "agent_0" else {"d1": 1.0}

    report = verify_env(SPREAD, spread.policy, "F(d0 > 0) & F(d1 > 0)", labelling, episodes=2, horizon=3,
                        env_args={"N": 2})
    assert report.holds

    def mute(agent, observation, info):
        return {"d0": 1.0}

    assert not verify_env(SPREAD, spread.policy, "F(d1 > 0)", mute, episodes=2, horizon=3, env_args={"N": 2}).holds


def test_a_labelling_of_another_arity_is_one_line():
    spread = _example("spread")

    with pytest.raises(LabellingError, match=r"takes \(observations, infos\[, env\]\) or, per agent"):
        verify_env(SPREAD, spread.policy, "F(d0 > 0)", lambda a, b, c, d: {}, episodes=1, horizon=2,
                   env_args={"N": 2})
    with pytest.raises(LabellingError, match=r"takes \(observation, info\[, env\]\); <lambda> takes 1"):
        verify_env(LAKE, lambda o: 0, "F goal", lambda o: {}, episodes=1, horizon=2)


# -- user code that fails, exits or hangs: exit 2 ---------------------------------------------------------------------

def test_making_the_env_fails_inside_gymnasium(here, capsys):
    _refused(capsys, ["verify", "--env", LAKE, "--env-arg", "map_name=9x9", "--policy", "lake.npy", "--labels",
                      "lake.toml", "--spec", SPEC, "--episodes", "2", "-o", "out"],
             "making gymnasium:FrozenLake-v1 with {'map_name': '9x9'} failed: KeyError: '9x9'")
    _nothing_written(here)


def test_an_env_that_fails_while_stepping(here, capsys):
    name = _module(here, """
        import gymnasium

        class Broken(gymnasium.Wrapper):
            def step(self, action):
                raise RuntimeError("the simulator lost its connection")

        def make():
            return Broken(gymnasium.make("FrozenLake-v1"))
    """)
    _refused(capsys, ["verify", "--env", f"{name}:make", "--policy", "lake.npy", "--labels", "lake.toml", "--spec",
                      SPEC, "--episodes", "2", "-o", "out"],
             "the environment (FrozenLakeEnv) failed in step: RuntimeError: the simulator lost its connection")
    _nothing_written(here)


@pytest.mark.parametrize("code", ["0", "1", "'done'"])
def test_a_policy_that_calls_sys_exit_is_an_error_not_a_verdict(here, capsys, code):
    name = _module(here, f"""
        import sys
        def policy(observation):
            sys.exit({code})
    """)
    _refused(capsys, ["verify", "--env", LAKE, "--policy", f"{name}:policy", "--labels", "lake.toml", "--spec", SPEC,
                      "--episodes", "2", "-o", "out"], f"the policy called sys.exit({code})", "a policy returns an action")
    _nothing_written(here)


def test_a_labelling_or_a_module_that_calls_sys_exit(here, capsys):
    name = _module(here, """
        import sys
        def labelling(observation, info):
            sys.exit(0)
    """)
    _refused(capsys, ["verify", "--env", LAKE, "--policy", "lake.npy", "--labels", f"{name}:labelling", "--spec",
                      "F goal", "--episodes", "2"], "the labelling function raised it called sys.exit(0)")
    exits = _module(here, "import sys\nsys.exit(0)\n")
    _refused(capsys, ["verify", "--env", LAKE, "--policy", f"{exits}:policy", "--labels", "lake.toml", "--spec", SPEC,
                      "--episodes", "2"], f"importing '{exits}' failed: SystemExit")


def test_a_policy_that_does_not_return_meets_the_policy_timeout(here, capsys):
    name = _module(here, """
        import time
        def policy(observation):
            time.sleep(30)
            return 0
    """)
    import time

    start = time.perf_counter()
    _refused(capsys, ["verify", "--env", LAKE, "--policy", f"{name}:policy", "--labels", "lake.toml", "--spec", SPEC,
                      "--episodes", "2", "--policy-timeout", "0.3", "-o", "out"],
             "the policy did not return within 0.3 s for observation 0 (--policy-timeout)")
    assert time.perf_counter() - start < 10
    _nothing_written(here)


def test_the_policy_timeout_option(here, capsys):
    base = ["verify", "--env", LAKE, "--policy", "lake.npy", "--labels", "lake.toml", "--spec", SPEC, "--episodes", "2"]
    for bad in ("0", "-1", "nan", "soon"):
        with pytest.raises(SystemExit) as exited:
            main(base + ["--policy-timeout", bad])
        err = capsys.readouterr().err
        assert exited.value.code == 2 and "--policy-timeout: expected a number of seconds" in err, err
    _refused(capsys, ["verify", "--traces", "x.csv", "--spec", SPEC, "--policy-timeout", "5"],
             "--policy-timeout", "go with --env ENV")
    # a generous default: a policy taking a little while is no error
    from verify.env.policies import DEFAULT_TIMEOUT

    assert DEFAULT_TIMEOUT >= 60


def test_a_file_that_is_not_npy_is_said_so_plainly(here, capsys):
    (here / "notes.npy").write_text("these are my notes, not an array\n")
    line = _refused(capsys, ["verify", "--env", LAKE, "--policy", "notes.npy", "--labels", "lake.toml", "--spec", SPEC,
                             "--episodes", "2"], "notes.npy: not a .npy file (an action table is saved with numpy.save)")
    assert "pickle" not in line
    np.save(here / "objects.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    line = _refused(capsys, ["verify", "--env", LAKE, "--policy", "objects.npy", "--labels", "lake.toml", "--spec",
                             SPEC, "--episodes", "2"], "objects.npy: not an action table (.npy of integers): it holds "
                                                       "Python objects")
    assert "allow_pickle" not in line
