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
_COUNTED = re.compile(r"^([a-z0-9]+)\[(?:([0-9]+)\*)?([a-z][a-z0-9_]*)\]$")
_BYTES = re.compile(r"^bytes<=([0-9]+)$")
_IDENT = re.compile(r"^[a-z][a-z0-9_]*$")
_MSG_NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")


@dataclass(frozen=True)
class Count:
    """An array length carried in bits [lsb, lsb + bits) of a u8 count field."""

    name: str
    lsb: int
    bits: int
    max: int
    doc: str = ""

    @property
    def mask(self) -> int:
        return (1 << self.bits) - 1


@dataclass(frozen=True)
class EnumValue:
    name: str
    value: int
    doc: str = ""


@dataclass(frozen=True)
class Enum:
    """An [[enum]] of messages.toml: kind "enum" (one value) or "flags" (bit masks)."""

    name: str
    kind: str
    doc: str
    values: tuple[EnumValue, ...]

    @property
    def c_prefix(self) -> str:
        return "PROTO_" + re.sub(r"(?<!^)(?=[A-Z])", "_", self.name).upper()


@dataclass(frozen=True)
class Field:
    name: str
    type: str  # as written in messages.toml
    base: str  # scalar type name, or "bytes"
    count: int  # array length (for a counted array its maximum); 1 for scalars; maximum length for bytes
    doc: str
    count_name: str | None = None  # the count this array is sized by
    per: int = 1  # values per counted item (imu: 6 registers per IMU)
    counts: tuple[Count, ...] = ()  # the counts this u8 field carries
    enum: str | None = None

    @property
    def is_bytes(self) -> bool:
        return self.base == "bytes"

    @property
    def is_counted(self) -> bool:
        return self.count_name is not None

    @property
    def is_carrier(self) -> bool:
        return bool(self.counts)

    @property
    def is_array(self) -> bool:
        return not self.is_bytes and (self.is_counted or _ARRAY.match(self.type) is not None)

    @property
    def size(self) -> int:
        """Fixed size in bytes; for bytes<=N and counted arrays the maximum."""
        return self.count if self.is_bytes else SCALAR_TYPES[self.base][1] * self.count

    def canonical(self) -> str:
        text = f"{self.name}:{self.type}"
        if self.counts:
            text += "{" + ",".join(f"{c.name}:{c.bits}<={c.max}" for c in self.counts) + "}"
        return text


@dataclass(frozen=True)
class Message:
    name: str
    id: int
    dir: str
    doc: str
    fields: tuple[Field, ...]

    @property
    def fixed_size(self) -> int:
        """Bytes of the fixed-size fields (everything but a trailing bytes<=N and counted arrays)."""
        return sum(f.size for f in self.fields if not f.is_bytes and not f.is_counted)

    @property
    def counts(self) -> tuple[Count, ...]:
        return tuple(c for f in self.fields for c in f.counts)

    @property
    def is_counted(self) -> bool:
        return any(f.is_counted for f in self.fields)

    @property
    def count_offset(self) -> int:
        """Payload offset of the first count field (all fields before it are fixed)."""
        offset = 0
        for f in self.fields:
            if f.is_carrier:
                return offset
            offset += f.size
        raise ValueError(f"{self.name} has no count field")

    @property
    def count_bytes(self) -> int:
        return sum(1 for f in self.fields if f.is_carrier)

    def payload_size(self, counts: dict[str, int]) -> int:
        """Payload bytes for the given counts (a counted message's one valid length)."""
        return sum(
            SCALAR_TYPES[f.base][1] * f.per * counts[f.count_name] if f.is_counted else f.size
            for f in self.fields
            if not f.is_bytes
        )

    @property
    def variable(self) -> Field | None:
        return self.fields[-1] if self.fields and self.fields[-1].is_bytes else None

    @property
    def min_payload(self) -> int:
        return self.fixed_size

    @property
    def max_payload(self) -> int:
        v = self.variable
        return sum(f.size for f in self.fields if not f.is_bytes) + (v.count if v else 0)

    @property
    def class_name(self) -> str:
        return "".join(part.capitalize() for part in self.name.split("_"))


@dataclass(frozen=True)
class Schema:
    major: int
    minor: int
    max_payload: int
    messages: tuple[Message, ...]
    enums: tuple[Enum, ...] = ()

    def canonical(self) -> str:
        """The text hashed into SCHEMA_HASH: everything that shapes the wire or the meaning
        of a value on it (layouts, counts and their maxima, enum and bit values), nothing
        else (no documentation), so a device whose state bits or NACK reasons were
        renumbered is refused at handshake like one whose layouts differ."""
        lines = [f"max_payload={self.max_payload}"]
        for m in sorted(self.messages, key=lambda m: m.id):
            fields = ",".join(f.canonical() + (f"={f.enum}" if f.enum else "") for f in m.fields)
            lines.append(f"{m.id:#04x} {m.name} {m.dir} {fields}")
        for e in self.enums:
            values = ",".join(f"{v.name}:{v.value:#x}" for v in e.values)
            lines.append(f"{e.kind} {e.name} {values}")
        return "\n".join(lines) + "\n"

    def enum(self, name: str) -> Enum:
        for e in self.enums:
            if e.name == name:
                return e
        raise KeyError(name)

    @property
    def schema_hash(self) -> int:
        """CRC-32 (IEEE 802.3, zlib) of canonical()."""
        return zlib.crc32(self.canonical().encode("ascii")) & 0xFFFFFFFF

    def by_name(self, name: str) -> Message:
        for m in self.messages:
            if m.name == name:
                return m
        raise KeyError(name)


def _parse_field(path: Path, msg_name: str, index: int, raw: object, enums: set[str],
                 known_counts: dict[str, Count]) -> Field:
    where = f"{path}: message {msg_name}: fields[{index}]"
    if not isinstance(raw, dict):
        raise SchemaError(f"{where}: expected a table with name and type")
    name, ftype = raw.get("name"), raw.get("type")
    if not isinstance(name, str) or not _IDENT.match(name):
        raise SchemaError(f"{where}: key 'name' must be a lower-case identifier, got {name!r}")
    if not isinstance(ftype, str):
        raise SchemaError(f"{where} ({name}): key 'type' missing")
    unknown = set(raw) - {"name", "type", "doc", "counts", "enum"}
    if unknown:
        raise SchemaError(f"{where} ({name}): unknown keys {sorted(unknown)}")
    enum = raw.get("enum")
    if enum is not None and (not isinstance(enum, str) or enum not in enums):
        raise SchemaError(f"{where} ({name}): key 'enum' names no [[enum]]: {enum!r}")
    counts = _parse_counts(where, name, ftype, raw.get("counts"))
    count_name, per = None, 1
    if ftype in SCALAR_TYPES:
        base, count = ftype, 1
    elif (m := _ARRAY.match(ftype)) and m.group(1) in SCALAR_TYPES:
        base, count = m.group(1), int(m.group(2))
        if count < 1:
            raise SchemaError(f"{where} ({name}): array length must be at least 1")
    elif (m := _COUNTED.match(ftype)) and m.group(1) in SCALAR_TYPES:
        base, count_name, per = m.group(1), m.group(3), int(m.group(2) or 1)
        if per < 1:
            raise SchemaError(f"{where} ({name}): values per counted item must be at least 1")
        if count_name not in known_counts:
            raise SchemaError(f"{where} ({name}): count {count_name!r} is not declared by an earlier count field")
        count = per * known_counts[count_name].max
    elif m := _BYTES.match(ftype):
        base, count = "bytes", int(m.group(1))
        if count < 1:
            raise SchemaError(f"{where} ({name}): bytes<=N needs N >= 1")
    else:
        raise SchemaError(f"{where} ({name}): unknown type {ftype!r}")
    return Field(name, ftype, base, count, str(raw.get("doc", "")), count_name, per, counts, enum)


def _parse_counts(where: str, name: str, ftype: str, raw: object) -> tuple[Count, ...]:
    if raw is None:
        return ()
    if ftype != "u8" or not isinstance(raw, list) or not raw:
        raise SchemaError(f"{where} ({name}): key 'counts' needs a u8 field and a non-empty list")
    out, lsb = [], 0
    for j, c in enumerate(raw):
        cname, bits, cmax = (c.get("name"), c.get("bits"), c.get("max")) if isinstance(c, dict) else (None,) * 3
        if not isinstance(cname, str) or not _IDENT.match(cname):
            raise SchemaError(f"{where} ({name}): counts[{j}]: key 'name' must be a lower-case identifier")
        if not isinstance(bits, int) or bits < 1 or lsb + bits > 8:
            raise SchemaError(f"{where} ({name}): counts[{j}] ({cname}): bits must fit the byte, got {bits!r}")
        if not isinstance(cmax, int) or not 0 <= cmax < 1 << bits:
            raise SchemaError(f"{where} ({name}): counts[{j}] ({cname}): max must be 0..{(1 << bits) - 1}, got {cmax!r}")
        out.append(Count(cname, lsb, bits, cmax, str(c.get("doc", ""))))
        lsb += bits
    return tuple(out)


def _parse_enum(path: Path, index: int, raw: object) -> Enum:
    where = f"{path}: enum[{index}]"
    if not isinstance(raw, dict) or not isinstance(raw.get("name"), str) or not re.match(r"^[A-Z][A-Za-z0-9]*$", raw["name"]):
        raise SchemaError(f"{where}: key 'name' must be a CamelCase identifier")
    name = raw["name"]
    if raw.get("kind") not in ("enum", "flags"):
        raise SchemaError(f"{where} ({name}): key 'kind' must be 'enum' or 'flags', got {raw.get('kind')!r}")
    values = []
    for j, v in enumerate(raw.get("values", [])):
        vname, value = (v.get("name"), v.get("value")) if isinstance(v, dict) else (None, None)
        if not isinstance(vname, str) or not _MSG_NAME.match(vname) or not isinstance(value, int) or value < 0:
            raise SchemaError(f"{where} ({name}): values[{j}] needs an UPPER_CASE name and a value >= 0")
        if vname in (x.name for x in values):
            raise SchemaError(f"{where} ({name}): value {vname} defined twice")
        values.append(EnumValue(vname, value, str(v.get("doc", ""))))
    if not values:
        raise SchemaError(f"{where} ({name}): no values")
    if raw["kind"] == "enum" and len({v.value for v in values}) != len(values):
        raise SchemaError(f"{where} ({name}): two values are equal")
    return Enum(name, raw["kind"], str(raw.get("doc", "")), tuple(values))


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
    enums = tuple(_parse_enum(path, i, e) for i, e in enumerate(data.get("enum", [])))
    if len({e.name for e in enums}) != len(enums):
        raise SchemaError(f"{path}: an [[enum]] name is defined twice")
    enum_names = {e.name for e in enums}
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
        known_counts: dict[str, Count] = {}
        field_list: list[Field] = []
        for j, f in enumerate(raw.get("fields", [])):
            parsed = _parse_field(path, name, j, f, enum_names, known_counts)
            if parsed.is_carrier and any(g.is_counted or g.is_bytes for g in field_list):
                raise SchemaError(f"{path}: message {name}: count field {parsed.name} must come before every variable-size field")
            for c in parsed.counts:
                if c.name in known_counts:
                    raise SchemaError(f"{path}: message {name}: count {c.name} declared twice")
                known_counts[c.name] = c
            field_list.append(parsed)
        fields = tuple(field_list)
        if any(f.is_counted for f in fields) and any(f.is_bytes for f in fields):
            raise SchemaError(f"{path}: message {name}: counted arrays and bytes<=N cannot share a message")
        names = [f.name for f in fields] + list(known_counts)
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
    return Schema(proto["major"], proto["minor"], proto["max_payload"], tuple(messages), enums)
