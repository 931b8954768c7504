"""Reading the text files a user hands to `hil` (rigs, estimator configurations, trajectory and
points CSVs) so that a wrong file gives one line naming it, never a hang or a traceback.

- Reading (regular files only, a size cap, UTF-8 with or without a BOM) is vision.textfile's, the
  one implementation; here its failures are TextFileErrors.
- TOML through tomllib, with the failures tomllib does not type: integers of more than 4300
  digits (ValueError) and nesting deep enough to exhaust the interpreter's stack
  (RecursionError).
"""

from __future__ import annotations

import re
import tomllib

from hil.errors import HilError
from vision.textfile import decode_file_text, read_file_bytes

# Rig and configuration files are a few kB; trajectory CSVs of hours at 1 kHz stay below this.
DEFAULT_MAX_BYTES = 64 * 1024 * 1024
TOML_MAX_BYTES = 1024 * 1024


class TextFileError(HilError):
    """A user text file that cannot be read or parsed. `key` is `(file)` for the file itself
    and `(syntax)` for its content, so loaders with keyed errors can re-raise it as theirs."""

    def __init__(self, file, problem: str, key: str = "(file)"):
        self.file, self.problem, self.key = str(file), problem, key
        super().__init__(f"{self.file}: {problem}")


def read_bytes(path, *, max_bytes: int = DEFAULT_MAX_BYTES, what: str = "") -> bytes:
    """The whole content of a regular file of at most `max_bytes` bytes."""
    return read_file_bytes(path, TextFileError, max_bytes=max_bytes, what=what)


def decode_utf8(data: bytes, source) -> str:
    """UTF-8 text without its byte-order mark; a bad byte is named by offset and line."""
    return decode_file_text(data, source, TextFileError)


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
