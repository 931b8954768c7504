"""The decoded-frame record shared by the codec and the generated message classes."""

from __future__ import annotations

from typing import Any, NamedTuple


class Frame(NamedTuple):
    """One accepted frame: the decoded message and its header."""

    msg: Any
    seq: int
    flags: int
