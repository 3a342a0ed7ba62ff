"""``verify.verify_run``: the library verifies a run directory as ``tlkit verify RUN`` does, doing model work once.

The optimum depends only on the model: one value iteration for all seeds. Each seed's induced
chain is built once and serves both the exact probability and ``--export-prism``.
"""

import json

import numpy as np
import pytest

import verify
import verify.verifier
from tlkit.cli import main
from verify.export import read_prism
from verify.results import dumps
from verify.sources import load_run
from verify.verifier import Settings, exact_analysis


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("train") / "run"
    assert main(["train", "paper", "--algo", "semi", "--seeds", "2", "--episodes", "200", "-o", str(folder)]) == 0
    return folder


@pytest.fixture
def counted(monkeypatch):
    """Calls of the optimum and of the chain builder, each with what it returned."""
    calls = {"optimal": [], "chain": []}
    optimal, chain = verify.verifier.optimal_probability, verify.verifier.induced_chain

    def counting_optimal(*args, **kwargs):
        calls["optimal"].append(optimal(*args, **kwargs))
        return calls["optimal"][-1]

    def counting_chain(*args, **kwargs):
        calls["chain"].append(chain(*args, **kwargs))
        return calls["chain"][-1]

    monkeypatch.setattr(verify.verifier, "optimal_probability", counting_optimal)
    monkeypatch.setattr(verify.verifier, "induced_chain", counting_chain)
    return calls


ARGS = ["--scenario", "paper-slip", "--horizon", "12", "--episodes", "300", "--seed", "3", "--exact"]


def test_verify_run_is_what_the_command_prints(run, capsys):
    report = verify.verify_run(run, scenario="paper-slip", horizon=12, settings=Settings(episodes=300), seed=3,
                               exact=True)
    assert main(["verify", str(run), *ARGS, "--json"]) in (0, 1)
    printed = json.loads(capsys.readouterr().out)
    assert json.loads(dumps(report.to_dict())) == printed
    assert [v.label for v in report.verdicts] == ["seed 0", "seed 1"] and report.model is not None
    assert all(0 < v.exact_probability < 1 for v in report.verdicts)


def test_verify_run_is_exported_and_documented():
    assert "verify_run" in verify.__all__ and "verify_run" in verify.__doc__
    assert "all its seeds" in verify.verify_run.__doc__ or "every seed" in verify.verify_run.__doc__


def test_optimum_once_per_model_and_one_chain_per_seed(run, tmp_path, capsys, counted):
    exported = tmp_path / "prism"
    assert main(["verify", str(run), *ARGS, "--export-prism", str(exported), "--json"]) in (0, 1)
    data = json.loads(capsys.readouterr().out)
    assert len(counted["optimal"]) == 1 and len(counted["chain"]) == 2  # two seeds
    assert [s["optimal_probability"] for s in data["seeds"]] == [counted["optimal"][0]] * 2
    for seed, chain in zip(data["seeds"], counted["chain"], strict=True):
        assert seed["chain"] == {"states": chain.n_states, "transitions": chain.n_transitions}
        written = read_prism(exported / seed["label"].replace(" ", "-"))
        assert (written.matrix != chain.matrix).nnz == 0  # the export is the chain the exact value came from


def test_kept_chains_are_the_ones_the_exact_analysis_used(run, counted):
    report = verify.verify_run(run, settings=Settings(episodes=50), exact=True, chains=True)
    assert [v.chain for v in report.verdicts] == counted["chain"]
    assert all(v.chain is c for v, c in zip(report.verdicts, counted["chain"], strict=True))
    assert len(counted["optimal"]) == 1
    without = verify.verify_run(run, settings=Settings(episodes=50), chains=True)  # a chain without --exact
    assert all(v.chain is not None and v.exact_probability is None for v in without.verdicts)
    assert len(counted["optimal"]) == 1


def test_results_unchanged_against_the_per_seed_analysis(run):
    # the exact and optimal values of one shared computation equal those computed seed by seed
    report = verify.verify_run(run, scenario="paper-slip", horizon=12, settings=Settings(episodes=100), exact=True)
    loaded = load_run(run, scenario="paper-slip", horizon=12)
    for verdict, (label, policy) in zip(report.verdicts, loaded.policies, strict=True):
        alone = exact_analysis(loaded.model, policy, verdict)
        assert verdict.label == label
        assert (verdict.exact_probability, verdict.optimal_probability, verdict.chain_states) == (
            alone.exact_probability, alone.optimal_probability, alone.chain_states)


def test_seed_streams_match_verify_policy(run):
    # seed i is rolled out with SeedSequence(seed).spawn(n)[i], as one verify_policy call would
    report = verify.verify_run(run, settings=Settings(episodes=80), seed=5)
    loaded = load_run(run)
    children = np.random.SeedSequence(5).spawn(len(loaded.policies))
    for verdict, (label, policy), child in zip(report.verdicts, loaded.policies, children, strict=True):
        alone = verify.verify_policy(loaded.model, policy, np.random.default_rng(child), Settings(episodes=80),
                                     label=label)
        assert (verdict.satisfied, verdict.mean_robustness) == (alone.satisfied, alone.mean_robustness)


def test_write_report_draws_the_figure_from_the_reports_model(run, tmp_path):
    report = verify.verify_run(run, scenario="paper-slip", horizon=12, settings=Settings(episodes=50))
    paths = verify.write_report(report, tmp_path / "report")
    assert (tmp_path / "report" / "worst.svg") in paths and all(p.exists() for p in paths)


def test_no_run_there(tmp_path):
    from tlkit.errors import PolicyError

    with pytest.raises(PolicyError, match="no run directory"):
        verify.verify_run(tmp_path / "nowhere")


def _lake_with_three_starts():
    import gymnasium

    env = gymnasium.make("FrozenLake-v1", is_slippery=True)
    start = np.zeros(16)
    start[[0, 2, 8]] = [0.5, 0.3, 0.2]
    env.unwrapped.initial_state_distrib = start
    return env


LAKE = {"goal": [15], "hole": [5, 7, 11, 12]}


def test_random_start_optimum_from_one_value_iteration(monkeypatch):
    # three start states, horizon 20: one exploration and one value iteration for all of them (it was one
    # per start); the values themselves are checked against value iteration on Gymnasium's own P in test_verify_env
    import verify.optimal

    backups, real = [], verify.optimal._Explored

    def counting(*args):
        backups.append(1)
        return real(*args)

    monkeypatch.setattr(verify.optimal, "_Explored", counting)
    report = verify.verify_env(_lake_with_three_starts(), np.ones(16, dtype=np.int64), "F goal & G !hole", LAKE,
                               episodes=50, horizon=20, exact=True)
    assert "3 start states" in report.aggregate.exact_note and len(backups) == 1


def test_optimal_probabilities_of_several_starts_are_each_starts_optimum():
    import automata
    from tlkit import parse
    from verify.env.blackbox import _source
    from verify.env.environment import labelling_of, stepper
    from verify.env.exact import exact_setup
    from verify.env.policies import as_policy, bind
    from verify.optimal import optimal_probabilities, optimal_probability

    fsa = automata.translate("F goal & G !hole")
    source = _source(_lake_with_three_starts(), None)
    step = stepper(source, 0)
    policy = bind(as_policy(np.ones(16, dtype=np.int64)), step.observation_spaces, step.action_spaces, fsa.n_states)
    setup = exact_setup(source, policy, labelling_of(LAKE, fsa, step), fsa, parse("F goal & G !hole"), 20)
    together = optimal_probabilities(setup.models[0], np.array([m.team.start for m in setup.models]))
    assert len(setup.models) == 3 and together.tolist() == [optimal_probability(m) for m in setup.models]
    assert 0 < together.min() < 1
