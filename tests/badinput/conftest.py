"""The table-driven bad-input suite's harness.

Each test module here holds a table of `Case`s: a command line, the files it finds, and the
one line it must print on stderr with its exit code. `check_case` runs the command through the
real `hil` entry point (in-process, so the suite stays fast; `subprocess=True` for cases that
need a process of their own: signals, hangs, a real stdin), and asserts

- the exact one-line message (placeholders `{tmp}` for the case's folder, `{rigs}` for rigs/),
- the exit code,
- that no file in the case's folder changed, appeared or vanished, unless the case names the
  files it is allowed to create.
"""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest

from hil.cli import main as hil_main

ROOT = Path(__file__).resolve().parents[2]
RIGS = ROOT / "rigs"


@dataclass
class Case:
    """One bad input. `stderr` is the exact last line on stderr (after formatting with the
    placeholders); a value starting with `re:` is a regular expression that must match it whole.
    `setup(tmp)` lays out the files the command finds. `creates` are files (relative to tmp)
    the command may add; nothing else in tmp may change."""

    id: str
    argv: list[str]
    stderr: str
    code: int = 2
    setup: Callable[[Path], None] | None = None
    creates: tuple[str, ...] = ()
    subprocess: bool = False
    timeout_s: float = 60.0
    stdin: bytes | None = None
    env: dict[str, str] = field(default_factory=dict)


def snapshot(folder: Path) -> dict[str, tuple]:
    """Every entry below folder: kind, mode, size and content digest (symlinks by target)."""
    out: dict[str, tuple] = {}
    for dirpath, dirnames, filenames in os.walk(folder, followlinks=False):
        for name in dirnames + filenames:
            path = Path(dirpath) / name
            rel = str(path.relative_to(folder))
            st = path.lstat()
            if path.is_symlink():
                out[rel] = ("link", os.readlink(path))
            elif path.is_dir():
                out[rel] = ("dir", st.st_mode)
            elif path.is_file():
                out[rel] = ("file", st.st_mode, st.st_size, hashlib.sha256(path.read_bytes()).hexdigest())
            else:
                out[rel] = ("other", st.st_mode)
    return out


def _fill(text: str, tmp: Path) -> str:
    return text.replace("{tmp}", str(tmp)).replace("{rigs}", str(RIGS))


def run_hil(argv: list[str], *, subprocess_: bool = False, timeout_s: float = 60.0,
            stdin: bytes | None = None, env: dict[str, str] | None = None,
            capfd=None, cwd: Path | None = None) -> tuple[int, str, str]:
    """The `hil` command's exit code, stdout and stderr."""
    if subprocess_:
        full_env = {**os.environ, **(env or {}), "COLUMNS": "200"}
        proc = subprocess.run([sys.executable, "-m", "hil", *argv], input=stdin, capture_output=True,
                              timeout=timeout_s, env=full_env, cwd=cwd)
        return proc.returncode, proc.stdout.decode("utf-8", "replace"), proc.stderr.decode("utf-8", "replace")
    assert capfd is not None, "in-process runs need pytest's capfd"
    capfd.readouterr()
    old = Path.cwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        code = hil_main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(old)
    out, err = capfd.readouterr()
    return code, out, err


def last_line(text: str) -> str:
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1] if lines else ""


def check_case(case: Case, tmp: Path, capfd) -> tuple[int, str, str]:
    if case.setup is not None:
        case.setup(tmp)
    before = snapshot(tmp)
    argv = [_fill(a, tmp) for a in case.argv]
    code, out, err = run_hil(argv, subprocess_=case.subprocess, timeout_s=case.timeout_s,
                             stdin=case.stdin, env=case.env, capfd=capfd, cwd=tmp)
    line = last_line(err)
    expected = _fill(case.stderr, tmp)
    if expected.startswith("re:"):
        assert re.fullmatch(expected[3:], line), f"stderr line {line!r} does not match {expected[3:]!r}\n{err}"
    else:
        assert line == expected, f"stderr:\n{err}"
    assert "Traceback" not in err, err
    assert code == case.code, f"exit code {code}, expected {case.code}\nstderr:\n{err}"
    after = snapshot(tmp)
    allowed = {_fill(c, tmp) for c in case.creates}
    changed = {k for k in before.keys() | after.keys() if before.get(k) != after.get(k)} - allowed
    assert not changed, f"files changed by a refused command: {sorted(changed)}"
    return code, out, err


def parametrize(cases: list[Case]):
    return pytest.mark.parametrize("case", cases, ids=[c.id for c in cases])
