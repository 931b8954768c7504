"""The harness's bench-fixture tests, run against the firmware on the virtual board.

tests/harness/test_bench_fixture.py is written against the `bench` fixture of hil's pytest
plugin; tests/firmware/conftest.py overrides `bench` with the virtual board behind a pty, so
collecting those test functions here runs the same assertions on the real firmware."""

from __future__ import annotations

import importlib.util

import pytest

from hil.devices.virtual_board import REPO_ROOT

HARNESS_TESTS = REPO_ROOT / "tests" / "harness" / "test_bench_fixture.py"


@pytest.mark.firmware
def test_the_harness_bench_tests_are_there():
    assert HARNESS_TESTS.is_file(), f"{HARNESS_TESTS} moved: point this module at the harness's bench tests"


if HARNESS_TESTS.is_file():
    _spec = importlib.util.spec_from_file_location("harness_bench_fixture_tests", HARNESS_TESTS)
    _module = importlib.util.module_from_spec(_spec)
    _spec.loader.exec_module(_module)
    for _name in dir(_module):
        if _name.startswith("test_"):
            globals()[_name] = pytest.mark.firmware(getattr(_module, _name))
