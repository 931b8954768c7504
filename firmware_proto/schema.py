"""Loader and validator of messages.toml, the one definition of every message layout.

The generator (generate.py) and the tests read the definitions through this module; the
runtime codec does not (it uses the generated messages.py), so importing the codec never
parses TOML.
"""

from __future__ import annotations

import re
import tomllib
import zlib
from dataclasses import dataclass
from pathlib import Path

from firmware_proto.errors import SchemaError

MESSAGES_TOML = Path(__file__).with_name("messages.toml")

# type name -> (struct format char, size in bytes, C type, numpy dtype)
SCALAR_TYPES = {
    "u8": ("B", 1, "uint8_t", "u1"),
    "i8": ("b", 1, "int8_t", "i1"),
    "u16": ("H", 2, "uint16_t", "<u2"),
    "i16": ("h", 2, "int16_t", "<i2"),
    "u32": ("I", 4, "uint32_t", "<u4"),
    "i32": ("i", 4, "int32_t", "<i4"),
    "f32": ("f", 4, "float", "<f4"),
}

_ARRAY = re.compile(r"^([a-z0-9]+)\[([0-9]+)\]$")
_BYTES = re.compile(r"^bytes<=([0-9]+)$")
_IDENT = re.compile(r"^[a-z][a-z0-9_]*$")
_MSG_NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")


@dataclass(frozen=True)
class Field:
    name: str
    type: str  # as written in messages.toml
    base: str  # scalar type name, or "bytes"
    count: int  # array length; 1 for scalars; maximum length for bytes
    doc: str

    @property
    def is_bytes(self) -> bool:
        return self.base == "bytes"

    @property
    def is_array(self) -> bool:
        return not self.is_bytes and _ARRAY.match(self.type) is not None

    @property
    def size(self) -> int:
        """Fixed size in bytes; for bytes<=N the maximum."""
        return self.count if self.is_bytes else SCALAR_TYPES[self.base][1] * self.count


@dataclass(frozen=True)
class Message:
    name: str
    id: int
    dir: str
    doc: str
    fields: tuple[Field, ...]

    @property
    def fixed_size(self) -> int:
        """Bytes of the fixed-size fields (everything but a trailing bytes<=N)."""
        return sum(f.size for f in self.fields if not f.is_bytes)

    @property
    def variable(self) -> Field | None:
        return self.fields[-1] if self.fields and self.fields[-1].is_bytes else None

    @property
    def min_payload(self) -> int:
        return self.fixed_size

    @property
    def max_payload(self) -> int:
        v = self.variable
        return self.fixed_size + (v.count if v else 0)

    @property
    def class_name(self) -> str:
        return "".join(part.capitalize() for part in self.name.split("_"))


@dataclass(frozen=True)
class Schema:
    major: int
    minor: int
    max_payload: int
    messages: tuple[Message, ...]

    def canonical(self) -> str:
        """The text hashed into SCHEMA_HASH: everything that shapes the wire, nothing else
        (docs and field order in the file are wire-relevant only through this)."""
        lines = [f"max_payload={self.max_payload}"]
        for m in sorted(self.messages, key=lambda m: m.id):
            fields = ",".join(f"{f.name}:{f.type}" for f in m.fields)
            lines.append(f"{m.id:#04x} {m.name} {m.dir} {fields}")
        return "\n".join(lines) + "\n"

    @property
    def schema_hash(self) -> int:
        """CRC-32 (IEEE 802.3, zlib) of canonical()."""
        return zlib.crc32(self.canonical().encode("ascii")) & 0xFFFFFFFF

    def by_name(self, name: str) -> Message:
        for m in self.messages:
            if m.name == name:
                return m
        raise KeyError(name)


def _parse_field(path: Path, msg_name: str, index: int, raw: object) -> Field:
    where = f"{path}: message {msg_name}: fields[{index}]"
    if not isinstance(raw, dict):
        raise SchemaError(f"{where}: expected a table with name and type")
    name, ftype = raw.get("name"), raw.get("type")
    if not isinstance(name, str) or not _IDENT.match(name):
        raise SchemaError(f"{where}: key 'name' must be a lower-case identifier, got {name!r}")
    if not isinstance(ftype, str):
        raise SchemaError(f"{where} ({name}): key 'type' missing")
    unknown = set(raw) - {"name", "type", "doc"}
    if unknown:
        raise SchemaError(f"{where} ({name}): unknown keys {sorted(unknown)}")
    if ftype in SCALAR_TYPES:
        base, count = ftype, 1
    elif (m := _ARRAY.match(ftype)) and m.group(1) in SCALAR_TYPES:
        base, count = m.group(1), int(m.group(2))
        if count < 1:
            raise SchemaError(f"{where} ({name}): array length must be at least 1")
    elif m := _BYTES.match(ftype):
        base, count = "bytes", int(m.group(1))
        if count < 1:
            raise SchemaError(f"{where} ({name}): bytes<=N needs N >= 1")
    else:
        raise SchemaError(f"{where} ({name}): unknown type {ftype!r}")
    return Field(name, ftype, base, count, str(raw.get("doc", "")))


def load_schema(path: Path | str = MESSAGES_TOML) -> Schema:
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SchemaError(f"{path}: {exc}") from None
    proto = data.get("protocol")
    if not isinstance(proto, dict):
        raise SchemaError(f"{path}: missing [protocol] table")
    for key in ("major", "minor", "max_payload"):
        if not isinstance(proto.get(key), int) or proto[key] < 0:
            raise SchemaError(f"{path}: [protocol] {key} must be a non-negative integer")
    if not 1 <= proto["max_payload"] <= 240:
        raise SchemaError(f"{path}: [protocol] max_payload must be 1..240 (a frame stays below COBS's 254-byte block)")
    messages: list[Message] = []
    seen_ids: dict[int, str] = {}
    for i, raw in enumerate(data.get("message", [])):
        name = raw.get("name")
        if not isinstance(name, str) or not _MSG_NAME.match(name):
            raise SchemaError(f"{path}: message[{i}]: key 'name' must be UPPER_CASE, got {name!r}")
        mid = raw.get("id")
        if not isinstance(mid, int) or not 0x01 <= mid <= 0xFF:
            raise SchemaError(f"{path}: message {name}: key 'id' must be 0x01..0xFF, got {mid!r}")
        if mid in seen_ids:
            raise SchemaError(f"{path}: message {name}: id {mid:#04x} already used by {seen_ids[mid]}")
        if name in seen_ids.values():
            raise SchemaError(f"{path}: message {name}: name defined twice")
        seen_ids[mid] = name
        direction = raw.get("dir")
        if direction not in ("h2d", "d2h"):
            raise SchemaError(f"{path}: message {name}: key 'dir' must be 'h2d' or 'd2h', got {direction!r}")
        unknown = set(raw) - {"name", "id", "dir", "doc", "fields"}
        if unknown:
            raise SchemaError(f"{path}: message {name}: unknown keys {sorted(unknown)}")
        fields = tuple(_parse_field(path, name, j, f) for j, f in enumerate(raw.get("fields", [])))
        names = [f.name for f in fields]
        if len(set(names)) != len(names):
            raise SchemaError(f"{path}: message {name}: duplicate field names")
        for f in fields[:-1]:
            if f.is_bytes:
                raise SchemaError(f"{path}: message {name}: field {f.name}: bytes<=N only as the last field")
        msg = Message(name, mid, direction, str(raw.get("doc", "")), fields)
        if msg.max_payload > proto["max_payload"]:
            raise SchemaError(
                f"{path}: message {name}: payload up to {msg.max_payload} bytes exceeds max_payload {proto['max_payload']}"
            )
        messages.append(msg)
    if not messages:
        raise SchemaError(f"{path}: no [[message]] tables")
    return Schema(proto["major"], proto["minor"], proto["max_payload"], tuple(messages))
