"""``tlkit train -o RUNDIR``: the directory appears whole or not at all, an existing one is
refused unless ``--force``, and the memory budget covers every per-episode array."""

from __future__ import annotations

import json
import tracemalloc

import numpy as np
import pytest

import learners
import learners.runs.rundir
from learners import GridGame, load_scenario
from learners.qlearning.semi import SemiDecentralizedQ
from tlkit.cli import main
from tlkit.errors import BudgetExceededError, OutputExistsError, ScenarioError

FILES = {"summary.json", "policy.npz", "policy.json", "fsa.json", "scenario.json", "history.npz", "curves.csv",
         "curves.svg", "trajectory.svg"}
SMALL = ["train", "paper", "--seeds", "2", "--episodes", "40"]


def _one_line(err: str) -> str:
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err.strip()


def _counting_kernel(monkeypatch) -> list[int]:
    """Count the training chunks that run (the real kernel still does the work)."""
    calls: list[int] = []
    real = SemiDecentralizedQ._kernel

    def counted(*args):
        calls.append(1)
        real(*args)

    monkeypatch.setattr(SemiDecentralizedQ, "_kernel", staticmethod(counted))
    return calls


def test_an_existing_run_directory_is_refused_before_training(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    calls = _counting_kernel(monkeypatch)
    assert main([*SMALL, "-o", str(out)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("tlkit train: error: ") and "already exists" in line and "--force" in line
    assert calls == [] and [p.name for p in out.iterdir()] == ["notes.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_file_in_the_way_is_refused_too(tmp_path, capsys):
    out = tmp_path / "run"
    out.write_text("not a folder")
    assert main([*SMALL, "-o", str(out)]) == 2
    assert "a non-empty file" in _one_line(capsys.readouterr().err)
    assert out.read_text() == "not a folder"


def test_an_empty_existing_folder_is_used(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    assert main([*SMALL, "-o", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == FILES


def test_force_replaces_the_directory_whole(tmp_path):
    out = tmp_path / "run"
    assert main([*SMALL, "-o", str(out)]) == 0
    (out / "worst.png").write_bytes(b"stale")
    before = json.loads((out / "summary.json").read_text())
    assert main(["train", "paper", "--seeds", "3", "--episodes", "30", "--force", "-o", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == FILES  # the stale file is gone with the old directory
    after = json.loads((out / "summary.json").read_text())
    assert before["seeds"] == [0, 1] and after["seeds"] == [0, 1, 2] and after["episodes"] == 30
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # nothing staged or set aside is left


def test_library_refuses_an_existing_directory(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "x").write_text("x")
    with pytest.raises(OutputExistsError, match="already exists"):
        learners.train_run(load_scenario("paper"), "semi", out, seeds=[0], episodes=5)


WRITERS = ["save_policy", "_write_history", "_write_curves", "summarize", "atomic_write"]


@pytest.mark.parametrize("writer", WRITERS)
def test_ctrl_c_while_writing_leaves_nothing(tmp_path, monkeypatch, capsys, writer):
    real = getattr(learners.runs.rundir, writer)

    def interrupted(*args, **kwargs):
        real(*args, **kwargs)  # the step does its work, then Ctrl-C arrives
        raise KeyboardInterrupt

    monkeypatch.setattr(learners.runs.rundir, writer, interrupted)
    out = tmp_path / "run"
    assert main([*SMALL, "-o", str(out)]) == 130
    line = _one_line(capsys.readouterr().err)
    assert line == f"tlkit train: interrupted before {out} was complete; nothing was written"
    assert list(tmp_path.iterdir()) == []  # neither the run directory nor its staging folder


def test_ctrl_c_while_forcing_keeps_the_old_directory(tmp_path, monkeypatch, capsys):
    out = tmp_path / "run"
    assert main([*SMALL, "-o", str(out)]) == 0
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    real = learners.runs.rundir._write_curves

    def interrupted(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(learners.runs.rundir, "_write_curves", interrupted)
    assert main(["train", "paper", "--seeds", "3", "--episodes", "30", "--force", "-o", str(out)]) == 130
    assert _one_line(capsys.readouterr().err).endswith("nothing was written (the existing one is left as it was)")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_history_bytes_are_the_arrays_training_allocates():
    learner = SemiDecentralizedQ(GridGame(load_scenario("paper")))
    result = learner.train(seeds=[0, 1, 2], episodes=17)
    eps = learner.hyperparameters.agent_epsilons(2, 17)  # each agent's epsilon per episode
    allocated = result.episode_rewards.nbytes + result.episode_steps.nbytes + result.greedy_makespan.nbytes + eps.nbytes
    assert learner.history_bytes(3, 17) == allocated == 3 * 17 * (8 * 2 + 16) + 8 * 17 * 2


def test_the_budget_is_exact_at_its_edge():
    probe = SemiDecentralizedQ(GridGame(load_scenario("paper")))
    need = probe.table_bytes(2) + probe.history_bytes(2, 50) + probe.product.model_bytes
    fits = SemiDecentralizedQ(GridGame(load_scenario("paper")), memory_budget=need)
    assert fits.train(seeds=[0, 1], episodes=50).episodes == 50
    short = SemiDecentralizedQ(GridGame(load_scenario("paper")), memory_budget=need - 1)
    short.check_budget(2, 49)  # one episode fewer fits
    with pytest.raises(BudgetExceededError, match=f"per-episode history of {probe.history_bytes(2, 50):,} bytes"):
        short.train(seeds=[0, 1], episodes=50)


def test_a_trillion_episodes_are_refused_without_allocating():
    learner = SemiDecentralizedQ(GridGame(load_scenario("paper")))
    tracemalloc.start()
    try:
        with pytest.raises(BudgetExceededError) as caught:
            learner.train(seeds=range(20), episodes=10**12)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 8 * 2**20
    message = str(caught.value)
    assert "20 seed(s) x 1,000,000,000,000 episodes" in message and "656,000,000,000,000 bytes" in message
    assert "--memory-budget" in message


def test_the_cli_refuses_a_trillion_episodes_before_work(tmp_path, monkeypatch, capsys):
    calls = _counting_kernel(monkeypatch)
    out = tmp_path / "run"
    tracemalloc.start()
    try:
        code = main(["train", "paper", "--episodes", "1000000000000", "-o", str(out)])
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert code == 2 and calls == [] and peak < 64 * 2**20
    line = _one_line(capsys.readouterr().err)
    assert "bytes (596.6 TiB" in line and "(--memory-budget, learning.memory_budget)" in line
    assert list(tmp_path.iterdir()) == []


def test_the_option_the_message_names_raises_the_limit(tmp_path, capsys):
    # 1 seed x 1,000 episodes: tables 12,800 + model 18,944 bytes fit 40 KiB, the 48,000-byte history (each agent's epsilon per episode included) does not
    argv = ["train", "paper", "--seeds", "1", "--episodes", "1000", "--full", "-o", str(tmp_path / "run")]
    assert main([*argv, "--memory-budget", "40KiB"]) == 2
    assert "keeps a per-episode history of 48,000 bytes" in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "run").exists()
    assert main([*argv, "--memory-budget", "80KiB"]) == 0
    with np.load(tmp_path / "run" / "history.npz", allow_pickle=False) as history:
        assert history["episode_steps"].shape == (1, 1000)


def _signal_when(tmp_path, marker: str, extra: list[str], signum: int | None = None):
    """Run ``tlkit train`` in a fresh interpreter and send it SIGINT (or ``signum``) once ``marker`` exists in its
    staging folder."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    out = tmp_path / "run"
    root = Path(__file__).resolve().parent.parent
    env = {**os.environ, "PYTHONPATH": str(root)}
    process = subprocess.Popen([sys.executable, "-m", "tlkit", *SMALL[:-1], *extra, "-o", str(out)],
                               cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    sent = False
    while process.poll() is None and time.monotonic() < deadline:
        if list(tmp_path.glob(f".run.*.partial/{marker}".rstrip("/"))):
            process.send_signal(signal.SIGINT if signum is None else signum)
            sent = True
            break
        time.sleep(0.002)
    _, err = process.communicate(timeout=120)
    return out, process.returncode, err, sent


@pytest.mark.parametrize(("marker", "episodes"), [("", "3000"), ("policy.npz", "40"), ("curves.csv", "40")])
def test_sigint_at_any_moment_leaves_the_whole_directory_or_nothing(tmp_path, marker, episodes):
    out, code, err, sent = _signal_when(tmp_path, marker, [episodes])
    assert "Traceback" not in err
    if not sent:  # finished before the marker was seen: a complete run
        assert code == 0
    else:
        assert code == 130, err
    leftovers = sorted(p.name for p in tmp_path.iterdir() if p.name != "run")
    assert leftovers == []  # no staging folder
    if out.exists():  # complete: every file, and a policy that loads
        assert {p.name for p in out.iterdir()} == FILES
        assert learners.load_policy(out, seed_index=1).seed == 1
        if marker == "":  # signalled as training began: stopped early, and the run written with what it learned
            assert json.loads((out / "summary.json").read_text())["interrupted"] == sent
    else:
        assert err.strip() == f"tlkit train: interrupted before {out} was complete; nothing was written"


def test_an_error_caused_by_ctrl_c_is_reported_as_the_interruption(tmp_path, monkeypatch, capsys):
    # Ctrl-C inside a C extension's import surfaces as ImportError("initialization failed") chained to it
    real = learners.runs.rundir._write_curves

    def interrupted_import(*args, **kwargs):
        real(*args, **kwargs)
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as interrupt:
            raise ImportError("initialization failed") from interrupt

    monkeypatch.setattr(learners.runs.rundir, "_write_curves", interrupted_import)
    out = tmp_path / "run"
    assert main([*SMALL, "-o", str(out)]) == 130
    assert _one_line(capsys.readouterr().err).endswith("nothing was written")
    assert list(tmp_path.iterdir()) == []


def test_an_unrelated_error_while_writing_is_not_an_interruption(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise ImportError("a real import failure")

    monkeypatch.setattr(learners.runs.rundir, "_write_curves", broken)
    with pytest.raises(ImportError, match="a real import failure"):
        main([*SMALL, "-o", str(tmp_path / "run")])
    assert list(tmp_path.iterdir()) == []


def _tlkit(tmp_path, *argv: str):
    """``tlkit argv`` in a fresh interpreter run in ``tmp_path`` (a refusal must come before any allocation)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
    return subprocess.run([sys.executable, "-m", "tlkit", *argv], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120)


def test_a_billion_seeds_are_refused_before_they_are_listed(tmp_path):
    done = _tlkit(tmp_path, "train", "paper", "--seeds", "1000000000", "-o", "run")
    assert done.returncode == 2, done.stderr
    line = _one_line(done.stderr)
    assert "1,600 float64 entries x 1000000000 seed(s)" in line and "(--memory-budget" in line
    assert list(tmp_path.iterdir()) == []


def test_a_horizon_of_a_trillion_steps_is_refused_before_training(tmp_path):
    from pathlib import Path

    paper = (Path(learners.__file__).parent / "scenarios" / "paper.toml").read_text()
    assert "\nhorizon = 50\n" in paper
    (tmp_path / "long.toml").write_text(paper.replace("\nhorizon = 50\n", "\nhorizon = 1000000000000\n"))
    done = _tlkit(tmp_path, "train", "long.toml", "--seeds", "1", "--episodes", "2", "-o", "run")
    assert done.returncode == 2, done.stderr
    line = _one_line(done.stderr)
    assert "1 seed(s) x 2 episodes x a horizon of 1,000,000,000,000 steps may take 2,000,000,000,000" in line
    assert "smaller learning.horizon" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["long.toml"]


def _paper_with(tmp_path, name: str, old: str, new: str):
    from pathlib import Path

    paper = (Path(learners.__file__).parent / "scenarios" / "paper.toml").read_text()
    assert old in paper
    path = tmp_path / name
    path.write_text(paper.replace(old, new, 1))
    return path


def test_a_billion_seeds_in_a_scenario_file_are_refused_before_they_are_listed(tmp_path):
    # a tuple of 10**9 seeds is 36 GB: under a 2 GB address space only a refusal from the count can answer
    _paper_with(tmp_path, "many.toml", "\nseeds = 20\n", "\nseeds = 1000000000\n")
    done = _tlkit_limited(tmp_path, "train", "many.toml", "-o", "run")
    assert done.returncode == 2, done.stderr
    line = _one_line(done.stderr)
    assert line == ("tlkit train: error: many.toml: seeds: 1,000,000,000 seeds x 1 episode(s) keep a per-episode "
                    "history of at least 24,000,000,008 bytes (22.4 GiB: 24 per seed and episode), over the memory "
                    "budget of 1,073,741,824 bytes (1.0 GiB); use fewer seeds, or a larger learning.memory_budget")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["many.toml"]


def test_a_seed_count_is_held_to_the_memory_budget_from_the_count_alone(tmp_path):
    # within the time budget (10**8 x 1 episode x 50 steps) but 24 bytes of history per seed and episode
    # already exceed the 1 GiB budget: refused before the 10**8 seeds are listed
    from learners.model.scenario import parse_scenario

    scenario = load_scenario("paper")
    data = scenario.to_dict()
    data["seeds"] = 10**8
    tracemalloc.start()
    try:
        with pytest.raises(ScenarioError) as caught:
            parse_scenario(data, source="many.toml")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 8 * 2**20
    assert str(caught.value) == (
        "many.toml: seeds: 100,000,000 seeds x 1 episode(s) keep a per-episode history of at least 2,400,000,008 "
        "bytes (2.2 GiB: 24 per seed and episode), over the memory budget of 1,073,741,824 bytes (1.0 GiB); use "
        "fewer seeds, or a larger learning.memory_budget")
    data["learning"]["memory_budget"] = "4 GiB"  # the limit the message names raises it
    assert len(parse_scenario(data, source="many.toml").seeds) == 10**8


def test_a_billion_seeds_in_a_sweep_file_are_refused_before_they_are_listed(tmp_path):
    (tmp_path / "many.toml").write_text('[sweep]\nscenarios = ["paper"]\nalgos = ["semi"]\nseeds = 1000000000\n')
    done = _tlkit_limited(tmp_path, "sweep", "many.toml", "-o", "study")
    assert done.returncode == 2, done.stderr
    line = _one_line(done.stderr)
    assert line.startswith("tlkit sweep: error: many.toml: sweep.seeds: ") and "1,000,000,000 seed(s)" in line
    assert line.endswith("(scenario paper)")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["many.toml"]


def test_a_billion_seeds_through_the_python_api_are_refused_before_they_are_listed():
    scenario = load_scenario("paper")
    learner = SemiDecentralizedQ(GridGame(scenario))
    tracemalloc.start()
    try:
        with pytest.raises(BudgetExceededError, match=r"x 1000000000 seed\(s\)"):
            learner.train(range(10**9), episodes=1)
        with pytest.raises(ScenarioError, match=r"^seeds: training of 1,000,000,000 seed\(s\) x 6,000"):
            scenario.with_changes(seeds=range(10**9))
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 8 * 2**20


def _tlkit_limited(tmp_path, *argv: str):
    """:func:`_tlkit` under a 2 GiB address space: what lists a billion seeds dies of it instead of answering."""
    import os
    import resource
    import subprocess
    import sys
    from pathlib import Path

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (2 << 30, resource.RLIM_INFINITY))

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
    return subprocess.run([sys.executable, "-m", "tlkit", *argv], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=120, preexec_fn=limit)


def test_a_billion_seeds_for_the_demo_are_refused_by_its_training_step_before_they_are_listed(tmp_path):
    # its training steps pass the count as a range: refused from the count, not killed by a billion-seed list
    done = _tlkit_limited(tmp_path, "demo", "--seeds", "1000000000", "-o", "demo")
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.startswith("tlkit demo: error: step 'tlkit train paper --algo centralized --seeds 1000000000 ")
    assert "x 1000000000 seed(s)" in last and "(--memory-budget, learning.memory_budget)" in last
    assert list(tmp_path.iterdir()) == []
