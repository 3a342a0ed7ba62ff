"""How ``make test`` shares the tests between its workers (``tests/conftest.py``, ``--dist loadgroup``): a test that
uses a fixture its own file builds once joins its file's group, so one worker builds that fixture; the others go to
any worker."""

from __future__ import annotations

import pytest

HERE = "tests/test_worker_groups.py"


@pytest.fixture(scope="module")
def built_once():
    return object()


def test_a_test_of_a_fixture_its_file_builds_once_is_in_the_files_group(request, built_once):
    marker = request.node.get_closest_marker("xdist_group")
    assert marker is not None and marker.args == (HERE,)


def test_a_test_of_fixtures_built_elsewhere_goes_to_any_worker(request, tmp_path):
    # tmp_path rests on pytest's session fixture tmp_path_factory: built once per worker, not by this file
    assert request.node.get_closest_marker("xdist_group") is None

