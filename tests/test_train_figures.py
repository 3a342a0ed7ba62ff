"""The run's figures drawn in a child process (``learners.runs.train_figures``) are the in-process ones, byte
for byte; a child that fails in any way leaves the figures to the parent, and an abandoned run's child is killed."""

from __future__ import annotations

import sys

import pytest

from learners import GridGame, load_scenario
from learners.qlearning.semi import SemiDecentralizedQ
from learners.runs import rundir, train_figures
from learners.runs.rundir import write_run
from learners.runs.train_figures import FigureProcess
from tlkit.cli import main

CHILD = [sys.executable, "-P", "-m", "learners.runs.train_figures"]
FIGURES = ("curves.png", "trajectory.png")


@pytest.fixture(scope="module")
def result():
    scenario = load_scenario("paper").with_changes(episodes=30)
    return SemiDecentralizedQ(GridGame(scenario)).train([0, 1])


@pytest.fixture(scope="module")
def drawn_here(result, tmp_path_factory):
    folder = tmp_path_factory.mktemp("here")
    write_run(result, folder)
    return {name: (folder / name).read_bytes() for name in FIGURES}


def test_the_child_draws_the_same_figures(result, drawn_here, tmp_path, monkeypatch):
    monkeypatch.setattr(train_figures, "draw_here", lambda jobs: pytest.fail("the parent drew the figures"))
    with FigureProcess.start(CHILD) as drawer:
        assert drawer.in_child
        write_run(result, tmp_path, drawer=drawer)
        assert not drawer.in_child  # waited for before write_run returned
    assert {name: (tmp_path / name).read_bytes() for name in FIGURES} == drawn_here


@pytest.mark.parametrize("argv", [
    [sys.executable, "-c", "import sys; sys.stdin.buffer.read(); sys.exit(3)"],  # fails after reading the data
    [sys.executable, "-c", "pass"],  # exits at once, successfully, drawing nothing
    [sys.executable, "-c", "import sys; sys.stdin.buffer.read()"],  # reads the data, draws nothing, exits 0
])
def test_a_child_that_does_not_draw_leaves_the_figures_to_the_parent(result, drawn_here, tmp_path, argv):
    with FigureProcess.start(argv) as drawer:
        assert drawer.in_child
        write_run(result, tmp_path, drawer=drawer)
    assert {name: (tmp_path / name).read_bytes() for name in FIGURES} == drawn_here


def test_a_child_that_cannot_start_leaves_the_figures_to_the_parent(result, drawn_here, tmp_path):
    drawer = FigureProcess.start([str(tmp_path / "no-such-program")])
    assert not drawer.in_child
    write_run(result, tmp_path, drawer=drawer)
    assert {name: (tmp_path / name).read_bytes() for name in FIGURES} == drawn_here


def test_closing_kills_a_child_still_waiting(tmp_path):
    drawer = FigureProcess.start(CHILD)
    child = drawer._child
    assert child is not None and child.poll() is None
    drawer.close()
    assert child.poll() is not None and not drawer.in_child
    assert list(tmp_path.iterdir()) == []


def test_no_child_once_matplotlib_is_imported_here():
    import matplotlib.figure  # noqa: F401

    assert not FigureProcess.start().in_child


def test_the_environment_chooses_where_the_figures_are_drawn(monkeypatch):
    monkeypatch.setenv("TLKIT_FIGURES", "here")
    assert not FigureProcess.start().in_child
    monkeypatch.setenv("TLKIT_FIGURES", "child")
    with FigureProcess.start() as drawer:
        assert drawer.in_child


def test_a_bad_choice_in_the_environment_is_refused_before_anything_is_written(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("TLKIT_FIGURES", "elsewhere")
    assert main(["train", "paper", "--seeds", "1", "--episodes", "5", "-o", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err == "tlkit train: error: TLKIT_FIGURES: expected auto, here or child, found 'elsewhere'\n"
    assert list(tmp_path.iterdir()) == []


def test_the_child_imports_the_parents_packages_wherever_it_runs(result, drawn_here, tmp_path, monkeypatch):
    shadow = tmp_path / "learners"
    shadow.mkdir()
    (shadow / "__init__.py").write_text("raise ImportError('not the learners package')\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("TLKIT_FIGURES", "child")
    monkeypatch.setattr(train_figures, "draw_here", lambda jobs: pytest.fail("the parent drew the figures"))
    out = tmp_path / "run"
    out.mkdir()
    with FigureProcess.start() as drawer:
        write_run(result, out, drawer=drawer)
    assert {name: (out / name).read_bytes() for name in FIGURES} == drawn_here


@pytest.mark.parametrize("writer", ["save_policy", "_write_curves", "summarize"])
def test_ctrl_c_while_the_child_draws_leaves_nothing(tmp_path, monkeypatch, capsys, writer):
    real = getattr(rundir, writer)
    children = []

    def interrupted(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    real_start = FigureProcess.start.__func__

    def start(cls, argv=None):
        drawer = real_start(cls, argv)
        children.append(drawer._child)
        return drawer

    monkeypatch.setenv("TLKIT_FIGURES", "child")
    monkeypatch.setattr(rundir, writer, interrupted)
    monkeypatch.setattr(FigureProcess, "start", classmethod(start))
    out = tmp_path / "run"
    assert main(["train", "paper", "--seeds", "2", "--episodes", "40", "-o", str(out)]) == 130
    assert capsys.readouterr().err == f"tlkit train: interrupted before {out} was complete; nothing was written\n"
    assert list(tmp_path.iterdir()) == []
    assert len(children) == 1 and children[0] is not None and children[0].poll() is not None


def test_ctrl_c_during_training_still_gets_the_childs_figures(tmp_path, monkeypatch):
    chunk, real = iter(range(10)), SemiDecentralizedQ._kernel

    def kernel(*args):  # Ctrl-C in the third chunk
        if next(chunk) >= 2:
            raise KeyboardInterrupt
        real(*args)

    monkeypatch.setenv("TLKIT_FIGURES", "child")
    monkeypatch.setattr(SemiDecentralizedQ, "_kernel", staticmethod(kernel))
    monkeypatch.setattr(train_figures, "draw_here", lambda jobs: pytest.fail("the parent drew the figures"))
    out = tmp_path / "run"
    assert main(["train", "paper", "--seeds", "2", "-o", str(out)]) == 130
    assert all((out / name).stat().st_size > 0 for name in FIGURES)


def test_the_warm_up_draws_each_kind_until_the_data_has_come(monkeypatch):
    from learners.analysis import figures

    drawn = []
    for name in ("draw_learning_curves", "draw_trajectory"):
        real = getattr(figures, name)
        monkeypatch.setattr(figures, name, lambda *a, _real=real, _name=name, **k: drawn.append(_name) or _real(*a, **k))
    train_figures._warm_up()
    assert drawn == ["draw_learning_curves", "draw_trajectory"]
    drawn.clear()
    train_figures._warm_up(done=lambda: bool(drawn))  # the data comes during the first warm-up figure
    assert drawn == ["draw_learning_curves"]
    drawn.clear()
    train_figures._warm_up(done=lambda: True)
    assert drawn == []


def test_the_child_is_started_before_numpy_is_imported():
    # `tlkit train` starts the figure process first, so that its start-up (numpy, matplotlib) runs beside this
    # process's own imports: importing what starts it imports no numpy
    import subprocess

    code = ("import sys\nfrom learners.runs.train_figures import FigureProcess\n"
            "print('numpy' in sys.modules, 'matplotlib' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["False", "False"]


def test_runnable_tasks_are_read_from_the_fourth_field_of_loadavg(tmp_path):
    path = tmp_path / "loadavg"
    path.write_text("0.52 0.61 0.70 3/412 12345\n")
    assert train_figures._runnable_now(str(path)) == 3
    for text in ("", "0.52 0.61 0.70\n", "0.52 0.61 0.70 x/412 1\n"):
        path.write_text(text)
        assert train_figures._runnable_now(str(path)) is None
    assert train_figures._runnable_now(str(tmp_path / "absent")) is None


@pytest.mark.parametrize(("cpus", "readings", "free"), [
    (2, [1], True),                 # this process alone: the other CPU is idle
    (2, [2, 2, 2, 2, 2], False),    # another task on every reading: busy
    (2, [2, 2, 1], True),           # a task that only passed by
    (4, [3], True), (4, [4, 4, 4, 4, 4], False),
    (1, [1], False),                # one CPU: nothing to run a child on
])
def test_a_cpu_is_free_when_fewer_tasks_are_runnable_than_cpus(monkeypatch, cpus, readings, free):
    calls = iter(readings)
    monkeypatch.setattr(train_figures.os, "sched_getaffinity", lambda pid: set(range(cpus)))
    monkeypatch.setattr(train_figures, "_runnable_now", lambda: next(calls))
    monkeypatch.setattr(train_figures.os, "getloadavg", lambda: pytest.fail("the load average was read"))
    assert train_figures._a_cpu_is_free() is free


@pytest.mark.parametrize(("load", "free"), [(0.4, True), (1.0, True), (1.6, False)])
def test_without_loadavg_the_one_minute_average_decides(monkeypatch, load, free):
    monkeypatch.setattr(train_figures.os, "sched_getaffinity", lambda pid: {0, 1})
    monkeypatch.setattr(train_figures, "_runnable_now", lambda: None)
    monkeypatch.setattr(train_figures.os, "getloadavg", lambda: (load, load, load))
    assert train_figures._a_cpu_is_free() is free
