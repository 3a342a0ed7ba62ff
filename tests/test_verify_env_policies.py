"""Policies as users have them: Stable-Baselines3 models, ONNX files, batched callables, policies trained on a
spec wrapper, and vector environments as the source of copies. The models are made here, once per session."""

import json

import gymnasium
import numpy as np
import onnx
import pytest
import torch
from onnx import TensorProto, helper
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from learners import SpecEnv
from tests.env_cli import refused, user_module
from tlkit.cli import main
from tlkit.errors import PolicyError
from verify.env.blackbox import EnvRunner, verify_env
from verify.env.environment import env_source, labelling_of, stepper
from verify.env.policies import OnnxPolicy, SB3Policy, as_policy, batched, bind, load_onnx, load_sb3

LAKE = {"goal": [15], "hole": [5, 7, 11, 12]}
SPEC = "F goal & G !hole"
ENV = "gymnasium:FrozenLake-v1"
SLIPPERY = {"is_slippery": True}
TABLE = np.array([1, 2, 1, 0, 1, 0, 1, 0, 2, 1, 1, 0, 0, 2, 2, 0])


def lake_labelling(observation, info):
    return {"goal": 1.0 if observation == 15 else -1.0, "hole": 1.0 if observation in LAKE["hole"] else -1.0}


@pytest.fixture(scope="session")
def models(tmp_path_factory):
    """A PPO and a DQN (on a SpecEnv) trained for a few hundred steps, a PPO exported to ONNX, and ONNX files
    built with onnx.helper: made once for the session."""
    torch.set_num_threads(1)
    folder = tmp_path_factory.mktemp("models")
    env = gymnasium.make("FrozenLake-v1", is_slippery=True)
    ppo = PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu",
              policy_kwargs={"net_arch": [16]})
    ppo.set_logger(Logger(None, []))  # SB3's default logger would leave an empty folder in the temp dir
    ppo.learn(256)
    ppo.save(folder / "ppo.zip")

    class Actions(torch.nn.Module):
        def __init__(self, policy):
            super().__init__()
            self.policy = policy

        def forward(self, observation):
            return self.policy(observation, deterministic=True)[0]

    torch.onnx.export(Actions(ppo.policy), torch.zeros(1), folder / "ppo.onnx", input_names=["observation"],
                      dynamic_axes={"observation": {0: "batch"}}, dynamo=False)
    spec_env = SpecEnv(gymnasium.make("FrozenLake-v1", is_slippery=True), SPEC, lake_labelling, reward="sparse")
    dqn = DQN("MultiInputPolicy", spec_env, learning_starts=50, seed=0, device="cpu", policy_kwargs={"net_arch": [16]})
    dqn.set_logger(Logger(None, []))
    dqn.learn(300)
    dqn.save(folder / "dqn_spec.zip")
    _table_onnx(folder / "table.onnx", TABLE)
    scores = np.full((16, 4), -1.0, dtype=np.float32)
    scores[np.arange(16), TABLE] = 2.0
    _scores_onnx(folder / "scores.onnx", scores)
    (folder / "garbage.onnx").write_bytes(b"not a protobuf at all")
    (folder / "garbage.zip").write_bytes(b"not a zip")
    return folder


def _table_onnx(path, table):
    """An ONNX graph: observation (int64, batch) -> Gather(table) -> action (int64, batch)."""
    values = helper.make_tensor("table", TensorProto.INT64, [table.size], table.tolist())
    node = helper.make_node("Gather", ["table", "observation"], ["action"], axis=0)
    graph = helper.make_graph([node], "lake", [helper.make_tensor_value_info("observation", TensorProto.INT64, ["batch"])],
                              [helper.make_tensor_value_info("action", TensorProto.INT64, ["batch"])], [values])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), path)


def _scores_onnx(path, scores):
    """observation (float, batch) -> Cast -> Gather(scores) -> (batch, 4) scores: the action is their argmax."""
    values = helper.make_tensor("scores", TensorProto.FLOAT, list(scores.shape), scores.ravel().tolist())
    cast = helper.make_node("Cast", ["observation"], ["index"], to=TensorProto.INT64)
    gather = helper.make_node("Gather", ["scores", "index"], ["q"], axis=0)
    graph = helper.make_graph([cast, gather], "scores",
                              [helper.make_tensor_value_info("observation", TensorProto.FLOAT, ["batch"])],
                              [helper.make_tensor_value_info("q", TensorProto.FLOAT, ["batch", 4])], [values])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)]), path)


def _same(a, b):
    assert a.aggregate.satisfied == b.aggregate.satisfied and a.settings["env_steps"] == b.settings["env_steps"]
    assert np.array_equal(a.aggregate.traces.robustness, b.aggregate.traces.robustness)


@pytest.fixture
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "lake.toml").write_text("[labels]\ngoal = [15]\nhole = [5, 7, 11, 12]\n")
    return tmp_path


_module, _refused = user_module, refused


# -- Stable-Baselines3 --------------------------------------------------------------------------------------------

def test_an_sb3_model_is_asked_in_batches_and_agrees_with_one_observation_at_a_time(models):
    model = PPO.load(models / "ppo.zip", device="cpu")
    calls = []

    def one(observation):
        calls.append(observation)
        return int(model.predict(observation, deterministic=True)[0])

    batched_report = verify_env(ENV, load_sb3("PPO", models / "ppo.zip"), SPEC, LAKE, episodes=64, seed=1, horizon=30,
                                env_args=SLIPPERY)
    single = verify_env(ENV, one, SPEC, LAKE, episodes=64, seed=1, horizon=30, env_args=SLIPPERY)
    _same(batched_report, single)
    assert len(calls) == single.settings["env_steps"]
    # the model object itself is a policy too
    _same(verify_env(ENV, model, SPEC, LAKE, episodes=64, seed=1, horizon=30, env_args=SLIPPERY), single)


def test_one_predict_per_step_for_all_copies(models):
    model = PPO.load(models / "ppo.zip", device="cpu")
    sizes = []
    original = model.predict

    def predict(observations, **options):
        sizes.append(np.shape(observations))
        return original(observations, **options)

    model.predict = predict
    verify_env(ENV, SB3Policy(model), SPEC, LAKE, episodes=32, seed=0, horizon=10, env_args=SLIPPERY)
    assert sizes[0] == (32,) and all(len(s) == 1 for s in sizes)
    assert len(sizes) <= 10  # one call per step, whatever the number of copies


def test_sb3_from_the_command_line(models, here, capsys):
    code = main(["verify", "--env", ENV, "--env-arg", "is_slippery=true", "--policy", f"sb3:PPO:{models / 'ppo.zip'}",
                 "--labels", "lake.toml", "--spec", SPEC, "--episodes", "64", "--horizon", "30", "--json"])
    out = json.loads(capsys.readouterr().out)
    reference = verify_env(ENV, PPO.load(models / "ppo.zip", device="cpu"), SPEC, LAKE, episodes=64, horizon=30,
                           env_args=SLIPPERY)
    assert code == (0 if out["holds"] else 1)
    assert out["satisfied"] == reference.aggregate.satisfied and out["settings"]["env_steps"] == reference.settings["env_steps"]


def test_sb3_bad_input(models, here, capsys):
    base = ["--env", ENV, "--labels", "lake.toml", "--spec", SPEC, "--episodes", "4", "--horizon", "5"]
    _refused(capsys, ["verify", "--policy", "sb3:NOPE:x.zip", *base], "sb3:NOPE: not a Stable-Baselines3 algorithm",
             "PPO")
    _refused(capsys, ["verify", "--policy", "sb3:PPO:missing.zip", *base], "no model file 'missing.zip'")
    _refused(capsys, ["verify", "--policy", f"sb3:PPO:{models / 'garbage.zip'}", *base],
             "not a PPO model saved by Stable-Baselines3")
    _refused(capsys, ["verify", "--policy", "sb3:model.zip", *base], "takes sb3:ALGO:PATH.zip")
    # a model of the 4x4 lake on the 8x8 one: the observations differ
    _refused(capsys, ["verify", "--policy", f"sb3:PPO:{models / 'ppo.zip'}", "--env-arg", "map_name=8x8",
                      *base[:-4], "--episodes", "4", "--horizon", "5"],
             "reads observations Discrete(16); the environment gives Discrete(64)")
    assert list(here.iterdir()) == [here / "lake.toml"]


# -- a policy trained on a SpecEnv ---------------------------------------------------------------------------------

def test_a_policy_trained_on_a_spec_env_gets_the_wrappers_observation(models):
    """No glue: the automaton state is supplied as SpecEnv supplied it, and the actions are those the model
    takes in the SpecEnv itself, episode by episode from the same seeds."""
    model = DQN.load(models / "dqn_spec.zip", device="cpu")
    report = verify_env(ENV, model, SPEC, LAKE, episodes=40, seed=4, horizon=30, env_args=SLIPPERY)
    glued = verify_env(ENV, lambda o, q: int(model.predict({"automaton": np.int64(q), "observation": o},
                                                          deterministic=True)[0]),
                       SPEC, LAKE, episodes=40, seed=4, horizon=30, env_args=SLIPPERY)
    _same(report, glued)

    import automata
    from tlkit import parse

    fsa = automata.translate(parse(SPEC))
    source = env_source(ENV, {**SLIPPERY, "max_episode_steps": 30})
    first = stepper(source, 0)
    runner = EnvRunner(source, bind(as_policy(model), first.observation_spaces, first.action_spaces, fsa.n_states),
                       labelling_of(LAKE, fsa, first), fsa, 30)
    rollouts = runner(12, np.random.default_rng(9))
    wrapped = SpecEnv(gymnasium.make("FrozenLake-v1", is_slippery=True, max_episode_steps=30), SPEC, lake_labelling,
                      reward="sparse")
    for k in range(12):
        observation, info = wrapped.reset(seed=int(rollouts.seeds[k]))
        taken = []
        for _ in range(30):
            action = int(model.predict(observation, deterministic=True)[0])
            taken.append(action)
            observation, _r, terminated, truncated, info = wrapped.step(action)
            if terminated or truncated:
                break
        made = [int(a) for a in rollouts.actions[k, :, 0] if a >= 0]
        assert made == taken[:len(made)] and len(made) >= 1


def test_a_spec_policy_for_another_automaton_is_refused(models):
    with pytest.raises(PolicyError, match=r"automaton has Discrete\(3\) states; the spec's automaton has Discrete\(2\)"):
        verify_env(ENV, DQN.load(models / "dqn_spec.zip", device="cpu"), "F goal", LAKE, episodes=2, horizon=5,
                   env_args=SLIPPERY)


def test_a_callable_declaring_the_spec_observation_space(models):
    """A plain callable trained on the wrapper says so with an observation_space attribute (tuple form here)."""
    from gymnasium import spaces

    seen = []

    def policy(observation):
        seen.append(observation)
        return int(TABLE[observation[0]])

    policy.observation_space = spaces.Tuple((spaces.Discrete(16), spaces.Discrete(3)))
    report = verify_env(ENV, policy, SPEC, LAKE, episodes=10, seed=0, horizon=20, env_args=SLIPPERY)
    _same(report, verify_env(ENV, TABLE, SPEC, LAKE, episodes=10, seed=0, horizon=20, env_args=SLIPPERY))
    assert all(isinstance(o, tuple) and isinstance(o[1], np.int64) and 0 <= o[1] < 3 for o in seen)


# -- ONNX ---------------------------------------------------------------------------------------------------------

def test_onnx_files_agree_with_their_table_and_their_sb3_model(models):
    table = verify_env(ENV, TABLE, SPEC, LAKE, episodes=64, seed=2, horizon=30, env_args=SLIPPERY)
    _same(verify_env(ENV, load_onnx(models / "table.onnx"), SPEC, LAKE, episodes=64, seed=2, horizon=30,
                     env_args=SLIPPERY), table)
    _same(verify_env(ENV, load_onnx(models / "scores.onnx"), SPEC, LAKE, episodes=64, seed=2, horizon=30,
                     env_args=SLIPPERY), table)  # scores per action: the argmax
    sb3 = verify_env(ENV, PPO.load(models / "ppo.zip", device="cpu"), SPEC, LAKE, episodes=64, seed=2, horizon=30,
                     env_args=SLIPPERY)
    _same(verify_env(ENV, load_onnx(models / "ppo.onnx"), SPEC, LAKE, episodes=64, seed=2, horizon=30,
                     env_args=SLIPPERY), sb3)


def test_onnx_from_the_command_line_and_its_bad_input(models, here, capsys):
    base = ["--env", ENV, "--env-arg", "is_slippery=true", "--labels", "lake.toml", "--spec", SPEC, "--episodes", "30",
            "--horizon", "20"]
    code = main(["verify", "--policy", f"onnx:{models / 'table.onnx'}", *base, "--json"])
    out = json.loads(capsys.readouterr().out)
    table = verify_env(ENV, TABLE, SPEC, LAKE, episodes=30, horizon=20, env_args=SLIPPERY)
    assert code == 1 and out["satisfied"] == table.aggregate.satisfied
    _refused(capsys, ["verify", "--policy", "onnx:missing.onnx", *base], "no ONNX file 'missing.onnx'")
    _refused(capsys, ["verify", "--policy", f"onnx:{models / 'garbage.onnx'}", *base],
             "not an ONNX model onnxruntime can run")
    _refused(capsys, ["verify", "--policy", "onnx:", *base], "takes onnx:PATH.onnx")


def test_an_onnx_session_object_is_a_policy(models):
    import onnxruntime

    session = onnxruntime.InferenceSession(str(models / "table.onnx"), providers=["CPUExecutionProvider"])
    policy = as_policy(session)
    assert isinstance(policy.shared.function, OnnxPolicy) and policy.shared.batched


# -- batched callables ----------------------------------------------------------------------------------------------

def test_a_batched_callable_is_called_once_per_step():
    calls = []

    @batched
    def policy(observations):
        calls.append(observations.shape)
        return TABLE[observations]

    report = verify_env(ENV, policy, SPEC, LAKE, episodes=32, seed=0, horizon=15, env_args=SLIPPERY)
    _same(report, verify_env(ENV, TABLE, SPEC, LAKE, episodes=32, seed=0, horizon=15, env_args=SLIPPERY))
    assert calls[0] == (32,) and len(calls) <= 15


def test_a_batched_callable_with_the_automaton_state():
    class Policy:
        batched = True

        def __call__(self, observations, qs):
            assert qs.shape == observations.shape and qs.dtype == np.int64
            return TABLE[observations]

    _same(verify_env(ENV, Policy(), SPEC, LAKE, episodes=8, seed=0, horizon=10, env_args=SLIPPERY),
          verify_env(ENV, TABLE, SPEC, LAKE, episodes=8, seed=0, horizon=10, env_args=SLIPPERY))


def test_a_batched_callable_must_return_one_action_per_observation():
    @batched
    def policy(observations):
        return [0]

    with pytest.raises(PolicyError, match="takes batches but returned list for a batch of 4 observations"):
        verify_env(ENV, policy, SPEC, LAKE, episodes=4, horizon=5, env_args=SLIPPERY, copies=4)


# -- vector environments ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["sync", "async"])
def test_a_gymnasium_vector_env_is_the_source_of_copies(mode):
    vector = gymnasium.make_vec("FrozenLake-v1", num_envs=4, vectorization_mode=mode, is_slippery=True)
    try:
        report = verify_env(vector, TABLE, SPEC, LAKE, episodes=20, seed=3, horizon=25)
    finally:
        vector.close()
    _same(report, verify_env(ENV, TABLE, SPEC, LAKE, episodes=20, seed=3, horizon=25, env_args=SLIPPERY))
    assert report.settings["horizon"] == 25


def test_an_sb3_vec_env_is_the_source_of_copies_and_a_wrapped_one_is_refused():
    from tlkit.errors import EnvError

    vector = DummyVecEnv([lambda: gymnasium.make("FrozenLake-v1", is_slippery=True)] * 3)
    report = verify_env(vector, TABLE, SPEC, LAKE, episodes=12, seed=5, horizon=25)
    _same(report, verify_env(ENV, TABLE, SPEC, LAKE, episodes=12, seed=5, horizon=25, env_args=SLIPPERY))
    carts = VecNormalize(DummyVecEnv([lambda: gymnasium.make("CartPole-v1")] * 2))
    with pytest.raises(EnvError, match="VecNormalize around a vector environment: the observations it changes"):
        verify_env(carts, lambda o: 0, "G(x < 2.4)", lambda o, i: {"x": float(o[0])}, episodes=2, horizon=5)


def test_a_vector_env_from_the_command_line(here, capsys):
    name = _module(here, """
        import gymnasium
        vector = gymnasium.make_vec("FrozenLake-v1", num_envs=3, vectorization_mode="sync", is_slippery=True)
    """)
    np.save(here / "lake.npy", TABLE)
    code = main(["verify", "--env", f"{name}:vector", "--policy", "lake.npy", "--labels", "lake.toml", "--spec", SPEC,
                 "--episodes", "9", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and out["episodes"] == 9 and out["horizon"] == 100  # FrozenLake's TimeLimit
