"""Frame-exact reading of Motion-JPEG AVI files.

OpenCV's FFmpeg demuxer drops an AVI chunk it cannot parse and numbers the frames
after it as if nothing were missing, so every later timestamp is off by the number
of lost frames. Here the AVI index (``idx1``) — or, without one, a scan of the
``movi`` list — gives each frame's own byte range; each JPEG is decoded on its own
and a damaged one is reported at its true position.
"""

from __future__ import annotations

import mmap
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import simplejpeg

from vision.lazy import lazy_module

cv2 = lazy_module("cv2")  # OpenCV takes ~0.3 s to import: loaded at its first use


@dataclass(frozen=True)
class AviIndex:
    fps: float
    width: int
    height: int
    frames: list  # [(offset of the chunk data, size)] in display order
    handler: str


def _chunks(buf, start: int, end: int):
    """(fourcc, data offset, size) of the chunks in [start, end); stops at a bad header."""
    pos = start
    while pos + 8 <= end:
        fourcc = bytes(buf[pos : pos + 4])
        (size,) = struct.unpack_from("<I", buf, pos + 4)
        if pos + 8 + size > len(buf):
            yield fourcc, pos + 8, max(len(buf) - pos - 8, 0)
            return
        yield fourcc, pos + 8, size
        pos += 8 + size + (size & 1)


def read_index(buf) -> AviIndex | None:
    """Parse an AVI's header and frame table; None if it is not a MJPG AVI."""
    if len(buf) < 12 or bytes(buf[0:4]) != b"RIFF" or bytes(buf[8:12]) != b"AVI ":
        return None
    movi = None
    idx1 = None
    fps, width, height, handler = 0.0, 0, 0, ""
    for fourcc, off, size in _chunks(buf, 12, len(buf)):
        if fourcc == b"LIST" and size >= 4:
            kind = bytes(buf[off : off + 4])
            if kind == b"movi":
                movi = (off, off + size)
            elif kind == b"hdrl":
                i = bytes(buf[off : off + size]).find(b"strh")
                if i >= 0 and off + i + 8 + 28 <= len(buf):
                    base = off + i + 8
                    if bytes(buf[base : base + 4]) == b"vids":
                        handler = bytes(buf[base + 4 : base + 8]).decode("latin-1")
                        scale, rate = struct.unpack_from("<II", buf, base + 20)
                        fps = rate / scale if scale else 0.0
                j = bytes(buf[off : off + size]).find(b"strf")
                if j >= 0:
                    width, height = struct.unpack_from("<ii", buf, off + j + 8 + 4)
                    compression = bytes(buf[off + j + 8 + 16 : off + j + 8 + 20]).decode("latin-1")
                    handler = handler if handler.strip("\0 ") else compression
        elif fourcc == b"idx1":
            idx1 = (off, size)
    if movi is None or handler.upper() != "MJPG":
        return None
    frames = []
    if idx1 is not None:
        off, size = idx1
        entries = [struct.unpack_from("<4sIII", buf, off + 16 * k) for k in range(size // 16)]
        video = [(o, s) for ck, _, o, s in entries if ck[2:4] in (b"dc", b"db")]
        if video:
            # Offsets are relative to the 'movi' fourcc in most writers, absolute in some.
            rel_base = movi[0]
            first = video[0][0]
            base = rel_base if bytes(buf[rel_base + first + 2 : rel_base + first + 4]) in (b"dc", b"db") else 0
            frames = [(base + o + 8, s) for o, s in video]
    if not frames:
        pos = movi[0] + 4
        end = movi[1]
        while pos + 8 <= end:
            fourcc = bytes(buf[pos : pos + 4])
            (size,) = struct.unpack_from("<I", buf, pos + 4)
            if fourcc[2:4] in (b"dc", b"db") and pos + 8 + size <= len(buf):
                frames.append((pos + 8, size))
                pos += 8 + size + (size & 1)
                continue
            # A damaged header: resynchronise on the next video chunk id.
            nxt = bytes(buf[pos + 1 : end]).find(b"00dc")
            if nxt < 0:
                break
            frames.append((-1, 0))  # one frame lost here
            pos = pos + 1 + nxt
    return AviIndex(fps, abs(width), abs(height), frames, handler)


def decode_frame(buf, offset: int, size: int):
    """(BGR image, "") or (None, reason) for one indexed frame."""
    if offset < 0:
        return None, "AVI chunk header damaged"
    if offset + size > len(buf) or size < 4:
        return None, "frame data truncated"
    data = np.frombuffer(buf, np.uint8, count=size, offset=offset)
    if data[0] != 0xFF or data[1] != 0xD8:
        return None, "not a JPEG (start-of-image marker missing)"
    tail = bytes(data[-64:]) if size >= 64 else bytes(data)
    if b"\xff\xd9" not in tail:
        return None, "JPEG truncated (end-of-image marker missing)"
    return decode_jpeg(data)


def decode_jpeg(data):
    """(BGR image, "") or (None, reason) for one JPEG.

    simplejpeg (libjpeg-turbo) with its fast integer IDCT and plain chroma upsampling
    decodes a noisy frame 1.5× faster than cv2.imdecode; on synthetic frames the marker
    centroids it yields differ from the accurate decoder's by under 0.01 px in bias
    (tests/vision/test_detect.py checks the decoded path)."""
    try:
        return simplejpeg.decode_jpeg(bytes(data) if not isinstance(data, bytes) else data, "BGR",
                                      fastdct=True, fastupsample=True), ""
    except ValueError as exc:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            return None, f"JPEG data could not be decoded ({exc})"
        return image, ""


def open_mjpeg_avi(path):
    """(mmap buffer, AviIndex) for a MJPG AVI, or None for anything else."""
    path = Path(path)
    with open(path, "rb") as fh:
        head = fh.read(12)
        if head[0:4] != b"RIFF" or head[8:12] != b"AVI ":
            return None
        try:
            buf = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        except ValueError:
            return None
    index = read_index(buf)
    if index is None:
        buf.close()
        return None
    return buf, index
