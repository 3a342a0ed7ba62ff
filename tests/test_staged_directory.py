"""tlkit.files.staged_directory: an output folder appears whole or not at all."""

from __future__ import annotations

import os

import pytest

from tlkit.errors import OutputExistsError, TlkitError
from tlkit.files import atomic_write, staged_directory


def test_folder_appears_only_when_the_block_ends(tmp_path):
    target = tmp_path / "run"
    with staged_directory(target) as stage:
        (stage / "a.txt").write_text("a")
        assert not target.exists()  # nothing at the target while it is being built
    assert sorted(p.name for p in target.iterdir()) == ["a.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no staging folder left


@pytest.mark.parametrize("error", [KeyboardInterrupt, RuntimeError])
def test_interrupted_block_leaves_nothing(tmp_path, error):
    target = tmp_path / "run"
    with pytest.raises(error):
        with staged_directory(target) as stage:
            (stage / "half.txt").write_text("half")
            raise error()
    assert list(tmp_path.iterdir()) == []


def test_existing_folder_is_refused_before_the_block_runs(tmp_path):
    target = tmp_path / "run"
    target.mkdir()
    (target / "old.txt").write_text("old")
    ran = []
    with pytest.raises(OutputExistsError, match="--force") as caught:
        with staged_directory(target):
            ran.append(True)
    assert ran == [] and isinstance(caught.value, TlkitError)
    assert (target / "old.txt").read_text() == "old"


def test_existing_file_is_refused(tmp_path):
    target = tmp_path / "run"
    target.write_text("x")
    with pytest.raises(OutputExistsError, match="non-empty file"):
        with staged_directory(target):
            pass


def test_force_replaces_the_folder_whole(tmp_path):
    target = tmp_path / "run"
    target.mkdir()
    (target / "stale.png").write_text("stale")
    with staged_directory(target, force=True) as stage:
        (stage / "new.txt").write_text("new")
    assert sorted(p.name for p in target.iterdir()) == ["new.txt"]  # no stale file mixed in
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_force_keeps_the_old_folder_when_the_block_fails(tmp_path):
    target = tmp_path / "run"
    target.mkdir()
    (target / "old.txt").write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with staged_directory(target, force=True) as stage:
            (stage / "new.txt").write_text("new")
            raise KeyboardInterrupt
    assert sorted(p.name for p in target.iterdir()) == ["old.txt"]


def test_empty_existing_folder_is_filled(tmp_path):
    target = tmp_path / "run"
    target.mkdir()
    with staged_directory(target) as stage:
        (stage / "a.txt").write_text("a")
    assert (target / "a.txt").read_text() == "a"


def test_missing_parents_are_created_and_mode_is_a_plain_mkdirs(tmp_path):
    target = tmp_path / "deep" / "er" / "run"
    with staged_directory(target) as stage:
        (stage / "a.txt").write_text("a")
    mask = os.umask(0)
    os.umask(mask)
    assert (target.stat().st_mode & 0o777) == 0o777 & ~mask


@pytest.mark.parametrize("make", ["mkdtemp", "mkstemp"])
def test_ctrl_c_as_the_staging_name_appears_leaves_nothing(tmp_path, monkeypatch, make):
    # the signal lands once the folder (file) exists but before the call has returned its name
    import signal
    import tempfile

    real = getattr(tempfile, make)

    def signalled(*args, **kwargs):
        made = real(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)
        return made

    monkeypatch.setattr(tempfile, make, signalled)
    with pytest.raises(KeyboardInterrupt):
        if make == "mkdtemp":
            with staged_directory(tmp_path / "out") as stage:
                (stage / "a.txt").write_text("a")
        else:
            atomic_write(tmp_path / "a.txt", "a")
    assert list(tmp_path.iterdir()) == []
