"""SpecMonitor and SpecEnv: a spec on real Gymnasium environments, checked by Gymnasium's own checker."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded
from gymnasium.utils.env_checker import check_env
from hypothesis import given
from hypothesis import strategies as st

import automata
from learners import SpecEnv, SpecMonitor
from learners.spec.rewards import automaton_levels
from tests.strategies import formulas, traces
from tlkit import LabellingError, parse, robustness, satisfies
from tlkit.formula import Prop

HOLES = {5, 7, 11, 12}


def lake_labels(observation, info):
    return {"goal": 1.0 if observation == 15 else -1.0, "hole": 1.0 if observation in HOLES else -1.0}


def lake(spec="F goal & G !hole", labelling=lake_labels, **kwargs):
    return SpecEnv(gym.make("FrozenLake-v1", is_slippery=False), spec, labelling, **kwargs)


def checked(env):
    """Run Gymnasium's checker; return its warnings other than 'this is a wrapper'."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    return [str(w.message) for w in caught if "different from the unwrapped" not in str(w.message)
            and "SwigPy" not in str(w.message) and "swigvarlink" not in str(w.message)]


# -- conformance -----------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["dict", "tuple"])
def test_frozen_lake_passes_the_gymnasium_checker(kind):
    env = SpecEnv(gym.make("FrozenLake-v1"), "F goal & G !hole", lake_labels, observation=kind)
    assert checked(env) == []
    inner = env.env.observation_space
    expected = (gym.spaces.Dict({"observation": inner, "automaton": gym.spaces.Discrete(3)}) if kind == "dict"
                else gym.spaces.Tuple((inner, gym.spaces.Discrete(3))))
    assert env.observation_space == expected


def test_cliff_walking_passes_the_gymnasium_checker():
    env = SpecEnv(gym.make("CliffWalking-v1"), "F goal", lambda o, i: {"goal": 1.0 if o == 47 else -1.0})
    assert checked(env) == []


def test_a_continuous_environment_with_predicates_passes_the_checker():
    env = SpecEnv(gym.make("MountainCar-v0"), "F(x >= 0.5) & G(v > -0.07)",
                  lambda o, i: {"x": o[0], "v": o[1]}, reward="dense")
    assert checked(env) == []
    observation, info = env.reset(seed=3)
    assert set(info["robustness"]) == {"x >= 0.5", "v > -0.07"}
    x = float(observation["observation"][0])
    assert info["robustness"]["x >= 0.5"] == pytest.approx(x - 0.5)


def test_the_spec_may_be_a_formula_or_an_automaton():
    fsa = automata.translate("F goal & G !hole")
    for spec in ("F goal & G !hole", parse("F goal & G !hole"), fsa):
        env = lake(spec)
        env.reset(seed=0)
        assert env.monitor.fsa == fsa


# -- semantics -------------------------------------------------------------------------------
def test_the_shortest_path_reaches_acceptance_and_pays_one_sparse_reward():
    env = lake(reward="sparse")
    _, info = env.reset(seed=0)
    rewards, infos = [], []
    for action in (1, 1, 2, 1, 2, 2):  # down, down, right, down, right, right
        observation, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        infos.append(info)
    assert rewards == [0.0] * 5 + [1.0]
    assert terminated and not truncated
    assert infos[-1]["accepting"] and infos[-1]["valuation"] == ("goal",)
    assert [i["accepting"] for i in infos[:-1]] == [False] * 5
    assert observation["automaton"] == env.monitor.fsa.state_id("q1")
    assert infos[-1]["env_reward"] == 1.0


def test_a_hole_sends_the_automaton_to_the_trap_and_ends_the_episode():
    env = lake()
    env.reset(seed=0)
    env.step(2)  # right, onto 1
    observation, reward, terminated, _, info = env.step(1)  # down, into hole 5
    assert terminated and info["valuation"] == ("hole",)
    assert observation["automaton"] == env.monitor.fsa.trap
    assert reward == -1.0  # dense: min(goal, !hole) = min(-1, -1)


def test_the_automaton_reads_the_reset_observation():
    # "a" holds on the start cell only: F a is satisfied by the reset observation alone.
    env = lake("F a", lambda o, i: {"a": 1.0 if o == 0 else -1.0})
    observation, info = env.reset(seed=0)
    assert info["accepting"] and info["valuation"] == ("a",)
    assert observation["automaton"] == env.monitor.fsa.accepting_sink
    # The automaton is terminal there: the next step ends the episode and rewards nothing.
    _, reward, terminated, _, _ = env.step(2)
    assert terminated and reward == 0.0
    # Without the start cell, the same spec starts in q0.
    env = lake("F a", lambda o, i: {"a": 1.0 if o == 1 else -1.0})
    assert env.reset(seed=0)[0]["automaton"] == env.monitor.fsa.initial


def test_a_non_terminal_automaton_runs_to_the_environment_truncation():
    env = SpecEnv(gym.make("MountainCar-v0"), "G(v > -1)", lambda o, i: {"x": o[0], "v": o[1]})
    assert not env.monitor.terminal[env.monitor.accepting].any()  # only the trap ends it
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, reward, terminated, truncated, info = env.step(1)
        steps += 1
    assert (steps, terminated, truncated) == (200, False, True)
    assert info["accepting"]


def test_dense_reward_is_the_progress_guard_robustness_at_the_new_step():
    env = SpecEnv(gym.make("MountainCar-v0"), "F(x >= 0.5) & F(v > 0.01)", lambda o, i: {"x": o[0], "v": o[1]})
    observation, info = env.reset(seed=1)
    fsa = env.monitor.fsa
    q = int(observation["automaton"])
    for _ in range(30):
        observation, reward, _, _, info = env.step(2)
        x, v = (float(u) for u in observation["observation"])
        guard = fsa.progress_guard(q)
        names = {text: name for name, text in fsa.propositions.items()}
        trace = {names["x >= 0.5"]: [x - 0.5], names["v > 0.01"]: [v - 0.01]}
        assert reward == pytest.approx(float(robustness(guard, trace, rho_max=1.0)))
        assert info["guard_robustness"] == reward
        q = int(observation["automaton"])


def test_step_before_reset_is_refused():
    with pytest.raises(ResetNeeded):
        lake().step(0)


# -- the monitor against tlkit's semantics ------------------------------------------------------
def _monitor(formula):
    return SpecMonitor.of(formula, rho_max=2.0)


@given(formulas(with_predicates=True, max_leaves=5), traces(max_length=1))
def test_atoms_guards_and_the_first_state_follow_tlkit_semantics(formula, trace):
    monitor = _monitor(formula)
    signals = {name: float(values[0]) for name, values in trace.items()}
    rho, holds = monitor.read(signals)
    for p, atom in enumerate(monitor.atoms):
        parsed = Prop(atom.name) if atom.kind == "prop" else parse(atom.text)
        assert rho[p] == robustness(parsed, trace)
        assert holds[p] == satisfies(parsed, trace)
    fsa = monitor.fsa
    assert monitor.start(holds) == fsa.run_indices(fsa.trace_valuations(trace))[1]
    by_name = {atom.name: np.array([rho[p]]) for p, atom in enumerate(monitor.atoms)}
    for q in range(monitor.n_states):
        guard = fsa.progress_guard(q)
        assert monitor.guard_robustness(q, rho) == robustness(guard, by_name or {"_": [0.0]}, rho_max=2.0)


@given(formulas(with_predicates=True, max_leaves=5), traces(max_length=6),
       st.sampled_from(["dense", "sparse", "indicator"]))
def test_running_the_monitor_accepts_exactly_the_satisfying_traces(formula, trace, mode):
    monitor = SpecMonitor.of(formula, reward=mode)
    level = automaton_levels(monitor)
    length = len(next(iter(trace.values())))
    steps = [monitor.read({n: float(v[t]) for n, v in trace.items()}) for t in range(length)]
    q = monitor.start(steps[0][1])
    for rho, holds in steps[1:]:
        reward = monitor.global_reward(q, rho, holds)
        nxt = monitor.advance(q, holds)
        if monitor.terminal[q]:
            assert reward == 0.0 and nxt == q  # a terminal state is reached only by a reset; it stays put
            continue
        advanced = nxt != q and not monitor.trap[nxt]
        if mode == "indicator":
            assert reward == float(advanced)
        if mode == "sparse":
            assert reward == (level[q] - level[nxt] if advanced else 0.0)
        q = nxt
    assert bool(monitor.accepting[q]) == bool(satisfies(formula, trace))


# -- bad input ---------------------------------------------------------------------------------
@pytest.mark.parametrize(("labelling", "message"), [
    (lambda o, i: [1.0, -1.0], "must return a mapping signal -> number, found list"),
    (lambda o, i: {"goal": 1.0}, "gave no signal 'hole', which the spec reads (given: goal)"),
    (lambda o, i: {"goal": "yes", "hole": -1.0}, "gave signal 'goal' as str 'yes'; expected a real number"),
    (lambda o, i: {"goal": o == 15, "hole": -1.0}, "gave signal 'goal' as a bool (False); give a number"),
    (lambda o, i: {"goal": np.array([1.0, 2.0]), "hole": -1.0}, "gave signal 'goal' as ndarray"),
    (lambda o, i: {"goal": float("nan"), "hole": -1.0}, "gave signal 'goal' as nan; expected a finite number"),
])
def test_bad_labelling_output_is_one_named_error(labelling, message):
    env = lake(labelling=labelling)
    with pytest.raises(LabellingError, match="^the labelling ") as error:
        env.reset(seed=0)
    assert message in str(error.value)
    assert "\n" not in str(error.value)


def test_a_predicate_that_overflows_is_named():
    env = SpecEnv(gym.make("MountainCar-v0"), "F(2 * x + y > 0)", lambda o, i: {"x": 1e308, "y": 0.0})
    with pytest.raises(LabellingError, match=r"^'2\*x \+ y > 0': its left side is not finite in float64 \(inf\)"):
        env.reset(seed=0)


def test_the_labelling_must_be_callable():
    with pytest.raises(LabellingError, match=r"must be a function \(observation, info\) -> \{signal: value\}, found dict"):
        lake(labelling={"goal": 1.0})


def test_numpy_scalars_and_ints_are_numbers():
    env = lake(labelling=lambda o, i: {"goal": np.float32(1.0) if o == 15 else -1, "hole": np.int64(-1)})
    _, info = env.reset(seed=0)
    assert info["robustness"] == {"goal": -1.0, "hole": -1.0}


def test_bad_modes_are_refused():
    with pytest.raises(ValueError, match="reward must be one of dense, sparse, indicator, found 'shaped'"):
        lake(reward="shaped")
    with pytest.raises(ValueError, match="shaping must be one of none, automaton, found 'potential'"):
        lake(shaping="potential")
    with pytest.raises(ValueError, match="step_cost must be a finite number >= 0, found -0.1"):
        lake(step_cost=-0.1)
    with pytest.raises(ValueError, match="gamma must be a number in \\(0, 1\\], found 0"):
        lake(gamma=0)
    with pytest.raises(ValueError, match="observation must be one of dict, tuple, found 'flat'"):
        lake(observation="flat")
    with pytest.raises(ValueError, match="rho_max must be a finite number > 0"):
        lake(rho_max=0)


# -- reward designs (learners.spec.rewards, the same vocabulary as [reward] mode) -----------------------
def _both_sites_at_once(**kwargs):
    monitor = SpecMonitor.of("F a & F b", **kwargs)
    q0 = monitor.start([False, False])
    return monitor, q0, monitor.transition(q0, [0.5, 0.5], [True, True])


def test_sparse_counts_every_level_an_advance_passes_and_indicator_counts_one():
    # F a & F b from its start: levels 2 (neither), 1 (one done), 0 (both); both sites at once pass two.
    assert _both_sites_at_once(reward="sparse")[2][0] == 2.0
    assert _both_sites_at_once(reward="indicator")[2][0] == 1.0
    assert _both_sites_at_once(reward="dense")[2][0] == 0.5  # min of the two atoms' robustness
    monitor, q0, _ = _both_sites_at_once(reward="sparse")
    assert monitor.transition(q0, [0.5, -0.5], [True, False])[0] == 1.0
    assert monitor.transition(q0, [-0.5, -0.5], [False, False]) == (0.0, q0)


def test_step_cost_and_automaton_shaping_by_hand():
    # Phi = -level: Phi(start) = -2, Phi(accepting) = 0; gamma 0.9 Phi(q') - Phi(q) = 0 + 2 on the double advance.
    assert _both_sites_at_once(reward="sparse", step_cost=0.1)[2][0] == pytest.approx(1.9)
    assert _both_sites_at_once(reward="sparse", shaping="automaton", gamma=0.9)[2][0] == pytest.approx(4.0)
    monitor, q0, _ = _both_sites_at_once(reward="indicator", shaping="automaton", gamma=0.9, step_cost=0.1)
    assert monitor.transition(q0, [-0.5, -0.5], [False, False])[0] == pytest.approx(0.9 * -2 + 2 - 0.1)


def test_the_wrapper_pays_the_step_cost_on_every_move():
    env = lake(reward="sparse", step_cost=0.25)
    env.reset(seed=0)
    rewards = [env.step(action)[1] for action in (1, 1, 2, 1, 2)]  # down, down, right, down, right: cell 14
    assert rewards == [-0.25] * 5
    assert env.step(2)[1] == pytest.approx(1.0 - 0.25)  # onto the goal: one level, minus the cost


# -- the step cost owed by an episode that ends unsatisfied ------------------------------------
@pytest.mark.parametrize(("spec", "gamma", "owed"), [
    ("F goal & G !hole", 0.9, 0.9),    # the hole is the automaton's trap: the design's table charges it
    ("F goal", 0.9, 0.9),              # the spec ignores holes; FrozenLake ends the episode there itself
    ("F goal", 1.0, 0.0),              # no discount: the cost for ever is unbounded, none is charged
])
def test_an_episode_ended_in_a_hole_still_owes_its_step_cost(spec, gamma, owed):
    env = lake(spec, reward="sparse", step_cost=0.1, gamma=gamma)
    env.reset(seed=0)
    _, reward, terminated, _, _ = env.step(2)                 # right, onto the ice of cell 1
    assert (reward, terminated) == (pytest.approx(-0.1), False)
    _, reward, terminated, _, _ = env.step(1)                 # down, into the hole of cell 5
    assert terminated and reward == pytest.approx(-0.1 - owed)


def test_an_episode_the_environment_ends_at_acceptance_owes_nothing():
    env = lake("F goal", reward="sparse", step_cost=0.1, gamma=0.9)
    env.reset(seed=0)
    rewards = [env.step(a)[1] for a in (1, 1, 2, 1, 2)]       # down, down, right, down, right: 0 4 8 9 13 14
    _, reward, terminated, _, info = env.step(2)              # right, onto the goal: FrozenLake ends the episode
    assert rewards == [pytest.approx(-0.1)] * 5 and terminated and info["accepting"]
    assert reward == pytest.approx(1.0 - 0.1)                 # the level passed, the step's cost, nothing owed
