"""Layouts of the messages whose arrays are sized by count fields (SAMPLE, SET_TARGETS, ...).

Such a message has one fixed layout per value of its count bytes (its *key*): the
generated class (messages.py) hands its field list to a `CountedLayout`, which builds
the struct of each key the first time it is met and keeps it, so a stream of same-shape
samples costs one dict look-up and one unpack per frame, as a fixed-size message does.
The count fields are not attributes of the message: they follow from the lengths of the
arrays when encoding, and they shape the arrays when decoding.
"""

from __future__ import annotations

import operator
import struct
from dataclasses import dataclass

from firmware_proto.errors import ProtocolError, encode_error

# field spec kinds, as the generator writes them
SCALAR, FIXED, COUNTED, CARRIER = "scalar", "fixed", "counted", "carrier"


@dataclass(frozen=True)
class Shape:
    """One key's layout: the payload struct, the whole-frame struct (header, payload,
    CRC) and getters that turn either's flat tuple into the message's constructor
    arguments."""

    counts: dict
    payload: struct.Struct
    frame: struct.Struct
    args: operator.itemgetter
    frame_args: operator.itemgetter
    n_args: int


class CountedLayout:
    """fields: one (name, kind, struct char, arg) per wire field in order, where arg is
    the array length (FIXED), (values per item, count name) (COUNTED), or
    ((count name, lsb, bits, max), ...) (CARRIER). counts: {count name: max}."""

    def __init__(self, msg_name: str, fields: tuple, count_offset: int):
        self.name = msg_name
        self.fields = fields
        self.count_offset = count_offset
        self.count_bytes = sum(1 for f in fields if f[1] == CARRIER)
        self.counts = {c[0]: c[3] for f in fields if f[1] == CARRIER for c in f[3]}
        self.attrs = tuple(f[0] for f in fields if f[1] != CARRIER)
        # which attribute arrays give each count, and how many values per item
        self.sized_by: dict[str, list[tuple[str, int]]] = {c: [] for c in self.counts}
        for name, kind, _, arg in fields:
            if kind == COUNTED:
                self.sized_by[arg[1]].append((name, arg[0]))
        self._shapes: dict[int, Shape | None] = {}
        # the counted arrays in wire order: their lengths are the key of `packers`
        self.counted_attrs = tuple(f[0] for f in fields if f[1] == COUNTED)
        # (length of each counted array) -> (the payload struct's pack, carrier byte, ...): filled
        # by `packer` once per valid combination of lengths, read by the generated encode_payload
        self.packers: dict[tuple, tuple] = {}
        # count byte -> (the frame struct's unpack, frame_args) of a valid shape: filled by
        # `frame_reader`, read by the generated decode_frame (one count byte only)
        self.frame_readers: dict[int, tuple] = {}

    def counts_of_key(self, key: int) -> dict[str, int] | None:
        counts, byte_index = {}, 0
        for _, kind, _, arg in self.fields:
            if kind != CARRIER:
                continue
            byte = key >> (8 * byte_index) & 0xFF
            byte_index += 1
            for cname, lsb, bits, cmax in arg:
                n = byte >> lsb & ((1 << bits) - 1)
                if n > cmax:
                    return None
                counts[cname] = n
        return counts

    def shape(self, key: int) -> Shape | None:
        """The layout of a key, or None if a count exceeds its maximum (or unused bits are set)."""
        try:
            return self._shapes[key]
        except KeyError:
            pass
        counts = self.counts_of_key(key)
        shape = None
        if counts is not None and self.key_of_counts(counts) == key:
            fmt, items, i = "", [], 0
            for name, kind, char, arg in self.fields:
                if kind == SCALAR:
                    fmt += char
                    items.append(i)
                    i += 1
                elif kind == CARRIER:
                    fmt += char
                    i += 1
                else:
                    n = arg if kind == FIXED else arg[0] * counts[arg[1]]
                    fmt += f"{n}{char}"
                    items.append(slice(i, i + n))
                    i += n
            payload = struct.Struct("<" + fmt)
            frame = struct.Struct("<BBH" + fmt + "H")
            shifted = [s + 3 if isinstance(s, int) else slice(s.start + 3, s.stop + 3) for s in items]
            shape = Shape(counts, payload, frame, _getter(items), _getter(shifted), len(items))
        self._shapes[key] = shape
        return shape

    def key_of_counts(self, counts: dict[str, int]) -> int:
        key, byte_index = 0, 0
        for _, kind, _, arg in self.fields:
            if kind != CARRIER:
                continue
            byte = 0
            for cname, lsb, _, _ in arg:
                byte |= counts[cname] << lsb
            key |= (byte & 0xFF) << (8 * byte_index)
            byte_index += 1
        return key

    def key_of_payload(self, data) -> int:
        o = self.count_offset
        return int.from_bytes(data[o : o + self.count_bytes], "little")

    def counts_of(self, msg) -> dict[str, int]:
        """The counts that the message's array lengths give; ProtocolError naming the
        field when they disagree or exceed the declared maximum."""
        counts = {}
        for cname, arrays in self.sized_by.items():
            n = None
            for attr, per in arrays:
                try:
                    length = len(getattr(msg, attr))
                except TypeError:
                    raise ProtocolError(f"{self.name}.{attr}: expected a sequence, got {getattr(msg, attr)!r}") from None
                if length % per:
                    raise ProtocolError(f"{self.name}.{attr}: {length} values is not a multiple of {per} (one {cname} item each)")
                if n is None:
                    n, first = length // per, attr
                elif length // per != n:
                    raise ProtocolError(f"{self.name}.{attr}: {length // per} items but {first} has {n} (both sized by {cname})")
            if n > self.counts[cname]:
                raise ProtocolError(f"{self.name}.{arrays[0][0]}: {n} items, at most {self.counts[cname]} ({cname})")
            counts[cname] = n
        return counts

    def packer(self, msg) -> tuple:
        """(payload struct's pack, carrier byte, ...) for the array lengths of ``msg``, checked by
        `counts_of` (ProtocolError naming the field) and kept for the next message with the
        same lengths: the checks depend on the lengths only, so a message whose lengths are a
        key of `packers` passed them. The generated ``encode_payload`` packs with it; `encode`
        is the readable form, tested equal."""
        key = self.key_of_counts(self.counts_of(msg))
        carriers = tuple(key >> (8 * b) & 0xFF for b in range(self.count_bytes))
        entry = (self.shape(key).payload.pack, *carriers)
        self.packers[tuple(len(getattr(msg, a)) for a in self.counted_attrs)] = entry
        return entry

    def encode(self, msg) -> bytes:
        key = self.key_of_counts(self.counts_of(msg))
        shape = self.shape(key)
        values: list = []
        byte_index = 0
        for name, kind, _, _ in self.fields:
            if kind == CARRIER:
                values.append(key >> (8 * byte_index) & 0xFF)
                byte_index += 1
            elif kind == SCALAR:
                values.append(getattr(msg, name))
            else:
                values.extend(getattr(msg, name))
        try:
            return shape.payload.pack(*values)
        except (struct.error, TypeError, ValueError) as exc:
            raise encode_error(msg, exc) from None

    def shape_of_payload(self, data) -> Shape:
        if len(data) < self.count_offset + self.count_bytes:
            raise ProtocolError(f"{self.name} payload is {len(data)} bytes, too short for its counts")
        shape = self.shape(self.key_of_payload(data))
        if shape is None:
            raise ProtocolError(f"{self.name}: a count exceeds its maximum ({self.counts})")
        if shape.payload.size != len(data):
            raise ProtocolError(f"{self.name} payload is {len(data)} bytes, expected {shape.payload.size} for {shape.counts}")
        return shape

    def shape_of_frame(self, raw) -> Shape:
        """The shape of a whole unstuffed frame; ProtocolError if the counts are invalid
        (a wrong total length then fails the frame struct's unpack)."""
        o = 4 + self.count_offset
        shape = self.shape(int.from_bytes(raw[o : o + self.count_bytes], "little"))
        if shape is None:
            raise ProtocolError(f"{self.name}: a count exceeds its maximum")
        return shape

    def frame_reader(self, raw) -> tuple:
        """(frame struct's unpack, frame_args) of a whole unstuffed frame's shape, via
        `shape_of_frame` (ProtocolError for invalid counts); kept by its count byte when the
        layout has one, for the generated decode_frame."""
        shape = self.shape_of_frame(raw)
        entry = (shape.frame.unpack, shape.frame_args)
        if self.count_bytes == 1 and len(raw) > 4 + self.count_offset:
            self.frame_readers[raw[4 + self.count_offset]] = entry
        return entry


def _getter(items: list):
    if len(items) == 1:
        item = items[0]
        return lambda v: (v[item],)
    return operator.itemgetter(*items)
