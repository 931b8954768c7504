import subprocess
from pathlib import Path

import pytest

C_DIR = Path(__file__).resolve().parents[2] / "firmware_proto" / "c"


@pytest.fixture(scope="session")
def c_programs() -> Path:
    """The host C test programs, built with gcc (incremental, so cheap after make build)."""
    subprocess.run(["make", "--no-print-directory", "-s", "-C", str(C_DIR), "host"], check=True, capture_output=True)
    return C_DIR / "build" / "host"
