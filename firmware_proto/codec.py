"""Encoding and decoding of single frames, and the message <-> JSON-field mapping.

The classification order of a received frame (first failing check wins, one counter
per frame) is the same in the Python streaming and bulk decoders and in the C parser:
oversize, COBS, length (< header + CRC), CRC, incompatible flags, unknown id, payload
length.
"""

from __future__ import annotations

import math
from binascii import crc_hqx
from dataclasses import dataclass, fields
from typing import Any

from firmware_proto.crc import CRC_INIT, crc16
from firmware_proto.errors import ProtocolError
from firmware_proto.frame import Frame
from firmware_proto.framing import (
    FLAGS_INCOMPATIBLE,
    HEADER,
    MAX_ENCODED,
    MIN_RAW,
    CobsDecodeError,
    cobs_decode,
    cobs_encode,
)
from firmware_proto.messages import BY_ID, BY_NAME


@dataclass
class Counters:
    """Decoder counters. Every non-empty delimited frame on the wire increments exactly
    one of frames, oversize, cobs, length, crc, incompatible, unknown_id; a partial frame
    left when a capture ends counts as truncated. ``bytes`` counts every byte fed."""

    frames: int = 0
    crc: int = 0
    cobs: int = 0
    length: int = 0
    unknown_id: int = 0
    oversize: int = 0
    incompatible: int = 0
    truncated: int = 0
    bytes: int = 0

    ERROR_NAMES = ("crc", "cobs", "length", "unknown_id", "oversize", "incompatible", "truncated")

    @property
    def errors(self) -> int:
        return sum(getattr(self, n) for n in self.ERROR_NAMES)

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


# Result codes of classify(); the strings are Counters attribute names.
OK = "frames"


def encode_frame(msg, seq: int, flags: int = 0) -> bytes:
    """Wire bytes of one frame, delimiter included."""
    if not 0 <= seq <= 0xFFFF:
        raise ProtocolError(f"{msg.NAME}: seq {seq} out of range 0..65535")
    if not 0 <= flags <= 0xFF:
        raise ProtocolError(f"{msg.NAME}: flags {flags} out of range 0..255")
    raw = HEADER.pack(msg.MSG_ID, flags, seq) + msg.encode_payload()
    raw += crc_hqx(raw, CRC_INIT).to_bytes(2, "big")  # crc16 without its Python call (as stream.py)
    return cobs_encode(raw) + b"\x00"


def encode_raw(msg_id: int, flags: int, seq: int, payload: bytes) -> bytes:
    """Wire bytes of a frame with any id and payload (for tests and fault injection)."""
    raw = HEADER.pack(msg_id, flags, seq) + bytes(payload)
    raw += crc16(raw).to_bytes(2, "big")
    return cobs_encode(raw) + b"\x00"


def classify(segment: bytes) -> tuple[str, Frame | None]:
    """Decode one delimited frame (without its 0x00); returns (counter name, frame or None)."""
    if len(segment) > MAX_ENCODED:
        return "oversize", None
    try:
        raw = cobs_decode(segment)
    except CobsDecodeError:
        return "cobs", None
    if len(raw) < MIN_RAW:
        return "length", None
    if crc16(raw):
        return "crc", None
    msg_id, flags, seq = HEADER.unpack_from(raw)
    if flags & FLAGS_INCOMPATIBLE:
        return "incompatible", None
    cls = BY_ID.get(msg_id)
    if cls is None:
        return "unknown_id", None
    payload = raw[4:-2]
    if not cls.PAYLOAD_MIN <= len(payload) <= cls.PAYLOAD_MAX:
        return "length", None
    return OK, Frame(cls.decode_payload(payload), seq, flags)


def _json_value(value, ftype: str, bytes_as: str):
    if ftype.startswith("bytes"):
        if bytes_as == "hex":
            return bytes(value).hex()
        return bytes(value).decode("utf-8", errors="replace")
    if ftype.startswith("f32"):
        conv = lambda v: v if math.isfinite(v) else None  # noqa: E731  JSON has no NaN/inf
        return [conv(v) for v in value] if isinstance(value, tuple) else conv(value)
    return list(value) if isinstance(value, tuple) else value


def message_fields(msg, bytes_as: str = "hex") -> dict[str, Any]:
    """JSON-ready fields of a message: arrays as lists, bytes as hex (or UTF-8 text),
    non-finite floats as null."""
    return {name: _json_value(getattr(msg, name), ftype, bytes_as) for name, ftype, _ in msg.FIELDS}


def message_from_fields(name: str, values: dict[str, Any]):
    """Inverse of message_fields(bytes_as="hex"); null floats become NaN."""
    cls = BY_NAME.get(name)
    if cls is None:
        raise ProtocolError(f"unknown message name {name!r}")
    kwargs = {}
    for fname, ftype, _ in cls.FIELDS:
        if fname not in values:
            raise ProtocolError(f"{name}: field {fname!r} missing")
        v = values[fname]
        if ftype.startswith("bytes"):
            kwargs[fname] = bytes.fromhex(v)
            continue
        is_float = ftype.startswith("f32")
        convert = (lambda x: math.nan if x is None else float(x)) if is_float else (lambda x: x)  # noqa: E731
        kwargs[fname] = tuple(convert(x) for x in v) if "[" in ftype else convert(v)
    extra = set(values) - set(kwargs)
    if extra:
        raise ProtocolError(f"{name}: unknown fields {sorted(extra)}")
    return cls(**kwargs)
