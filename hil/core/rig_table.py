"""The validating reader of a rig file's TOML tables and the rig file's error: every value is
checked for type, shape, range and finiteness, every failure names the file and the full key, and
the keys nobody asked for are reported (a typo never silently takes a default). The rig loader
(`hil.core.rig`) reads every section through it, and so do the readers of the sections a kind or
a model owns (`from_table` of each mechanism kind, the `[emulator]` error model, the
`[disturbance.uav]` table, the estimator configuration)."""

from __future__ import annotations

import math

import numpy as np

from hil.errors import HilError


class RigFileError(HilError):
    """A rig file that cannot be used; names the file, the key and the problem."""

    def __init__(self, file: str, key: str, problem: str):
        self.file, self.key, self.problem = str(file), key, problem
        super().__init__(f"{self.file}: {key}: {problem}")


class TableReader:
    """Validating access to one TOML table; every failure names file and full key.

    Keys a reader never asked for are reported by ``finish()`` so that typos
    (``stroke_m`` for ``stroke_mm``) fail loudly instead of silently taking defaults.
    """

    def __init__(self, table: dict, file: str, prefix: str, error: type = None):
        self.error = error or RigFileError
        if not isinstance(table, dict):
            raise self.error(file, prefix, f"expected a table, got {type(table).__name__}")
        self.table, self.file, self.prefix = table, file, prefix
        self._seen: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}.{name}" if self.prefix else name

    def fail(self, name: str, problem: str):
        raise self.error(self.file, self.key(name), problem)

    def has(self, name: str) -> bool:
        return name in self.table

    def _get(self, name: str, default, required: bool):
        self._seen.add(name)
        if name not in self.table:
            if required:
                self.fail(name, "missing (required)")
            return default
        return self.table[name]

    def number(self, name, *, lo=-math.inf, hi=math.inf, default=None, required=True, lo_open=False):
        value = self._get(name, default, required and default is None)
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(name, f"expected a number, got {_short(value)}")
        try:
            value = float(value)
        except OverflowError:
            self.fail(name, f"integer {_short(value)} is too large for a number (beyond ±1.8e308)")
        if not math.isfinite(value):
            self.fail(name, f"must be finite, got {value!r}")
        if value < lo or value > hi or (lo_open and value == lo):
            bound = f"({lo}, {hi}]" if lo_open else f"[{lo}, {hi}]"
            self.fail(name, f"{value:g} outside the allowed range {bound}")
        return value

    def integer(self, name, *, lo, hi, default=None, required=True):
        value = self._get(name, default, required and default is None)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(name, f"expected an integer, got {_short(value)}")
        if not lo <= value <= hi:
            self.fail(name, f"{_short(value)} outside the allowed range [{lo}, {hi}]")
        return value

    def string(self, name, *, default=None, required=True, choices=None, max_len=200):
        value = self._get(name, default, required and default is None)
        if value is None:
            return None
        if not isinstance(value, str) or not value:
            self.fail(name, f"expected a non-empty string, got {value!r}")
        if len(value) > max_len:
            self.fail(name, f"longer than {max_len} characters")
        if choices is not None and value not in choices:
            self.fail(name, f"{value!r} is not one of {', '.join(map(repr, choices))}")
        return value

    def matrix(self, name, shape, *, default=None, required=True, limit_abs=math.inf):
        value = self._get(name, default, required and default is None)
        if value is None:
            return None
        # numpy would take True as 1.0 and "1.5" as 1.5: only TOML numbers are numbers here
        bad = _first_non_number(value)
        if bad is not None:
            self.fail(name, f"expected numbers of shape {list(shape)}, got {_short(bad)}")
        try:
            arr = np.array(value, dtype=float)
        except OverflowError:
            self.fail(name, "an integer too large for a number (beyond ±1.8e308)")
        except (TypeError, ValueError):
            self.fail(name, f"expected numbers of shape {list(shape)}, got {_short(value)}")
        if arr.shape != tuple(shape):
            self.fail(name, f"expected shape {list(shape)}, got {list(arr.shape)}")
        if not np.all(np.isfinite(arr)):
            self.fail(name, "all values must be finite")
        if np.any(np.abs(arr) > limit_abs):
            self.fail(name, f"values beyond ±{limit_abs:g} (wrong unit?)")
        return arr

    def boolean(self, name, *, default=None, required=True):
        value = self._get(name, default, required and default is None)
        if not isinstance(value, bool):
            self.fail(name, f"expected true or false, got {_short(value)}")
        return value

    def range(self, name, *, lo=-math.inf, hi=math.inf, required=True):
        arr = self.matrix(name, (2,), required=required)
        if arr is None:
            return None
        if not arr[0] < arr[1]:
            self.fail(name, f"expected [low, high] with low < high, got {arr.tolist()}")
        if arr[0] < lo or arr[1] > hi:
            self.fail(name, f"{arr.tolist()} not within [{lo}, {hi}]")
        return (float(arr[0]), float(arr[1]))

    def subtable(self, name, *, required=True) -> "TableReader":
        value = self._get(name, {} if not required else None, required)
        return TableReader(value, self.file, self.key(name), self.error)

    def table_list(self, name) -> list["TableReader"]:
        value = self._get(name, None, True)
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            self.fail(name, "expected an array of tables ([[" + self.key(name) + "]])")
        return [TableReader(v, self.file, f"{self.key(name)}[{i}]", self.error) for i, v in enumerate(value)]

    def finish(self, *, allow: tuple[str, ...] = ()):
        unknown = sorted(set(self.table) - self._seen - set(allow))
        if unknown:
            self.fail(unknown[0], "unknown key (misspelt?)")


def _short(value, limit: int = 60) -> str:
    """A value for a message, spelt as in TOML where Python differs, and cut so that a huge
    value stays one readable line."""
    if isinstance(value, bool):
        return f"{str(value).lower()} (a boolean)"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**30:
        return f"{str(value)[:12]}… ({len(str(abs(value)))} digits)"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _first_non_number(value):
    """The first leaf of nested lists that is not an int or float (bool excluded), else None."""
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, list):
            stack.extend(reversed(item))
        elif isinstance(item, bool) or not isinstance(item, (int, float)):
            return item
    return None
