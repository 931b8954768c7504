"""Running the host C test programs."""

import subprocess
from pathlib import Path


def run_tool(programs: Path, args: list[str], stdin: bytes = b"", tool: str = "proto_tool") -> str:
    """Runs a host C program; proto_tool_avrcrc is the same tool with the AVR's CRC form."""
    result = subprocess.run(
        [str(programs / tool), *args], input=stdin, capture_output=True, timeout=60
    )
    assert result.returncode == 0, result.stdout.decode() + result.stderr.decode()
    return result.stdout.decode()
