import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from synthetic_session import synthetic_session  # noqa: E402


@pytest.fixture(scope="session")
def make_session():
    return synthetic_session


@pytest.fixture(scope="session")
def report_dir(tmp_path_factory):
    from hil.report import write_report

    out = tmp_path_factory.mktemp("report")
    write_report([synthetic_session()], out)
    return out
