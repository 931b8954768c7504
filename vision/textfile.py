"""Reading the JSON files a user hands to vision (calibrations, synthetic truth) so that a wrong
path gives one line: regular files only (a FIFO's open would wait for a writer, /dev/zero never
ends), a size cap, UTF-8 with or without a byte-order mark.

The same rules as hil.textfile, which reads the harness's files; vision keeps its own small copy
so that it depends on nothing in hil beyond its error base class.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

MAX_BYTES = 256 * 1024 * 1024  # a truth file of a long synthetic video is tens of MB


def read_text(path, error: type[Exception], *, max_bytes: int = MAX_BYTES) -> str:
    """The text of a regular UTF-8 file; any failure is `error("PATH: cannot read: ...")`."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            mode = st.st_mode
            kind = ("a directory" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
                    else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a socket")
            raise error(f"{path}: cannot read: {kind}, expected a regular file")
        if st.st_size > max_bytes:
            raise error(f"{path}: cannot read: {st.st_size} bytes, larger than the limit of {max_bytes} bytes")
        with os.fdopen(os.dup(fd), "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        offset = exc.start + (3 if data.startswith(b"\xef\xbb\xbf") else 0)  # utf-8-sig counts after the BOM
        line = data.count(b"\n", 0, offset) + 1
        raise error(f"{path}: not UTF-8 text: byte 0x{data[offset]:02x} at byte offset {offset} (line {line})") from None
