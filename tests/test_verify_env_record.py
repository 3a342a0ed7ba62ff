"""Every episode stepped in a user's environment records its seed, its actions and its automaton states,
and re-running the environment from that seed with those actions gives the trace again."""

import csv
import json

import gymnasium
import numpy as np
import pytest

import automata
from tlkit import parse
from verify.env.blackbox import EnvRunner, verify_env
from verify.env.environment import env_source, labelling_of, stepper
from verify.env.policies import as_policy, bind
from verify.report import write_report

LAKE = {"goal": [15], "hole": [5, 7, 11, 12]}
SPEC = "F goal & G !hole"
TABLE = np.array([1, 2, 1, 0, 1, 0, 1, 0, 2, 1, 1, 0, 0, 2, 2, 0])


def _replay(seed, actions, horizon):
    """The automaton states of an episode re-run by hand: reset with its seed, step with its actions."""
    fsa = automata.translate(parse(SPEC))
    env = gymnasium.make("FrozenLake-v1", is_slippery=True, max_episode_steps=horizon)
    observation, _ = env.reset(seed=seed)
    labels = {p: np.isin(np.arange(16), cells) for p, cells in LAKE.items()}
    names = fsa.proposition_names

    def letter(o):
        return sum(1 << i for i, name in enumerate(names) if labels[fsa.propositions.get(name, name)][o])

    from verify.model import check_automaton

    table = check_automaton(fsa)
    q = [int(table[fsa.initial, letter(observation)])]
    for move in actions:
        if move is None:  # the environment had terminated: the trace holds its last position
            q.append(int(table[q[-1], letter(observation)]))
            continue
        observation, _r, _terminated, _truncated, _ = env.step(move[0])
        q.append(int(table[q[-1], letter(observation)]))
    return q


def test_rollouts_record_seeds_actions_and_automaton_states():
    fsa = automata.translate(parse(SPEC))
    source = env_source("gymnasium:FrozenLake-v1", {"is_slippery": True})
    first = stepper(source, 0)
    policy = bind(as_policy(TABLE), first.observation_spaces, first.action_spaces, fsa.n_states)
    runner = EnvRunner(source, policy, labelling_of(LAKE, fsa, first), fsa, 30, copies=4)
    rollouts = runner(10, np.random.default_rng(5))
    assert rollouts.seeds.shape == (10,) and rollouts.seeds.dtype == np.int64
    assert rollouts.seeds.tolist() == np.random.default_rng(5).integers(0, 2**31 - 1, size=10).tolist()
    assert rollouts.actions.shape == (10, 30, 1) and rollouts.actions.dtype == np.int64
    for k in range(10):
        length = int(rollouts.lengths[k])
        cells = rollouts.cells[k, :length, 0]
        moves = rollouts.actions[k, :length - 1, 0]
        made = moves >= 0
        # every move made is the table's action at the cell it was made from; none after the episode ended
        assert (moves[made] == TABLE[cells[:-1][made]]).all()
        assert (rollouts.actions[k, length - 1:] == -1).all()
        actions = [None if a < 0 else (int(a),) for a in moves]
        assert _replay(int(rollouts.seeds[k]), actions, 30) == rollouts.automaton[k, :length].tolist()


def test_failures_json_and_traces_csv_carry_what_a_replay_needs(tmp_path):
    report = verify_env("gymnasium:FrozenLake-v1", TABLE, SPEC, LAKE, episodes=60, seed=2, horizon=30,
                        env_args={"is_slippery": True})
    assert not report.holds
    write_report(report, tmp_path / "out")
    rows = list(csv.DictReader((tmp_path / "out" / "traces.csv").open()))
    assert list(rows[0]) == ["policy", "trace", "accepted", "robustness", "length", "first_accept", "seed"]
    seeds = [int(r["seed"]) for r in rows]
    assert seeds == np.random.default_rng(2).integers(0, 2**31 - 1, size=60).tolist()
    failures = json.loads((tmp_path / "out" / "failures.json").read_text())["traces"]["policy"]
    assert failures, "a slippery lake loses some episodes"
    for trace in failures:
        assert trace["seed"] == seeds[trace["index"]]
        steps = trace["steps"]
        moves = [step.get("action") for step in steps[:-1]]
        assert "action" not in steps[-1]
        assert all(m is None or (len(m) == 1 and isinstance(m[0], int)) for m in moves)
        assert [s["automaton_id"] for s in steps] == _replay(trace["seed"], moves, 30)


def test_model_runs_record_no_seed(tmp_path):
    """tlkit's own rollouts draw from one generator: no per-trace seed, and traces.csv keeps its columns."""
    from verify.results import TraceRecord

    record = TraceRecord(0, "rejected", False, -1.0, -1, None, ((),), ("q0",), np.zeros((1, 1)), np.zeros(1), ("a",))
    assert "seed" not in record.to_dict() and "action" not in record.to_dict()["steps"][0]


@pytest.mark.parametrize("action", [np.array([0.5, -1.0], dtype=np.float32), 3, np.int64(2)])
def test_actions_of_any_space_are_written_as_json(action):
    from verify.results import TraceRecord

    record = TraceRecord(0, "rejected", False, -1.0, -1, None, ((), ()), ("q0", "q0"), np.zeros((2, 1)), np.zeros(2),
                         ("a",), seed=7, actions=((action,),), automaton_ids=(0, 0))
    out = json.loads(json.dumps(record.to_dict()))
    assert out["seed"] == 7 and out["steps"][0]["automaton_id"] == 0
    assert out["steps"][0]["action"] == [np.asarray(action).tolist()]
