"""Code generation from messages.toml, one module per output (`firmware_proto.generate`
is the command that runs them and writes the files): the Python message classes
(`codegen.python`), the C header and the host test programs' flat header (`codegen.c`), and
PROTOCOL.md's catalogue and size tables (`codegen.docs`). This module holds what all of them
share: the frame's fixed sizes and the spelling of an enum value.

The frame sizes are written here, not imported from firmware_proto.framing, because framing
imports the generated messages: the generator must run without them."""

from __future__ import annotations

HEADER_SIZE = 4  # msg_id, flags, seq (u16)
CRC_SIZE = 2


def enum_value(e, v) -> str:
    return f"{v.value:#06x}" if e.kind == "flags" else str(v.value)
