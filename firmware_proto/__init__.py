"""The bench's binary serial protocol: COBS framing, CRC-16/CCITT-FALSE, message codec.

See firmware_proto/PROTOCOL.md for the wire format; messages.toml is the one definition
of the message layouts, from which messages.py and c/proto_messages.h are generated.
"""

from firmware_proto.codec import Counters, Frame, encode_frame, encode_raw, message_fields, message_from_fields
from firmware_proto.errors import ProtocolError
from firmware_proto.framing import FLAG_ACK_REQUESTED, FLAGS_INCOMPATIBLE, MAX_PAYLOAD, MAX_WIRE
from firmware_proto.messages import BY_ID, BY_NAME, MESSAGES, PROTO_MAJOR, PROTO_MINOR, SCHEMA_HASH
from firmware_proto.messages import *  # noqa: F401,F403  the message classes
from firmware_proto.stream import StreamDecoder
from firmware_proto.bulk import decode_capture, decode_capture_arrays  # noqa: E402

__all__ = [
    "BY_ID",
    "BY_NAME",
    "Counters",
    "FLAG_ACK_REQUESTED",
    "FLAGS_INCOMPATIBLE",
    "Frame",
    "MAX_PAYLOAD",
    "MAX_WIRE",
    "MESSAGES",
    "PROTO_MAJOR",
    "PROTO_MINOR",
    "ProtocolError",
    "SCHEMA_HASH",
    "StreamDecoder",
    "decode_capture",
    "decode_capture_arrays",
    "encode_frame",
    "encode_raw",
    "message_fields",
    "message_from_fields",
] + [cls.__name__ for cls in MESSAGES]
