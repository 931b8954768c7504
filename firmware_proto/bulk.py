"""Bulk decoder: a whole recorded capture at once, vectorised with numpy.

Gives exactly the frames and counters of StreamDecoder fed the same bytes and flushed
(tests/proto/test_bulk.py checks this on clean, corrupted and random captures).

Method: find every delimiter, group the frames by encoded length, and decode each group
column by column across all its frames: COBS is undone by following every frame's chain
of code bytes one column at a time, the CRC is computed two bytes per step through a
65536-entry table (for a 16-bit CRC, two bytes from state c give T16[c ^ word]), and the
fields are read by viewing the payload rows as a numpy structured array. That is about
100 numpy operations per group and chunk instead of a Python loop per frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from firmware_proto.codec import Counters, Frame
from firmware_proto.framing import FLAGS_INCOMPATIBLE, MAX_ENCODED, MIN_RAW
from firmware_proto.messages import BY_ID, MESSAGES
from firmware_proto.schema import SCALAR_TYPES

CHUNK_FRAMES = 32768  # frames per vectorised step: columns stay in cache


def _crc_tables() -> tuple[np.ndarray, np.ndarray]:
    t8 = np.zeros(256, dtype=np.uint16)
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) if c & 0x8000 else (c << 1)
        t8[i] = c & 0xFFFF
    x = np.arange(65536, dtype=np.uint32)
    c1 = t8[x >> 8].astype(np.uint32)
    t16 = (((c1 << 8) & 0xFFFF) ^ t8[(c1 >> 8) ^ (x & 0xFF)]).astype(np.uint16)
    return t8, t16


_T8, _T16 = _crc_tables()

# payload_ok[id, payload_len]; known[id]
_KNOWN = np.zeros(256, dtype=bool)
_PAYLOAD_OK = np.zeros((256, MAX_ENCODED + 1), dtype=bool)
for _cls in MESSAGES:
    _KNOWN[_cls.MSG_ID] = True
    _PAYLOAD_OK[_cls.MSG_ID, _cls.PAYLOAD_MIN : _cls.PAYLOAD_MAX + 1] = True


def _dtype(cls, payload_len: int) -> np.dtype:
    """Structured dtype of one payload of the given length."""
    spec = []
    used = 0
    for name, ftype, count in cls.FIELDS:
        if ftype.startswith("bytes"):
            spec.append((name, "u1", (payload_len - used,)))
            continue
        base = ftype.split("[")[0]
        dt = SCALAR_TYPES[base][3]
        spec.append((name, dt, (count,)) if "[" in ftype else (name, dt))
        used += SCALAR_TYPES[base][1] * count
    return np.dtype(spec)


def _variable_field(cls):
    name, ftype, count = cls.FIELDS[-1] if cls.FIELDS else ("", "", 0)
    return (name, count) if ftype.startswith("bytes") else None


@dataclass
class CaptureArrays:
    """Accepted frames as columns, one table per message name.

    Each table has ``index`` (the frame's position among all delimited frames of the
    capture, for wire order), ``seq``, ``flags`` and one array per field (arrays of N
    values are (n, N) columns). A ``bytes<=N`` field is an (n, N) zero-padded uint8
    column plus ``<name>_len``. Keys starting with ``_`` hold the raw payload rows.
    """

    counters: Counters
    tables: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)

    def frames(self) -> list[Frame]:
        """The accepted frames as message objects, in wire order."""
        total = sum(len(t["index"]) for t in self.tables.values())
        if not total:
            return []
        slots: list = [None] * (1 + max(int(t["index"][-1]) for t in self.tables.values()))
        new_frame = tuple.__new__  # Frame is a NamedTuple; this skips its Python-level __new__
        for name, table in self.tables.items():
            cls = next(c for c in MESSAGES if c.NAME == name)
            if "_payload" in table:
                # struct.iter_unpack over the rows is C speed; numpy .tolist() per field is not
                block = table["_payload"].tobytes()
                from_flat = cls.from_flat
                msgs = [from_flat(v) for v in cls.PAYLOAD_STRUCT.iter_unpack(block)]
            elif cls.FIELDS:
                msgs = [cls.decode_payload(bytes(row[: int(n)])) for row, n in zip(table["_payload_var"], table["_len"])]
            else:
                msgs = [cls() for _ in range(len(table["index"]))]
            for i, m, s, f in zip(table["index"].tolist(), msgs, table["seq"].tolist(), table["flags"].tolist()):
                slots[i] = new_frame(Frame, (m, s, f))
        return [f for f in slots if f is not None]


def _decode_group(block: np.ndarray, seg_index: np.ndarray, counters: Counters, parts: dict[str, list]) -> None:
    """Decode n frames that all have encoded length L: block is (n, L) uint8."""
    n, length = block.shape
    cols = np.ascontiguousarray(block.T)  # (L, n): each column contiguous
    raw_len = length - 1
    nxt = cols[0].astype(np.int16)
    dec = np.empty((raw_len, n), dtype=np.uint8)
    is_code = np.empty(n, dtype=bool)
    for j in range(1, length):
        col = cols[j]
        np.equal(nxt, j, out=is_code)
        np.copyto(dec[j - 1], col)
        dec[j - 1][is_code] = 0
        np.copyto(nxt, col.astype(np.int16) + j, where=is_code)
    cobs_ok = nxt == length
    n_cobs_bad = n - int(np.count_nonzero(cobs_ok))
    counters.cobs += n_cobs_bad
    if raw_len < MIN_RAW:
        counters.length += n - n_cobs_bad
        return
    crc = np.full(n, 0xFFFF, dtype=np.uint16)
    k = 0
    while k + 1 < raw_len:
        word = (dec[k].astype(np.uint16) << 8) | dec[k + 1]
        crc = _T16[crc ^ word]
        k += 2
    if k < raw_len:
        crc = (crc << 8) ^ _T8[(crc >> 8) ^ dec[k]]
    crc_ok = cobs_ok & (crc == 0)
    counters.crc += int(np.count_nonzero(cobs_ok)) - int(np.count_nonzero(crc_ok))
    msg_id = dec[0]
    flags = dec[1]
    compat = crc_ok & ((flags & FLAGS_INCOMPATIBLE) == 0)
    counters.incompatible += int(np.count_nonzero(crc_ok)) - int(np.count_nonzero(compat))
    known = compat & _KNOWN[msg_id]
    counters.unknown_id += int(np.count_nonzero(compat)) - int(np.count_nonzero(known))
    payload_len = raw_len - MIN_RAW
    good = known & _PAYLOAD_OK[msg_id, payload_len]
    counters.length += int(np.count_nonzero(known)) - int(np.count_nonzero(good))
    counters.frames += int(np.count_nonzero(good))
    if not good.any():
        return
    seq = dec[2].astype(np.uint16) | (dec[3].astype(np.uint16) << 8)
    for mid in np.unique(msg_id[good]).tolist():
        rows = np.flatnonzero(good & (msg_id == mid))
        cls = BY_ID[mid]
        payload = np.ascontiguousarray(dec[4 : 4 + payload_len, rows].T)
        values = payload.view(_dtype(cls, payload_len)).reshape(len(rows)) if payload_len else None
        table = {"index": seg_index[rows], "seq": seq[rows], "flags": flags[rows]}
        if cls.FIELDS and cls.PAYLOAD_MIN == cls.PAYLOAD_MAX:
            table["_payload"] = payload
        elif cls.FIELDS:
            padded = np.zeros((len(rows), cls.PAYLOAD_MAX), dtype=np.uint8)
            padded[:, :payload_len] = payload
            table["_payload_var"] = padded
            table["_len"] = np.full(len(rows), payload_len, dtype=np.uint8)
        var = _variable_field(cls)
        for fname, _, _ in cls.FIELDS:
            if var and fname == var[0]:
                padded = np.zeros((len(rows), var[1]), dtype=np.uint8)
                got = values[fname]
                padded[:, : got.shape[1]] = got
                table[fname] = padded
                table[fname + "_len"] = np.full(len(rows), got.shape[1], dtype=np.uint8)
            else:
                table[fname] = np.array(values[fname])
        parts.setdefault(cls.NAME, []).append(table)


def decode_capture_arrays(data: bytes) -> CaptureArrays:
    """Decode a whole capture into column tables (see CaptureArrays)."""
    buf = np.frombuffer(data, dtype=np.uint8)
    counters = Counters(bytes=len(buf))
    delims = np.flatnonzero(buf == 0)
    starts = np.empty(len(delims), dtype=np.int64)
    if len(delims):
        starts[0] = 0
        starts[1:] = delims[:-1] + 1
    lengths = delims - starts
    tail_start = int(delims[-1]) + 1 if len(delims) else 0
    tail_len = len(buf) - tail_start
    if tail_len > MAX_ENCODED:
        counters.oversize += 1
    elif tail_len:
        counters.truncated += 1
    counters.oversize += int(np.count_nonzero(lengths > MAX_ENCODED))
    in_range = np.flatnonzero((lengths > 0) & (lengths <= MAX_ENCODED))
    parts: dict[str, list] = {}
    if len(in_range):
        by_length = np.argsort(lengths[in_range], kind="stable")
        ordered = in_range[by_length]
        ordered_len = lengths[ordered]
        bounds = np.flatnonzero(np.diff(ordered_len)) + 1
        for group in np.split(ordered, bounds):
            length = int(lengths[group[0]])
            windows = np.lib.stride_tricks.sliding_window_view(buf, length)
            for c0 in range(0, len(group), CHUNK_FRAMES):
                sel = group[c0 : c0 + CHUNK_FRAMES]
                _decode_group(windows[starts[sel]], sel, counters, parts)
    tables = {}
    for name, chunks in parts.items():
        merged = {key: np.concatenate([c[key] for c in chunks]) for key in chunks[0]}
        order = np.argsort(merged["index"], kind="stable")
        tables[name] = {key: col[order] for key, col in merged.items()}
    return CaptureArrays(counters, tables)


def decode_capture(data: bytes) -> tuple[list[Frame], Counters]:
    """All accepted frames of a capture, in wire order, and the decoder counters."""
    arrays = decode_capture_arrays(data)
    return arrays.frames(), arrays.counters
