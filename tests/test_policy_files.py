"""Damaged or foreign policy files: each a PolicyError naming the file and what was expected and
found, through the loader and through ``tlkit verify RUNDIR`` (exit 2, one line)."""

from __future__ import annotations

import io
import json
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import learners
from learners import load_scenario
from learners.model.policy import tables_digest
from tlkit.cli import main
from tlkit.errors import PolicyError


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("policy") / "run"
    learners.train_run(load_scenario("paper"), "semi", out, seeds=[0, 1], episodes=20)
    return out


@pytest.fixture
def run(trained, tmp_path) -> Path:
    copy = tmp_path / "run"
    shutil.copytree(trained, copy)
    return copy


def _arrays(run: Path) -> dict[str, np.ndarray]:
    with np.load(run / "policy.npz", allow_pickle=False) as data:
        return {name: data[name] for name in data.files}


def _savez(path: Path, **arrays: np.ndarray) -> None:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    path.write_bytes(buffer.getvalue())


def _save_npy(path: Path) -> None:
    with path.open("wb") as handle:  # np.save would append .npy to the name
        np.save(handle, np.zeros(3))


def _with_tables(change: Callable[[np.ndarray], np.ndarray]) -> Callable[[Path], None]:
    def damage(run: Path) -> None:
        arrays = _arrays(run)
        _savez(run / "policy.npz", tables=change(arrays["tables"].copy()), seeds=arrays["seeds"])
    return damage


def _nan(tables: np.ndarray) -> np.ndarray:
    tables[1, 0, 3, 2, 1] = np.nan
    return tables


def _inf(tables: np.ndarray) -> np.ndarray:
    tables[0, 1, 0, 0, 0] = -np.inf
    return tables


def _nudged(tables: np.ndarray) -> np.ndarray:
    tables[0, 0, 0, 0, 0] += 1e-9
    return tables


DAMAGES: dict[str, tuple[Callable[[Path], None], str]] = {
    "empty": (lambda r: (r / "policy.npz").write_bytes(b""), "not a readable policy file: it is empty (0 bytes); expected the NumPy .npz"),
    "truncated": (lambda r: (r / "policy.npz").write_bytes((r / "policy.npz").read_bytes()[:300]),
                  "not a readable policy file (300 bytes, damaged or truncated: File is not a zip file)"),
    "text": (lambda r: (r / "policy.npz").write_text("hello\n"), "not a readable policy file (6 bytes, damaged or truncated: not a zip archive)"),
    "npy": (lambda r: _save_npy(r / "policy.npz"), "not a readable policy file: a single .npy array; expected the NumPy .npz"),
    "no tables": (lambda r: _savez(r / "policy.npz", seeds=np.arange(2)),
                  "expected arrays 'tables' and 'seeds', found 'seeds' (missing 'tables')"),
    "int tables": (_with_tables(lambda t: t.astype(np.int32)), "array 'tables' must be float64, found int32"),
    "wrong shape": (_with_tables(lambda t: t[:, :, :5]),
                    "array 'tables' has shape (2, 2, 5, 8, 4), expected (2, 2, 25, 8, 4)"),
    "nan": (_with_tables(_nan), "holds 1 NaN or infinite entries (the first nan at seed 1, index (0, 3, 2, 1))"),
    "inf": (_with_tables(_inf), "holds 1 NaN or infinite entries (the first -inf at seed 0, index (1, 0, 0, 0))"),
    "changed": (_with_tables(_nudged), "the file was changed after training or comes from another run"),
    "seeds": (lambda r: _savez(r / "policy.npz", tables=_arrays(r)["tables"], seeds=np.array([0, 7])),
              "holds seeds [0, 7], policy.json records [0, 1]"),
}


def _expect(damage: str) -> str:
    return DAMAGES[damage][1]


@pytest.mark.parametrize("damage", DAMAGES)
def test_the_loader_names_the_file_and_the_damage(run, damage):
    DAMAGES[damage][0](run)
    with pytest.raises(PolicyError) as caught:
        learners.load_policy(run, seed_index=1)
    message = str(caught.value)
    assert message.startswith(f"{run / 'policy.npz'}: ") and _expect(damage) in message
    assert "\n" not in message


@pytest.mark.parametrize("damage", DAMAGES)
def test_verify_reports_the_damage_in_one_line(run, damage, capsys):
    DAMAGES[damage][0](run)
    assert main(["verify", str(run), "--episodes", "10"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert err.startswith(f"tlkit verify: error: {run / 'policy.npz'}: ") and _expect(damage) in err


def test_tables_from_another_run_of_the_same_scenario_are_refused(run, tmp_path):
    other = tmp_path / "other"
    learners.train_run(load_scenario("paper"), "semi", other, seeds=[0, 1], episodes=25)
    shutil.copyfile(other / "policy.npz", run / "policy.npz")
    with pytest.raises(PolicyError, match="SHA-256 is [0-9a-f]{16}\\.\\.\\., policy.json records [0-9a-f]{16}"):
        learners.load_policy(run)


def test_the_metadata_records_the_tables_digest(run):
    meta = json.loads((run / "policy.json").read_text())
    tables = _arrays(run)["tables"]
    assert meta["tables"] == {"dtype": "float64", "shape": [2, 2, 25, 8, 4], "sha256": tables_digest(tables)}
    assert len(meta["tables"]["sha256"]) == 64


def test_a_policy_file_without_the_digest_still_loads(run):
    path = run / "policy.json"
    meta = json.loads(path.read_text())
    del meta["tables"]  # as written before the digest was recorded
    path.write_text(json.dumps(meta))
    policy = learners.load_policy(run, seed_index=1)
    assert policy.seed == 1 and np.array_equal(policy.table, _arrays(run)["tables"][1])


@pytest.mark.parametrize(("record", "found"), [
    ("not a table", "'tables' must give dtype, shape and sha256, found 'not a table'"),
    ({"dtype": "float32", "shape": [2, 2, 25, 8, 4], "sha256": "0" * 64}, "policy.json records float32"),
    ({"dtype": "float64", "shape": [3, 2, 25, 8, 4], "sha256": "0" * 64}, "policy.json records float64 (3, 2"),
])
def test_a_malformed_digest_record_is_named(run, record, found):
    path = run / "policy.json"
    meta = json.loads(path.read_text())
    meta["tables"] = record
    path.write_text(json.dumps(meta))
    with pytest.raises(PolicyError, match=None) as caught:
        learners.load_policy(run)
    assert found in str(caught.value)


@pytest.mark.parametrize(("key", "value", "found"), [
    ("table_shape", "big", "table_shape must be a list of sizes, found 'big'"),
    ("algo", ["semi"], "algo must be one of semi, centralized, found ['semi']"),
    ("scenario", 3, "'scenario' must be a table of the scenario's settings, found int"),
])
def test_malformed_metadata_fields_are_named(run, key, value, found):
    path = run / "policy.json"
    meta = json.loads(path.read_text())
    meta[key] = value
    path.write_text(json.dumps(meta))
    with pytest.raises(PolicyError) as caught:
        learners.load_policy(run)
    assert str(caught.value).startswith(str(path)) and found in str(caught.value)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_cut_or_flipped_byte_is_refused_or_harmless(trained, tmp_path_factory, data):
    """Whatever byte of policy.npz is cut or changed, loading refuses it or gives the tables as trained."""
    run = tmp_path_factory.mktemp("damaged") / "run"
    shutil.copytree(trained, run)
    original = _arrays(trained)["tables"]
    raw = bytearray((run / "policy.npz").read_bytes())
    if data.draw(st.booleans(), label="cut"):
        raw = raw[:data.draw(st.integers(0, len(raw) - 1), label="length")]
    else:
        where = data.draw(st.integers(0, len(raw) - 1), label="position")
        raw[where] ^= data.draw(st.integers(1, 255), label="xor")
    (run / "policy.npz").write_bytes(bytes(raw))
    try:
        policy = learners.load_policy(run, seed_index=1)
    except PolicyError as error:
        assert str(error).startswith(f"{run / 'policy.npz'}: ")
    else:
        assert np.array_equal(policy.table, original[1])


def test_the_archive_is_a_plain_zip_of_two_arrays(trained):
    with zipfile.ZipFile(trained / "policy.npz") as archive:
        assert sorted(archive.namelist()) == ["seeds.npy", "tables.npy"]


def test_policy_files_from_a_run_of_another_scenario_are_refused(run, tmp_path, capsys):
    other = tmp_path / "other"  # same spec and grid, hence the same automaton and table shape
    learners.train_run(load_scenario("paper-slip"), "semi", other, seeds=[0, 1], episodes=20)
    for name in ("policy.npz", "policy.json"):
        shutil.copyfile(other / name, run / name)
    with pytest.raises(PolicyError, match="trained on a scenario other than the run's scenario.json "
                                          r"\(they differ in description, grid, learning\)"):
        learners.load_policy(run)
    assert main(["verify", str(run), "--episodes", "10"]) == 2
    assert "the policy files come from another run" in capsys.readouterr().err
