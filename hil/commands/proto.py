"""`hil proto decode FILE`: a raw byte capture (or the recorded wire bytes of an MCAP
session, recognised by its magic) as JSON lines, one per message, then a summary line with
the decoder's error counters. Corruption of the wire bytes is counted, never fatal; a
truncated, damaged or foreign recording is refused in one line (hil.host.mcap_json)."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

from firmware_proto import BY_NAME, SCHEMA_HASH, StreamDecoder, message_fields
from hil.errors import HilError
from hil.host.mcap_json import MCAP_MAGIC, StreamedWireStream, WireStream, check_magic

CHUNK_BYTES = 1 << 16
PROGRESS_MIN_BYTES = 8 << 20  # smaller files decode in well under a second


def register(subparsers) -> None:
    parser = subparsers.add_parser("proto", help="the bench's serial protocol: decode captures")
    sub = parser.add_subparsers(dest="proto_command", metavar="ACTION")
    sub.required = True
    decode = sub.add_parser(
        "decode",
        help="decode a raw byte capture into JSON lines (one per message) and a summary of error counters",
    )
    decode.add_argument(
        "file", help="raw bytes as received from the device ('-' for stdin), or a recording (.mcap)"
    )
    decode.add_argument("--topic", default="/wire/rx",
                        help="for a recording: the wire topic to decode (default /wire/rx; /wire/tx for the host's)")
    decode.add_argument("--only", nargs="+", metavar="MSG", help="print only these messages (e.g. SAMPLE LOG)")
    decode.add_argument("--summary-only", action="store_true", help="print only the summary line")
    decode.set_defaults(func=decode_main)


def _open(path: str, topic: str):
    """(stream, total bytes) of what to decode: a recording (recognised by its MCAP magic,
    whatever its name) gives the bytes of its wire topic, anything else is a raw capture."""
    if path == "-":
        stdin = sys.stdin.buffer
        head = stdin.read(len(MCAP_MAGIC))
        if head == MCAP_MAGIC:
            # read record by record as it is decoded: a long recording piped in never sits in memory
            whole = io.BufferedReader(_Prefixed(head, stdin))
            return io.BufferedReader(StreamedWireStream("<stdin>", topic, whole)), None
        return io.BufferedReader(_Prefixed(head, stdin)), None
    p = Path(path)
    try:
        stream = p.open("rb")
        head = stream.read(len(MCAP_MAGIC))
        stream.seek(0)
        size = p.stat().st_size
    except OSError as exc:
        raise HilError(f"{path}: cannot read capture: {exc.strerror}") from None
    if head == MCAP_MAGIC:
        try:
            # read chunk by chunk as it is decoded: a long recording never sits in memory; its
            # progress is measured in the file's bytes
            return io.BufferedReader(WireStream(p, topic, stream)), size
        except BaseException:
            stream.close()
            raise
    if p.suffix.lower() == ".mcap":
        stream.close()
        # A .mcap without the magic is a damaged recording: decoding it as raw bytes would
        # print "0 frames" and succeed.
        check_magic(p, head)
    return stream, size


class _Prefixed(io.RawIOBase):
    """A stream that first returns the bytes already read from it (stdin cannot seek back)."""

    def __init__(self, head: bytes, rest):
        self._head, self._rest = head, rest

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        if self._head:
            n = min(len(buffer), len(self._head))
            buffer[:n], self._head = self._head[:n], self._head[n:]
            return n
        data = self._rest.read1(len(buffer)) if hasattr(self._rest, "read1") else self._rest.read(len(buffer))
        buffer[: len(data)] = data
        return len(data)


def _progress(total: int | None):
    if total is None or total < PROGRESS_MIN_BYTES or not sys.stderr.isatty():
        return None
    from rich.console import Console
    from rich.progress import BarColumn, DownloadColumn, Progress, TextColumn, TransferSpeedColumn

    return Progress(
        TextColumn("decoding"),
        BarColumn(),
        DownloadColumn(),
        TransferSpeedColumn(),
        TextColumn("{task.fields[frames]} frames, {task.fields[errors]} errors"),
        console=Console(stderr=True),
        transient=True,
    )


def decode_main(args) -> int:
    only = {name.upper() for name in args.only} if args.only else None
    if only and not only <= set(BY_NAME):
        unknown = ", ".join(sorted(only - set(BY_NAME)))
        raise HilError(f"--only: unknown message {unknown}; messages are {', '.join(BY_NAME)}")
    stream, total = _open(args.file, args.topic)
    decoder = StreamDecoder()
    per_message: dict[str, int] = {}
    out = sys.stdout
    progress = _progress(total)
    index = 0
    try:
        task = progress.add_task("decode", total=total, frames=0, errors=0) if progress else None
        if progress:
            progress.start()
        while chunk := stream.read(CHUNK_BYTES):
            lines = []
            for frame in decoder.feed(chunk):
                name = frame.msg.NAME
                per_message[name] = per_message.get(name, 0) + 1
                if not args.summary_only and (only is None or name in only):
                    lines.append(
                        json.dumps(
                            {
                                "i": index,
                                "msg": name,
                                "seq": frame.seq,
                                "flags": frame.flags,
                                "fields": message_fields(frame.msg, bytes_as="text"),
                            },
                            separators=(",", ":"),
                        )
                    )
                index += 1
            if lines:
                out.write("\n".join(lines) + "\n")
            if progress:
                c = decoder.counters
                done = getattr(getattr(stream, "raw", None), "file_position", c.bytes)
                progress.update(task, completed=done, frames=c.frames, errors=c.errors)
        decoder.flush()
        c = decoder.counters
        summary = {"summary": {**c.as_dict(), "errors": c.errors, "messages": per_message,
                               "schema_hash": f"{SCHEMA_HASH:#010x}"}}
        out.write(json.dumps(summary) + "\n")
        out.flush()
    except BrokenPipeError:  # e.g. piped into head: stop quietly
        sys.stderr.close()
        return 0
    finally:
        if progress:
            progress.stop()
        stream.close()
    return 0
