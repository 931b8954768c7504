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

import struct
from dataclasses import dataclass, field

import numpy as np

from firmware_proto.codec import Counters, Frame
from firmware_proto.framing import FLAGS_INCOMPATIBLE, MAX_ENCODED, MIN_RAW
from firmware_proto.messages import BY_ID, BY_NAME, MESSAGES
from firmware_proto.schema import SCALAR_TYPES
from firmware_proto.stream import StreamDecoder

CHUNK_FRAMES = 8192  # frames per vectorised step: a chunk's columns stay in cache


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


def _expected_lengths(layout) -> np.ndarray:
    """Payload length per value of a counted message's count bytes (its key); -1 where a
    count is over its maximum."""
    out = np.full(256 ** layout.count_bytes, -1, dtype=np.int16)
    for key in range(len(out)):
        shape = layout.shape(key)
        if shape is not None:
            out[key] = shape.payload.size
    return out


# msg_id -> (layout, expected payload length by key) for messages sized by counts
_COUNTED = {cls.MSG_ID: (cls.LAYOUT, _expected_lengths(cls.LAYOUT)) for cls in MESSAGES if hasattr(cls, "LAYOUT")}


def _keys(rows: np.ndarray, layout) -> np.ndarray:
    o = 4 + layout.count_offset
    key = rows[:, o].astype(np.int64)
    for b in range(1, layout.count_bytes):
        key |= rows[:, o + b].astype(np.int64) << (8 * b)
    return key


def _row_dtype(cls, width: int) -> np.dtype:
    """Structured dtype over one unstuffed frame row (header, payload, CRC, padding to
    ``width`` bytes): flags, seq and every field, at their offsets, so the columns are
    views into the rows rather than copies."""
    names, formats, offsets = ["flags", "seq"], ["u1", "<u2"], [1, 2]
    offset = 4
    for name, ftype, count in cls.FIELDS:
        names.append(name)
        offsets.append(offset)
        if ftype.startswith("bytes"):
            formats.append(("u1", (count,)))
            offset += count
            continue
        base = ftype.split("[")[0]
        formats.append((SCALAR_TYPES[base][3], (count,)) if "[" in ftype else SCALAR_TYPES[base][3])
        offset += SCALAR_TYPES[base][1] * count
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": width})


def _variable_field(cls):
    name, ftype, count = cls.FIELDS[-1] if cls.FIELDS else ("", "", 0)
    return (name, count) if ftype.startswith("bytes") else None


@dataclass
class CaptureArrays:
    """Accepted frames as columns, one table per message name.

    Each table has ``index`` (the frame's position among all delimited frames of the
    capture, for wire order), ``seq``, ``flags`` and one array per field (arrays of N
    values are (n, N) columns). A message sized by counts has one column per count
    (``n_imu``, ``n_act``...) and each counted array is (n, K·largest count in the
    capture), zero past a row's own count. A ``bytes<=N`` field is an (n, N) zero-padded uint8
    column plus ``<name>_len``. The columns are views into ``_rows``, the unstuffed
    frames (header, payload, CRC, zero padding), whose payload lengths are ``_len``.
    """

    counters: Counters
    tables: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)

    def frames(self) -> list[Frame]:
        """The accepted frames as message objects, in wire order."""
        if not any(len(t["index"]) for t in self.tables.values()):
            return []
        slots: list = [None] * (1 + max(int(t["index"][-1]) for t in self.tables.values() if len(t["index"])))
        new_frame = tuple.__new__  # Frame is a NamedTuple; this skips its Python-level __new__
        for name, table in self.tables.items():
            cls = BY_NAME[name]
            rows = table["_rows"]
            if hasattr(cls, "LAYOUT"):
                msgs = [None] * len(table["index"])
                keys = table["_key"]
                for key in np.unique(keys).tolist():
                    sel = np.flatnonzero(keys == key)
                    shape = cls.LAYOUT.shape(key)
                    block = np.ascontiguousarray(rows[sel, 4 : 4 + shape.payload.size]).tobytes()
                    args = shape.args
                    for i, v in zip(sel.tolist(), shape.payload.iter_unpack(block)):
                        msgs[i] = cls(*args(v))
            elif cls.PAYLOAD_MIN == cls.PAYLOAD_MAX and cls.FIELDS:
                # struct.iter_unpack over the rows is C speed; numpy .tolist() per field is not
                block = np.ascontiguousarray(rows[:, 4 : 4 + cls.PAYLOAD_MIN]).tobytes()
                from_flat = cls.from_flat
                msgs = [from_flat(v) for v in cls.PAYLOAD_STRUCT.iter_unpack(block)]
            elif cls.FIELDS:
                decode = cls.decode_payload
                msgs = [decode(bytes(row[4 : 4 + n])) for row, n in zip(rows, table["_len"].tolist())]
            else:
                msgs = [cls() for _ in range(len(table["index"]))]
            for i, m, s, f in zip(table["index"].tolist(), msgs, table["seq"].tolist(), table["flags"].tolist()):
                slots[i] = new_frame(Frame, (m, s, f))
        return [f for f in slots if f is not None]


def _decode_group(block: np.ndarray, seg_index: np.ndarray, counters: Counters, parts: dict[int, list]) -> None:
    """Decode n frames that all have encoded length L: block is (n, L) uint8."""
    n, length = block.shape
    raw_len = length - 1
    # Follow every frame's chain of COBS code bytes one column at a time: column j is a
    # code byte where the chain arrives (nxt == j), and the chain then jumps by its value.
    # A code byte stands for a 0x00 of the data (the block is < 254 bytes, so no 0xFF
    # code can be valid: it would reach past the end and fail the final check).
    # Column-major copies: each step reads and writes one contiguous column.
    jump = block.T.astype(np.int16, order="C")
    jump += np.arange(length, dtype=np.int16)[:, None]
    is_code = np.zeros((length, n), dtype=bool)
    nxt = jump[0].copy()
    for j in range(1, length):
        column = is_code[j]
        np.equal(nxt, j, out=column)
        np.copyto(nxt, jump[j], where=column)
    cobs_ok = nxt == length
    n_cobs_ok = int(np.count_nonzero(cobs_ok))
    counters.cobs += n - n_cobs_ok
    if raw_len < MIN_RAW:
        counters.length += n_cobs_ok
        return
    width = raw_len + (raw_len & 1)  # whole 16-bit CRC words
    dec = np.zeros((n, width), dtype=np.uint8)
    keep = is_code[1:].T.view(np.uint8) - np.uint8(1)  # 0xFF for data bytes, 0 for code bytes
    np.bitwise_and(block[:, 1:], keep, out=dec[:, :raw_len])
    crc = np.full(n, 0xFFFF, dtype=np.uint16)
    words = dec[:, : 2 * (raw_len // 2)].view(">u2")
    for k in range(words.shape[1]):
        np.bitwise_xor(crc, words[:, k], out=crc)
        np.take(_T16, crc, out=crc)
    if raw_len & 1:
        crc = (crc << 8) ^ _T8[(crc >> 8) ^ dec[:, raw_len - 1]]
    crc_ok = cobs_ok & (crc == 0)
    n_crc_ok = int(np.count_nonzero(crc_ok))
    counters.crc += n_cobs_ok - n_crc_ok
    msg_id = dec[:, 0]
    compat = crc_ok & ((dec[:, 1] & FLAGS_INCOMPATIBLE) == 0)
    n_compat = int(np.count_nonzero(compat))
    counters.incompatible += n_crc_ok - n_compat
    known = compat & _KNOWN[msg_id]
    n_known = int(np.count_nonzero(known))
    counters.unknown_id += n_compat - n_known
    payload_len = raw_len - MIN_RAW
    good = known & _PAYLOAD_OK[msg_id, payload_len]
    for mid, (layout, expected) in _COUNTED.items():
        if payload_len >= layout.count_offset + layout.count_bytes:
            # the count bytes of every row, read as columns (no copy of the selected rows)
            good &= (msg_id != mid) | (expected[_keys(dec, layout)] == payload_len)
    n_good = int(np.count_nonzero(good))
    counters.length += n_known - n_good
    counters.frames += n_good
    if not n_good:
        return
    ids = np.unique(msg_id[good]).tolist()
    for mid in ids:
        if n_good == n and len(ids) == 1:
            rows, index = dec, seg_index
        else:
            sel = good if len(ids) == 1 else good & (msg_id == mid)
            rows, index = dec[sel], seg_index[sel]
        parts.setdefault(mid, []).append((index, rows, payload_len))


_KEY_DTYPES: dict = {}  # (message id, key, row width) -> the structured dtype of one shape's rows


def _key_dtype(cls, key: int, width: int) -> np.dtype:
    """Structured dtype over the unstuffed rows of one key (one shape): flags, seq and every
    field but the count bytes, at their offsets; built once per shape and row width."""
    try:
        return _KEY_DTYPES[cls.MSG_ID, key, width]
    except KeyError:
        pass
    shape = cls.LAYOUT.shape(key)
    names, formats, offsets, offset = ["flags", "seq"], ["u1", "<u2"], [1, 2], 4
    for fname, kind, char, arg in cls.LAYOUT.fields:
        size = struct.calcsize("<" + char)
        if kind == "carrier":
            offset += 1
            continue
        base = next(ft for nm, ft, _ in cls.FIELDS if nm == fname).split("[")[0]
        items = 1 if kind == "scalar" else arg if kind == "fixed" else arg[0] * shape.counts[arg[1]]
        names.append(fname)
        offsets.append(offset)
        formats.append(SCALAR_TYPES[base][3] if kind == "scalar" else (SCALAR_TYPES[base][3], (items,)))
        offset += size * items
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": width})
    _KEY_DTYPES[cls.MSG_ID, key, width] = dtype
    return dtype


def _counted_table(cls, chunks: list) -> dict[str, np.ndarray]:
    """Columns of a message sized by counts: each array is (n, maximum) zero-padded, and
    each count is a column of its own (``n_imu``, ``n_act``...). Rows of one key share a
    layout and are read through a structured view, as the fixed-size messages are."""
    if len({c[2] for c in chunks}) == 1:
        first = chunks[0][1]
        key = int(_keys(first[:1], cls.LAYOUT)[0])
        if all(np.all(_keys(r, cls.LAYOUT) == key) for _, r, _ in chunks):
            return _one_shape_table(cls, chunks, key)
    return _mixed_shape_table(cls, chunks)


def _one_shape_table(cls, chunks: list, key: int) -> dict[str, np.ndarray]:
    """`_mixed_shape_table` for a capture whose frames all have one shape (a rig's recording):
    the columns are views into the rows through one structured dtype, as for a fixed-size
    message, with nothing to pad or copy; tested equal to the mixed form."""
    index = np.concatenate([c[0] for c in chunks]) if len(chunks) > 1 else chunks[0][0]
    rows = np.concatenate([c[1] for c in chunks]) if len(chunks) > 1 else chunks[0][1]
    if len(chunks) > 1 and np.any(np.diff(index) < 0):
        order = np.argsort(index, kind="stable")
        index, rows = index[order], rows[order]
    rows = np.ascontiguousarray(rows)
    n, plen = len(index), chunks[0][2]
    values = rows.view(_key_dtype(cls, key, rows.shape[1])).reshape(n)
    table = {"index": index, "seq": values["seq"], "flags": values["flags"], "_rows": rows,
             "_len": np.full(n, plen, dtype=np.uint8), "_key": np.full(n, key, dtype=np.int64)}
    for cname, value in cls.LAYOUT.shape(key).counts.items():
        table[cname] = np.full(n, value, dtype=np.uint8)
    for fname, kind, _, _ in cls.LAYOUT.fields:
        if kind != "carrier":
            table[fname] = values[fname]
    return table


def _mixed_shape_table(cls, chunks: list) -> dict[str, np.ndarray]:
    """The general form of `_counted_table`: frames of several shapes, each array padded
    with zeros to the widest of the capture."""
    layout = cls.LAYOUT
    index = np.concatenate([c[0] for c in chunks])
    width = MIN_RAW + cls.PAYLOAD_MAX + 1
    rows = np.concatenate([np.pad(r, ((0, 0), (0, width - r.shape[1]))) for _, r, _ in chunks])
    plen = np.concatenate([np.full(len(c[0]), c[2], dtype=np.uint8) for c in chunks])
    order = np.argsort(index, kind="stable")
    index, rows, plen = index[order], np.ascontiguousarray(rows[order]), plen[order]
    n = len(index)
    keys = _keys(rows, layout)
    table = {"index": index, "seq": rows[:, 2].astype(np.uint16) | rows[:, 3].astype(np.uint16) << 8,
             "flags": rows[:, 1].copy(), "_rows": rows, "_len": plen, "_key": keys}
    for cname in layout.counts:
        table[cname] = np.zeros(n, dtype=np.uint8)
    for fname, ftype, count in cls.FIELDS:
        base = ftype.split("[")[0]
        dtype = SCALAR_TYPES[base][3]
        table[fname] = np.zeros((n, count) if "[" in ftype else n, dtype=dtype)
    for key in np.unique(keys).tolist():
        sel = np.flatnonzero(keys == key)
        shape = layout.shape(key)
        view = rows[sel].view(_key_dtype(cls, key, width)).reshape(len(sel))
        for fname, kind, _, arg in layout.fields:
            if kind == "carrier":
                continue
            col = view[fname]
            if col.ndim == 2:
                table[fname][sel, : col.shape[1]] = col
            else:
                table[fname][sel] = col
        for cname, value in shape.counts.items():
            table[cname][sel] = value
    # arrays as wide as the capture's largest count, not the declared maximum: a capture
    # from one rig gets (n, 6 * n_imu) registers, as its samples hold
    for fname, kind, _, arg in layout.fields:
        if kind == "counted":
            table[fname] = table[fname][:, : arg[0] * int(table[arg[1]].max(initial=0))]
    return table


def _table(cls, chunks: list) -> dict[str, np.ndarray]:
    if hasattr(cls, "LAYOUT"):
        return _counted_table(cls, chunks)
    width = max(c[1].shape[1] for c in chunks)
    if cls.PAYLOAD_MIN != cls.PAYLOAD_MAX:
        width = MIN_RAW + cls.PAYLOAD_MAX + 1  # room for the longest, zero-padded
        chunks = [(i, np.pad(r, ((0, 0), (0, width - r.shape[1]))), n) for i, r, n in chunks]
    index = np.concatenate([c[0] for c in chunks]) if len(chunks) > 1 else chunks[0][0]
    rows = np.concatenate([c[1] for c in chunks]) if len(chunks) > 1 else chunks[0][1]
    plen = np.concatenate([np.full(len(c[0]), c[2], dtype=np.uint8) for c in chunks])
    if len(chunks) > 1 and np.any(np.diff(index) < 0):
        order = np.argsort(index, kind="stable")
        index, rows, plen = index[order], rows[order], plen[order]
    if cls.PAYLOAD_MIN != cls.PAYLOAD_MAX:
        # the CRC of a shorter frame sits where the variable field continues: clear it
        cols = np.arange(width)
        rows = np.where(cols[None, :] < (4 + plen.astype(np.int64))[:, None], rows, 0).astype(np.uint8)
    rows = np.ascontiguousarray(rows)
    values = rows.view(_row_dtype(cls, width)).reshape(len(index))
    table = {"index": index, "seq": values["seq"], "flags": values["flags"], "_rows": rows, "_len": plen}
    for fname, _, _ in cls.FIELDS:
        table[fname] = values[fname]
    var = _variable_field(cls)
    if var:
        table[var[0] + "_len"] = plen - np.uint8(cls.PAYLOAD_MIN)
    return table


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
    parts: dict[int, list] = {}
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
    tables = {BY_ID[mid].NAME: _table(BY_ID[mid], chunks) for mid, chunks in sorted(parts.items())}
    return CaptureArrays(counters, tables)


def decode_capture(data: bytes) -> tuple[list[Frame], Counters]:
    """All accepted frames of a capture as message objects, in wire order, and the
    decoder counters (the capture's end counts as the end of input).

    Building one Python object per frame dominates here, and the streaming decoder does
    that with the fewest steps, so this is the streaming decoder run over the whole
    capture; decode_capture_arrays is the fast path when columns will do."""
    decoder = StreamDecoder()
    frames = decoder.feed(data)
    decoder.flush()
    return frames, decoder.counters
