"""`hil proto decode FILE`: a raw byte capture (or the recorded wire bytes of an MCAP
session) as JSON lines, one per message, then a summary line with the decoder's error
counters. Corruption is counted, never fatal."""

from __future__ import annotations

import base64
import io
import json
import sys
from pathlib import Path

from firmware_proto import BY_NAME, SCHEMA_HASH, StreamDecoder, message_fields
from hil.errors import HilError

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


def _recorded_wire(path: Path, topic: str) -> io.BytesIO:
    """The bytes of a recording's wire topic (JSON {"data_b64"} messages), in file order."""
    from mcap.reader import make_reader

    data = bytearray()
    try:
        with path.open("rb") as f:
            for _, channel, message in make_reader(f).iter_messages(topics=[topic], log_time_order=False):
                data += base64.b64decode(json.loads(message.data)["data_b64"])
    except OSError as exc:
        raise HilError(f"{path}: cannot read recording: {exc.strerror}") from None
    except Exception as exc:  # noqa: BLE001 - mcap raises several types for a damaged file
        raise HilError(f"{path}: not a readable MCAP recording ({exc}); try `hil recover` first") from None
    return io.BytesIO(bytes(data))


def _open(path: str, topic: str):
    if path == "-":
        return sys.stdin.buffer, None
    if path.endswith(".mcap"):
        wire = _recorded_wire(Path(path), topic)
        return wire, len(wire.getbuffer())
    p = Path(path)
    try:
        return p.open("rb"), p.stat().st_size
    except OSError as exc:
        raise HilError(f"{path}: cannot read capture: {exc.strerror}") from None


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
                progress.update(task, completed=c.bytes, frames=c.frames, errors=c.errors)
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
        if stream is not sys.stdin.buffer:
            stream.close()
    return 0
