"""The top-level handler: one line and a distinct exit code for every kind of failure."""

from __future__ import annotations

import argparse
import errno
import re
import subprocess
import sys
from pathlib import Path

import pytest

from firmware_proto import messages as m
from firmware_proto.codec import encode_frame
from hil import cli
from hil.errors import HilError
from tests.badinput.conftest import last_line, run_hil


def _raising(exc: BaseException):
    def func(_args):
        raise exc
    return func


class _OneCommandParser:
    def __init__(self, func):
        self.func = func

    def parse_args(self, argv):
        return argparse.Namespace(func=self.func)


def _with_command(monkeypatch, func) -> None:
    monkeypatch.setattr(cli, "build_parser", lambda: _OneCommandParser(func))


def test_user_error_is_one_line_exit_2(monkeypatch, capfd):
    _with_command(monkeypatch, _raising(HilError("rig.toml: [mechanism] base_radius_mm:\nmust be > 0")))
    code, out, err = run_hil(["any"], capfd=capfd)
    assert code == 2
    assert err == "hil: error: rig.toml: [mechanism] base_radius_mm:; must be > 0\n"


def test_bug_gives_one_line_and_a_traceback_file(monkeypatch, capfd, tmp_path):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr("tempfile.tempdir", None)
    _with_command(monkeypatch, _raising(ZeroDivisionError("division by zero")))
    code, out, err = run_hil(["any"], capfd=capfd)
    assert code == cli.EXIT_BUG
    assert err.count("\n") == 1
    match = re.fullmatch(r"hil: internal error: ZeroDivisionError: division by zero "
                         r"\(this is a bug; the traceback is in (\S+)\)\n", err)
    assert match, err
    path = Path(match.group(1))
    assert path.parent == tmp_path
    text = path.read_text()
    assert "Traceback (most recent call last)" in text and "ZeroDivisionError" in text


def test_environment_error_names_the_file(monkeypatch, capfd):
    _with_command(monkeypatch, _raising(OSError(errno.ENOSPC, "No space left on device", "/data/s.mcap.part")))
    code, _, err = run_hil(["any"], capfd=capfd)
    assert (code, last_line(err)) == (2, "hil: error: /data/s.mcap.part: No space left on device")


@pytest.mark.parametrize("exc, code, line", [
    (KeyboardInterrupt(), cli.EXIT_INTERRUPTED, "hil: interrupted"),
    (BrokenPipeError(), cli.EXIT_BROKEN_PIPE, ""),
])
def test_interrupt_and_broken_pipe(monkeypatch, capfd, exc, code, line):
    _with_command(monkeypatch, _raising(exc))
    got, _, err = run_hil(["any"], capfd=capfd)
    assert (got, last_line(err)) == (code, line)


def test_broken_pipe_of_a_real_process(tmp_path):
    """`hil ... | head -1` ends quietly: no traceback when the reader goes away."""
    capture = tmp_path / "capture.bin"
    capture.write_bytes(b"".join(encode_frame(m.Ping(), seq & 0xFFFF) for seq in range(20_000)))
    proc = subprocess.Popen([sys.executable, "-m", "hil", "proto", "decode", str(capture)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.read(10)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=60)
    assert "Traceback" not in err, err
    assert proc.returncode in (0, cli.EXIT_BROKEN_PIPE)
