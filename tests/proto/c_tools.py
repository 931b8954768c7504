"""Running the host C test programs."""

import subprocess
from pathlib import Path


def run_tool(programs: Path, args: list[str], stdin: bytes = b"") -> str:
    result = subprocess.run(
        [str(programs / "proto_tool"), *args], input=stdin, capture_output=True, timeout=60
    )
    assert result.returncode == 0, result.stdout.decode() + result.stderr.decode()
    return result.stdout.decode()
