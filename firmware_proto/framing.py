"""Frame layout and COBS byte stuffing.

A frame on the wire is ``COBS(header + payload + crc16_be) + b"\\x00"``; see PROTOCOL.md.
COBS comes from the ``cobs`` package (a C extension), so stuffing is not a Python loop.
"""

from __future__ import annotations

import struct

from cobs.cobs import DecodeError as CobsDecodeError
from cobs.cobs import decode as cobs_decode
from cobs.cobs import encode as cobs_encode

from firmware_proto.messages import MAX_PAYLOAD, FrameFlags

__all__ = [
    "HEADER",
    "HEADER_SIZE",
    "CRC_SIZE",
    "MIN_RAW",
    "MAX_RAW",
    "MAX_ENCODED",
    "MAX_WIRE",
    "DELIMITER",
    "FLAG_ACK_REQUESTED",
    "FLAGS_INCOMPATIBLE",
    "FLAGS_KNOWN",
    "cobs_encode",
    "cobs_decode",
    "CobsDecodeError",
]

HEADER = struct.Struct("<BBH")  # msg_id, flags, seq
HEADER_SIZE = HEADER.size
CRC_SIZE = 2
MIN_RAW = HEADER_SIZE + CRC_SIZE
MAX_RAW = HEADER_SIZE + MAX_PAYLOAD + CRC_SIZE
# COBS adds one code byte per started 254-byte block; MAX_RAW < 254, so exactly one.
MAX_ENCODED = MAX_RAW + 1
MAX_WIRE = MAX_ENCODED + 1  # with the delimiter
DELIMITER = b"\x00"

# Flag bits (messages.toml, FrameFlags). Bits 0-3 are compatible: a receiver that does
# not know one ignores it. Bits 4-7 are incompatible: a receiver that does not know one
# must drop the frame, because it changes how the frame is to be read. Plain ints: the
# decoders test them on every frame.
FLAG_ACK_REQUESTED = int(FrameFlags.ACK_REQUESTED)
FLAGS_INCOMPATIBLE = int(FrameFlags.INCOMPATIBLE)
FLAGS_KNOWN = FLAG_ACK_REQUESTED
