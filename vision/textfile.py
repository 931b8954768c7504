"""Reading the files a user hands to the bench so that a wrong path gives one line naming it,
never a hang or a traceback. This is the one implementation: hil.host.textfile (rigs, estimator
configurations, CSVs) uses it with its own error type; vision reads calibrations and synthetic
truth through `read_text(path, error)`.

- Only regular files are read: `/dev/zero`, a FIFO or a directory is refused before it is opened
  for reading (a FIFO's open would block until a writer appears).
- A size cap: a file larger than any real input is refused rather than read into memory.
- UTF-8, with or without a byte-order mark; a bad byte is named by its byte offset and line.

Failures are raised as `fail(path, problem)`, an exception built by the caller.
"""

from __future__ import annotations

import codecs
import os
import stat
from collections.abc import Callable
from pathlib import Path

MAX_BYTES = 256 * 1024 * 1024  # a truth file of a long synthetic video is tens of MB

Fail = Callable[[object, str], Exception]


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


def read_file_bytes(path, fail: Fail, *, max_bytes: int = MAX_BYTES, what: str = "") -> bytes:
    """The whole content of a regular file of at most `max_bytes` bytes."""
    path = Path(path)
    try:
        st = os.stat(path)
    except OSError as exc:
        raise fail(path, f"cannot read{_sp(what)}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise fail(path, f"cannot read{_sp(what)}: {_kind(st.st_mode)}, expected a regular file")
    try:
        # O_NONBLOCK: should the path become a FIFO after the stat, the open does not wait for a writer
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise fail(path, f"cannot read{_sp(what)}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise fail(path, f"cannot read{_sp(what)}: {_kind(st.st_mode)}, expected a regular file")
        if st.st_size > max_bytes:
            raise fail(path, f"cannot read{_sp(what)}: {st.st_size} bytes, larger than the limit of {max_bytes} bytes")
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > max_bytes:  # the file grew while being read
                raise fail(path, f"cannot read{_sp(what)}: larger than the limit of {max_bytes} bytes")
    except OSError as exc:
        raise fail(path, f"cannot read{_sp(what)}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    return b"".join(chunks)


def decode_file_text(data: bytes, source, fail: Fail) -> str:
    """UTF-8 text without its byte-order mark; a bad byte is named by offset and line."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        # offsets of utf-8-sig errors count from after a BOM
        offset = exc.start + (len(codecs.BOM_UTF8) if data.startswith(codecs.BOM_UTF8) else 0)
        line = data.count(b"\n", 0, offset) + 1
        raise fail(source, f"not UTF-8 text: byte 0x{data[offset]:02x} at byte offset {offset} (line {line})") from None


def read_text(path, error: type[Exception], *, max_bytes: int = MAX_BYTES) -> str:
    """The text of a regular UTF-8 file; any failure is `error("PATH: problem")`."""
    def fail(file, problem: str) -> Exception:
        return error(f"{file}: {problem}")

    return decode_file_text(read_file_bytes(path, fail, max_bytes=max_bytes), path, fail)
