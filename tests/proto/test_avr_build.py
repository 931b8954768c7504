"""The C codec builds for the ATmega2560 with avr-gcc within its flash and RAM budget."""

import re
import shutil
import subprocess

import pytest

from .conftest import C_DIR


@pytest.mark.firmware
def test_codec_builds_for_atmega2560_within_budget():
    assert shutil.which("avr-gcc"), "avr-gcc missing (make test installs gcc-avr when root)"
    result = subprocess.run(["make", "--no-print-directory", "-C", str(C_DIR), "avr"], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    m = re.search(r"flash (\d+) B \(budget 4096\), static RAM (\d+) B \(budget 512\)", result.stdout)
    assert m, result.stdout
    flash, ram = int(m.group(1)), int(m.group(2))
    assert 0 < flash <= 4096
    # the parser (receive buffer + state + counters) and one transmit frame, nothing more
    assert 2 * 136 <= ram <= 512
