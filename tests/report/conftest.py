import pytest

from tests.report.synthetic_session import synthetic_session


@pytest.fixture(scope="session")
def make_session():
    return synthetic_session


@pytest.fixture(scope="session")
def report_dir(tmp_path_factory):
    from hil.report import write_report

    out = tmp_path_factory.mktemp("report")
    write_report([synthetic_session()], out)
    return out
