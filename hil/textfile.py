"""Reading the text files a user hands to `hil` (rigs, estimator configurations, trajectory and
points CSVs) so that a wrong file gives one line naming it, never a hang or a traceback.

- Only regular files are read: `/dev/zero`, a FIFO or a directory is refused before it is opened
  for reading (a FIFO's open would block until a writer appears).
- A size cap: a text file larger than any real input is refused rather than read into memory.
- UTF-8, with or without a byte-order mark; a bad byte is named by its byte offset and line.
- TOML through tomllib, with the failures tomllib does not type: integers of more than 4300
  digits (ValueError) and nesting deep enough to exhaust the interpreter's stack
  (RecursionError).
"""

from __future__ import annotations

import codecs
import os
import re
import stat
import tomllib
from pathlib import Path

from hil.errors import HilError

# Rig and configuration files are a few kB; trajectory CSVs of hours at 1 kHz stay below this.
DEFAULT_MAX_BYTES = 64 * 1024 * 1024
TOML_MAX_BYTES = 1024 * 1024


class TextFileError(HilError):
    """A user text file that cannot be read or parsed. `key` is `(file)` for the file itself
    and `(syntax)` for its content, so loaders with keyed errors can re-raise it as theirs."""

    def __init__(self, file, problem: str, key: str = "(file)"):
        self.file, self.problem, self.key = str(file), problem, key
        super().__init__(f"{self.file}: {problem}")


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _sp(what: str) -> str:
    return f" {what}" if what else ""


def read_bytes(path, *, max_bytes: int = DEFAULT_MAX_BYTES, what: str = "") -> bytes:
    """The whole content of a regular file of at most `max_bytes` bytes."""
    path = Path(path)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise TextFileError(path, f"cannot read{_sp(what)}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise TextFileError(path, f"cannot read{_sp(what)}: {_kind(st.st_mode)}, expected a regular file")
    try:
        # O_NONBLOCK: should the path become a FIFO after the stat, the open does not wait for a writer
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise TextFileError(path, f"cannot read{_sp(what)}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise TextFileError(path, f"cannot read{_sp(what)}: {_kind(st.st_mode)}, expected a regular file")
        if st.st_size > max_bytes:
            raise TextFileError(path, f"cannot read{_sp(what)}: {st.st_size} bytes, "
                                      f"larger than the limit of {max_bytes} bytes")
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > max_bytes:  # the file grew while being read
                raise TextFileError(path, f"cannot read{_sp(what)}: larger than the limit of {max_bytes} bytes")
    except OSError as exc:
        raise TextFileError(path, f"cannot read{_sp(what)}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    return b"".join(chunks)


def decode_utf8(data: bytes, source) -> str:
    """UTF-8 text without its byte-order mark; a bad byte is named by offset and line."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        # offsets of utf-8-sig errors count from after a BOM
        offset = exc.start + (len(codecs.BOM_UTF8) if data.startswith(codecs.BOM_UTF8) else 0)
        line = data.count(b"\n", 0, offset) + 1
        raise TextFileError(
            source, f"not UTF-8 text: byte 0x{data[offset]:02x} at byte offset {offset} (line {line})"
        ) from None


def read_text(path, *, max_bytes: int = DEFAULT_MAX_BYTES, what: str = "") -> str:
    """A user text file as str: regular file, size-capped, UTF-8 with an optional BOM."""
    return decode_utf8(read_bytes(path, max_bytes=max_bytes, what=what), path)


_LONG_INT = re.compile(r"\d[\d_]{4299,}")


def parse_toml(text: str, source) -> dict:
    """tomllib.loads with every failure as a one-line TextFileError (key `(syntax)`)."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TextFileError(source, f"not valid TOML: {exc}", "(syntax)") from None
    except RecursionError:
        raise TextFileError(source, "not valid TOML: arrays or tables nested too deeply", "(syntax)") from None
    except ValueError as exc:
        # CPython's limit on the digits int() converts (sys.get_int_max_str_digits(), 4300)
        long = _LONG_INT.search(text)
        if long is None:
            raise TextFileError(source, f"not valid TOML: {exc}", "(syntax)") from None
        line = text.count("\n", 0, long.start()) + 1
        raise TextFileError(source, f"not valid TOML: an integer with more than 4300 digits at line {line}",
                            "(syntax)") from None


def load_toml(path, *, what: str = "") -> tuple[str, dict]:
    """A TOML file's text and its parsed document."""
    text = read_text(path, max_bytes=TOML_MAX_BYTES, what=what)
    return text, parse_toml(text, path)
