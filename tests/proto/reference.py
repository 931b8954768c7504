"""An independent reference encoder for the tests: bit-by-bit CRC, textbook COBS, and
field packing read straight from messages.toml. It shares no code with the codec, so
agreement with it checks the codec rather than restating it."""

import functools
import math
import struct

from firmware_proto.schema import load_schema as _load_schema

load_schema = functools.cache(_load_schema)

_FORMAT = {"u8": "B", "i8": "b", "u16": "H", "i16": "h", "u32": "I", "i32": "i", "f32": "f"}


def crc16_ccitt_false(data: bytes) -> int:
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def cobs_encode(data: bytes) -> bytes:
    out = bytearray()
    block = bytearray()
    for byte in data:
        if byte == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(byte)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def pack_payload(message: str, fields: dict) -> bytes:
    schema = load_schema()
    msg = schema.by_name(message)
    # a count is the length of the first array it sizes, divided by its values per item
    lengths = {}
    for f in msg.fields:
        if f.is_counted and f.count_name not in lengths:
            assert len(fields[f.name]) % f.per == 0, f.name
            lengths[f.count_name] = len(fields[f.name]) // f.per
    out = b""
    for f in msg.fields:
        if f.is_carrier:
            byte = 0
            for c in f.counts:
                assert lengths[c.name] <= c.max, c.name
                byte |= lengths[c.name] << c.lsb
            out += bytes([byte])
            continue
        value = fields[f.name]
        if f.is_bytes:
            out += bytes.fromhex(value)
            continue
        values = value if isinstance(value, list) else [value]
        expected = f.per * lengths[f.count_name] if f.is_counted else f.count
        assert len(values) == expected, f.name
        for v in values:
            if f.base == "f32" and v is None:
                v = math.nan
            out += struct.pack("<" + _FORMAT[f.base], v)
    return out


def wire(message: str, seq: int, flags: int, fields: dict) -> bytes:
    msg_id = load_schema().by_name(message).id
    raw = bytes([msg_id, flags, seq & 0xFF, seq >> 8]) + pack_payload(message, fields)
    crc = crc16_ccitt_false(raw)
    return cobs_encode(raw + bytes([crc >> 8, crc & 0xFF])) + b"\x00"
