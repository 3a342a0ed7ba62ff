"""Hypothesis profiles: `default` for development, `ci` (selected when CI is set) deterministic; the `here` folder of the
`--env` tests; the training kernels compiled before a parallel run's workers start; a temp dir of the session's own,
which must be empty at its end; the tests of a file that builds a fixture once kept on one worker."""

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("default", deadline=None, max_examples=100)
settings.register_profile(
    "ci", deadline=None, max_examples=100, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("ci" if os.environ.get("CI") else os.environ.get("HYPOTHESIS_PROFILE", "default"))

#: Trains one learner two episodes on the paper's layout: numba compiles its kernel (and the automaton's) into the
#: on-disk cache, or loads it from there.
_WARM = """import sys
import learners
from learners.model.scenario import load_scenario
learner = {"semi": learners.SemiDecentralizedQ, "centralized": learners.CentralizedQ}[sys.argv[1]]
learner(learners.GridGame(load_scenario("paper"))).train(seeds=[0], episodes=2)
"""


#: What tools keep in the temp dir by design: pytest's own folders, Dask's scratch space (its workers' folders, which
#: Dask's locks clean), PyTorch's compile cache and ONNX Runtime's telemetry session file.
_TOOL_FOLDERS = ("pytest-of-", "dask-scratch-space", "torchinductor_", ".ses")


def pytest_configure(config):
    """The session's temp dir: a fresh folder for the tests, their workers and the commands they start (``TMPDIR``).

    Whatever a test or a command leaves in it (a scratch file never removed, a library's log folder) fails the
    session at its end (:func:`pytest_sessionfinish`): tlkit and its tests leave nothing behind."""
    if hasattr(config, "workerinput"):
        return  # an xdist worker: it inherits the controller's TMPDIR
    folder = tempfile.mkdtemp(prefix="tlkit-tests-")
    os.environ["TMPDIR"] = folder
    tempfile.tempdir = None  # read TMPDIR again
    config.stash[_TEMP] = folder


_TEMP = pytest.StashKey[str]()


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session, exitstatus):
    """Fail the session if anything but the tools' folders is left in its temp dir; then remove the dir."""
    folder = session.config.stash.get(_TEMP, None)
    if folder is None:
        return
    left = sorted(p.name for p in Path(folder).iterdir() if not p.name.startswith(_TOOL_FOLDERS))
    shutil.rmtree(folder, ignore_errors=True)
    if left:
        print(f"\nconftest: the session left {len(left)} item(s) in its temp dir: {', '.join(left)}", file=sys.stderr)
        if session.exitstatus == pytest.ExitCode.OK:  # an interrupted or failed run keeps its own status
            session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_unconfigure(config):
    """Remove the session's temp dir where no session ran to its end (``--help``, an error before collection)."""
    folder = config.stash.get(_TEMP, None)
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


def pytest_sessionstart(session):
    """With workers (``-n``), before they start: the two learners' kernels compiled, one process each, side by side.

    On an empty cache (a fresh clone) the first test to train in each worker, and every command a test runs in a
    subprocess meanwhile, would each compile them again (about 46 s and 24 s of a core); this way every process
    loads them from the cache. On a warm cache it takes about a second."""
    if hasattr(session.config, "workerinput") or not getattr(session.config.option, "numprocesses", None):
        return
    root = Path(__file__).resolve().parent.parent
    env = {**os.environ, "PYTHONPATH": str(root)}
    warming = [subprocess.Popen([sys.executable, "-c", _WARM, algo], cwd=root, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True) for algo in ("semi", "centralized")]
    for process in warming:
        _, err = process.communicate()
        if process.returncode != 0:  # the tests that train will show why; the run goes on without a warm cache
            print(f"conftest: compiling a training kernel failed ({process.returncode}):\n{err}", file=sys.stderr)


def pytest_collection_modifyitems(config, items):
    """Under ``--dist loadgroup`` (``make test``): a test that uses a fixture its own file builds once (module, class or
    session scope: the demo's run, a Dask cluster, a trained model) joins its file's group, so that one worker builds
    it; every other test goes to whichever worker is free, so no long file holds the run up."""
    for item in items:
        module = item.nodeid.split("::")[0]
        info = getattr(item, "_fixtureinfo", None)
        definitions = [] if info is None else [d for defs in info.name2fixturedefs.values() for d in defs]
        if any(d.scope != "function" and d.baseid == module for d in definitions):
            item.add_marker(pytest.mark.xdist_group(module))


@pytest.fixture
def here(tmp_path, monkeypatch):
    """A fresh current directory holding a labels file (lake.toml) and an action table (lake.npy) of FrozenLake 4x4."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "lake.toml").write_text("[labels]\ngoal = [15]\nhole = [5, 7, 11, 12]\n")
    np.save(tmp_path / "lake.npy", np.array([1, 2, 1, 0, 1, 0, 1, 0, 2, 1, 1, 0, 0, 2, 2, 0]))
    return tmp_path
