"""Budgets checked before the work: rollouts in agent-steps, the induced chain in states and transitions.

Each refusal is one stderr line naming the size and the option that raises the limit, exit 2,
nothing written, and it comes at once: the tests bound the memory allocated on the way
(tracemalloc) so that a check that came after the allocation would fail them.
"""

import json
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import automata
import learners
import verify.chain
from tests.grid_policies import RIGHT, Constant, Toward, grid_model
from tlkit import parse
from tlkit.cli import main
from tlkit.errors import AutomatonTooLargeError, WorkBudgetError
from verify.budget import DEFAULT_MAX_ENV_STEPS, DEFAULT_MAX_STEPS, check_step_budget
from verify.chain import induced_chain
from verify.verifier import Settings, exact_analysis, verify_policy

PAPER = Path(learners.__file__).parent / "scenarios" / "paper.toml"
MB = 1 << 20


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("train") / "run"
    assert main(["train", "paper", "--algo", "semi", "--seeds", "2", "--episodes", "200", "-o", str(folder)]) == 0
    return folder


@pytest.fixture(scope="module")
def eight(tmp_path_factory):
    """A run of eight agents on the paper's grid with slip 0.1 (semi-decentralized: its tables are small)."""
    text = PAPER.read_text()
    head, tail = text[:text.index("[[agents]]")], text[text.index("[spec]"):]
    starts = ([4, 0], [0, 4], [4, 4], [2, 0], [2, 4], [4, 2], [1, 1], [3, 3])
    agents = "".join(f'[[agents]]\nname = "A{i + 1}"\nstart = {list(s)}\ncapabilities = ["a", "b", "c"]\n'
                     "weight = 0.9\n\n" for i, s in enumerate(starts))
    folder = tmp_path_factory.mktemp("eight")
    scenario = folder / "eight.toml"
    scenario.write_text(head.replace('name = "paper"', 'name = "eight"').replace("slip = 0.0", "slip = 0.1")
                        + agents + tail)
    assert main(["train", str(scenario), "--algo", "semi", "--seeds", "1", "--episodes", "5",
                 "-o", str(folder / "run")]) == 0
    return folder / "run"


def _refused(capsys, argv, *needles, peak_mb=64):
    tracemalloc.start()
    try:
        code = main(argv)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert code == 2, captured.err
    assert len(lines) == 1 and lines[0].startswith("tlkit verify: error: ") and "Traceback" not in captured.err
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert peak < peak_mb * MB, f"{peak / MB:.0f} MB allocated before the refusal"
    return lines[0]


@pytest.mark.parametrize("options", [["--episodes", "1000000000000"], ["--epsilon", "1e-9"],
                                     ["--min-probability", "0.9", "--max-episodes", "100000000000"]])
def test_huge_rollouts_are_refused_at_once(run, tmp_path, capsys, options):
    out = tmp_path / "report"
    line = _refused(capsys, ["verify", str(run), *options, "-o", str(out)], "agent-steps", "--max-steps",
                    "2 seed(s) x 50 moves x 2 agent(s)", "10,000,000,000")
    assert ("--max-episodes" in line) == ("--min-probability" in options) and not out.exists()


def test_epsilon_refusal_gives_the_okamoto_size(run, capsys):
    from verify.stats import okamoto_sample_size

    n = okamoto_sample_size(1e-9, 1 - 0.95)  # as the command computes delta
    assert n > 10**18
    assert f"{n:,} episodes" in _refused(capsys, ["verify", str(run), "--epsilon", "1e-9"], "raise --epsilon")


def test_max_steps_is_the_limit_exactly(run, capsys):
    # 100 episodes x 2 seeds x 50 moves x 2 agents = 20,000 agent-steps at most
    _refused(capsys, ["verify", str(run), "--episodes", "100", "--max-steps", "19999"], "up to 2e+04 agent-steps",
             "limit of 19,999")
    assert main(["verify", str(run), "--episodes", "100", "--max-steps", "20000", "--json"]) in (0, 1)
    assert json.loads(capsys.readouterr().out)["episodes"] == 200


def test_budget_counts_the_sprt_cap():
    settings = Settings(episodes=1000, min_probability=0.9)
    assert check_step_budget(settings, seeds=2, horizon=10, agents=3) == 10 * 1000 * 2 * 10 * 3
    assert check_step_budget(Settings(episodes=1000), seeds=2, horizon=10, agents=3) == 1000 * 2 * 10 * 3
    with pytest.raises(WorkBudgetError, match="SPRT's cap"):
        check_step_budget(Settings(episodes=10, min_probability=0.9, max_episodes=10**12), seeds=1, horizon=1, agents=1)
    with pytest.raises(WorkBudgetError, match=f"limit of {DEFAULT_MAX_ENV_STEPS:,}"):
        check_step_budget(Settings(episodes=10**7), seeds=1, horizon=100, agents=1, env=True)
    assert check_step_budget(Settings(episodes=10**7), seeds=1, horizon=100, agents=1) <= DEFAULT_MAX_STEPS


def test_env_rollouts_are_refused_at_once(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "lake.toml").write_text("[labels]\ngoal = [15]\nhole = [5, 7, 11, 12]\n")
    np.save(tmp_path / "lake.npy", np.ones(16, dtype=np.int64))
    base = ["verify", "--env", "gymnasium:FrozenLake-v1", "--policy", "lake.npy", "--labels", "lake.toml",
            "--spec", "F goal & G !hole", "--horizon", "100"]
    _refused(capsys, [*base, "--episodes", "10000000", "-o", "out"], "1 seed(s) x 100 moves x 1 agent(s)",
             "limit of 100,000,000", "--max-steps")
    assert not (tmp_path / "out").exists()
    _refused(capsys, [*base, "--episodes", "50", "--max-steps", "4999"], "limit of 4,999")
    assert main([*base, "--episodes", "50", "--max-steps", "5000", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["episodes"] == 50


def _eight_agents(slip=0.1):
    starts = [0, 4, 20, 24, 10, 14, 2, 22]
    return grid_model(5, 5, starts, {"a": (3,), "b": (17,)}, {"a": range(8), "b": range(8)}, slip=slip,
                      horizon=20, fsa=automata.translate("F a & F b"), spec=parse("F a & F b"))


def test_eight_agents_with_slip_refused_before_the_expansion_is_allocated():
    model = _eight_agents()
    tracemalloc.start()
    try:
        with pytest.raises(AutomatonTooLargeError, match=r"transitions by breadth-first layer \d+\), over the memory "
                                                         r"budget of 8\.0 GiB .*--max-transitions"):
            induced_chain(model, Constant(RIGHT))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 128 * MB, f"{peak / MB:.0f} MB"  # the layer it refuses would need ~60 GB


def test_eight_agents_without_slip_is_a_path():
    chain = induced_chain(_eight_agents(slip=0.0), Constant(RIGHT))
    assert chain.n_transitions == chain.n_states  # one successor per state (and the sink's loop)


def test_eight_agents_from_the_command_line_refused_before_the_rollouts(eight, tmp_path, capsys):
    out = tmp_path / "report"
    _refused(capsys, ["verify", str(eight), "--exact", "-o", str(out)], "transitions", "--max-transitions",
             peak_mb=256)
    assert not out.exists()


def test_max_states_from_the_command_line(run, capsys):
    _refused(capsys, ["verify", str(run), "--scenario", "paper-slip", "--horizon", "12", "--exact",
                      "--max-states", "50"], "more than 50 states", "--max-states")
    _refused(capsys, ["verify", str(run), "--scenario", "paper-slip", "--horizon", "12", "--export-prism", "x",
                      "--max-transitions", "100"], "more than 100 transitions", "--max-transitions")


def test_padded_branching_over_the_limit_is_refused():
    with pytest.raises(AutomatonTooLargeError, match="one joint state .* successors"):
        induced_chain(_eight_agents(), Constant(RIGHT), max_transitions=1000)


def test_library_exact_analysis_keeps_its_note():
    model = _eight_agents()
    verdict = verify_policy(model, Constant(RIGHT), np.random.default_rng(0), Settings(episodes=10))
    noted = exact_analysis(model, Constant(RIGHT), verdict)
    assert noted.exact_probability is None and "--max-transitions" in noted.exact_note


def test_verify_policy_with_exact_refuses_before_rolling_out(monkeypatch):
    import verify.verifier

    rolled = []
    monkeypatch.setattr(verify.verifier, "simulate", lambda *a, **k: rolled.append(1))
    with pytest.raises(AutomatonTooLargeError):
        verify_policy(_eight_agents(), Constant(RIGHT), np.random.default_rng(0), Settings(episodes=10, exact=True))
    assert rolled == []


@pytest.mark.parametrize("chunk", [1, 7, 64])
def test_chunked_expansion_is_the_same_chain(monkeypatch, chunk):
    model = grid_model(4, 4, [0, 3], {"a": (15,), "b": (12,)}, {"a": (0,), "b": (1,)}, slip=0.2, obstacles=(5,),
                       horizon=12, fsa=automata.translate("F a & F b"), spec=parse("F a & F b"))
    policy = Toward(4, [15, 12])
    whole = exact_analysis(model, policy, verify_policy(model, policy, np.random.default_rng(0), Settings(episodes=10)))
    monkeypatch.setattr(verify.chain, "_CHUNK_ENTRIES", chunk)  # a layer in many pieces
    chunked = exact_analysis(model, policy, verify_policy(model, policy, np.random.default_rng(0), Settings(episodes=10)))
    assert (chunked.chain_states, chunked.chain_transitions) == (whole.chain_states, whole.chain_transitions)
    assert chunked.exact_probability == pytest.approx(whole.exact_probability, abs=1e-14)
    assert 0.05 < whole.exact_probability < 1


def test_chain_bytes_per_state_and_transition():
    from verify.budget import (
        CHAIN_BYTES_PER_AGENT,
        CHAIN_BYTES_PER_STATE,
        CHAIN_BYTES_PER_TRANSITION,
        DEFAULT_EXACT_MEMORY,
        chain_bytes,
        chain_limits,
    )

    assert chain_bytes(10, 100, 2) == 10 * (CHAIN_BYTES_PER_STATE + 2 * CHAIN_BYTES_PER_AGENT) \
        + 100 * CHAIN_BYTES_PER_TRANSITION
    # the default budget holds a 10^7-state chain of 15 transitions per state (two agents)
    assert chain_bytes(10**7, 15 * 10**7, 2) <= DEFAULT_EXACT_MEMORY
    states, transitions = chain_limits(DEFAULT_EXACT_MEMORY)
    assert chain_bytes(states, states, 1) <= DEFAULT_EXACT_MEMORY < chain_bytes(states + 1, states + 1, 1)
    assert transitions * CHAIN_BYTES_PER_TRANSITION <= DEFAULT_EXACT_MEMORY
    assert (verify.chain.DEFAULT_MAX_STATES, verify.chain.DEFAULT_MAX_TRANSITIONS) == (states, transitions)


def test_chain_over_the_memory_budget_is_refused_with_its_size():
    model = grid_model(6, 6, [0, 35], {"a": (5,), "b": (30,)}, {"a": (0,), "b": (1,)}, slip=0.2, horizon=30,
                       fsa=automata.translate("F a & F b"), spec=parse("F a & F b"))
    policy = Toward(6, [5, 30])
    whole = induced_chain(model, policy)
    from verify.budget import chain_bytes

    need = chain_bytes(whole.n_states, whole.n_transitions, 2)
    with pytest.raises(AutomatonTooLargeError, match=r"over the memory budget of 1\.0 KiB .*--max-states N "
                                                     r"and --max-transitions N"):
        induced_chain(model, policy, memory_budget=1024)
    # the successors are counted before a layer is expanded (sink entries not yet merged): some room above the chain
    assert induced_chain(model, policy, memory_budget=2 * need).n_states == whole.n_states
    # explicit counts replace the budget
    assert induced_chain(model, policy, memory_budget=1024, max_states=whole.n_states,
                         max_transitions=2 * whole.n_transitions).n_states == whole.n_states
    noted = exact_analysis(model, policy, verify_policy(model, policy, np.random.default_rng(0), Settings(episodes=5)),
                           Settings(memory_budget=1024))
    assert noted.exact_probability is None and "memory budget" in noted.exact_note


def test_memory_budget_setting_is_checked():
    from tlkit.errors import SettingsError

    with pytest.raises(SettingsError, match=r"Settings.memory_budget must be an integer >= 1, found 0"):
        Settings(memory_budget=0)
