"""The suite's own temp dir (``tests/conftest.py``): a session that leaves anything in it fails, naming it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

CONFTEST = Path(__file__).resolve().parent / "conftest.py"

LEAKS = '''
import os, tempfile

def test_leaves_a_file():
    with open(os.path.join(tempfile.gettempdir(), "left-behind.txt"), "w") as f:
        f.write("x")
'''

CLEAN = '''
import os, subprocess, sys, tempfile

def test_uses_pytest_folders_and_a_tool_cache(tmp_path):
    (tmp_path / "kept-by-pytest.txt").write_text("x")
    os.makedirs(os.path.join(tempfile.gettempdir(), "dask-scratch-space", "worker-1"))
    with tempfile.TemporaryDirectory() as scratch:  # removed again: fine
        open(os.path.join(scratch, "a"), "w").close()
    # a command the test starts inherits the session's temp dir
    where = subprocess.run([sys.executable, "-c", "import tempfile; print(tempfile.gettempdir())"],
                           capture_output=True, text=True, check=True).stdout.strip()
    assert where == tempfile.gettempdir() and os.path.basename(where).startswith("tlkit-tests-")
    with open("inner-temp-dir.txt", "w") as f:  # in the folder the session runs in, outside its temp dir
        f.write(where)
'''


def _session(tmp_path: Path, body: str) -> subprocess.CompletedProcess:
    shutil.copy(CONFTEST, tmp_path / "conftest.py")
    (tmp_path / "test_it.py").write_text(body)
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:randomly",
                           str(tmp_path)], cwd=tmp_path, capture_output=True, text=True, timeout=300)


def test_a_session_that_leaves_a_file_in_its_temp_dir_fails_and_names_it(tmp_path):
    done = _session(tmp_path, LEAKS)
    assert done.returncode == 1, done.stdout + done.stderr
    assert "1 passed" in done.stdout
    assert "conftest: the session left 1 item(s) in its temp dir: left-behind.txt" in done.stderr


def test_pytest_folders_tool_caches_and_removed_scratch_pass_and_the_dir_is_removed(tmp_path):
    done = _session(tmp_path, CLEAN)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "left" not in done.stderr
    inner = Path((tmp_path / "inner-temp-dir.txt").read_text())
    assert inner.name.startswith("tlkit-tests-") and not inner.exists()


def test_a_run_that_starts_no_session_removes_its_temp_dir_too(tmp_path):
    shutil.copy(CONFTEST, tmp_path / "conftest.py")
    outer = tmp_path / "temp"
    outer.mkdir()
    done = subprocess.run([sys.executable, "-m", "pytest", "--help"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300, env={**os.environ, "TMPDIR": str(outer)})
    assert done.returncode == 0, done.stderr
    assert list(outer.iterdir()) == []
