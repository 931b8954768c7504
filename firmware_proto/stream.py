"""Streaming decoder: byte chunks split anywhere in, accepted frames out.

Never raises on wire input. Memory is bounded: at most MAX_ENCODED bytes of an
unfinished frame are kept; a longer run without a delimiter is counted once as
oversize and discarded up to the next delimiter, which is where the decoder resyncs.
"""

from __future__ import annotations

import struct
from binascii import crc_hqx

from firmware_proto.codec import Counters, Frame
from firmware_proto.errors import ProtocolError
from firmware_proto.framing import FLAGS_INCOMPATIBLE, MAX_ENCODED, MIN_RAW, CobsDecodeError, cobs_decode
from firmware_proto.messages import BY_ID


class StreamDecoder:
    def __init__(self) -> None:
        self.counters = Counters()
        self._pending = b""
        self._discarding = False
        # msg_id -> the class's decode_frame, or None: one list index per frame
        self._decoders = [None] * 256
        for msg_id, cls in BY_ID.items():
            self._decoders[msg_id] = cls.decode_frame

    @property
    def pending_bytes(self) -> int:
        return len(self._pending)

    def feed(self, chunk: bytes) -> list[Frame]:
        c = self.counters
        c.bytes += len(chunk)
        data = self._pending + chunk if self._pending else bytes(chunk)
        parts = data.split(b"\x00")
        tail = parts.pop()
        if self._discarding:
            if parts:
                # the first part ends the oversize frame already counted
                parts[0] = b""
                self._discarding = False
            else:
                tail = b""
        if len(tail) > MAX_ENCODED:
            c.oversize += 1
            self._discarding = True
            tail = b""
        self._pending = tail
        if not parts:
            return []
        out: list[Frame] = []
        append = out.append
        decoders = self._decoders
        n_oversize = n_cobs = n_length = n_crc = n_incompat = n_unknown = 0
        for seg in parts:
            if not seg:
                continue
            if len(seg) > MAX_ENCODED:
                n_oversize += 1
                continue
            try:
                raw = cobs_decode(seg)
            except CobsDecodeError:
                n_cobs += 1
                continue
            n = len(raw)
            if n < MIN_RAW:
                n_length += 1
                continue
            if crc_hqx(raw, 0xFFFF):
                n_crc += 1
                continue
            flags = raw[1]
            if flags & FLAGS_INCOMPATIBLE:
                n_incompat += 1
                continue
            decode = decoders[raw[0]]
            if decode is None:
                n_unknown += 1
                continue
            try:
                # a wrong payload length fails the message's one struct unpack (or, for a
                # bytes<=N message, its explicit check): cheaper than checking every frame
                append(decode(raw))
            except (struct.error, ProtocolError):
                n_length += 1
        c.frames += len(out)
        c.oversize += n_oversize
        c.cobs += n_cobs
        c.length += n_length
        c.crc += n_crc
        c.incompatible += n_incompat
        c.unknown_id += n_unknown
        return out

    def flush(self) -> None:
        """End of input: an unfinished frame counts as truncated."""
        if self._pending:
            self.counters.truncated += 1
        self._pending = b""
        self._discarding = False
