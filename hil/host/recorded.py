"""Reading a recording for replay: the topics it uses, in recorded order, with the metadata
verified against its digests, and the estimator configuration the live session ran with.
Truncated, damaged or foreign files are refused in one line (`hil.host.mcap_json`, the reader of
the layout `hil.host.recording` writes)."""

from __future__ import annotations

import base64
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from firmware_proto import PROTO_MAJOR
from hil.core.estimation.config import EstimatorConfig
from hil.errors import HilError
from hil.host.mcap_json import open_topics
from hil.host.recording import check_metadata


class ReplayError(HilError):
    """A recording that cannot be replayed; names the file and what is missing or wrong."""


@dataclass
class RecordedMessages:
    """The parts of a recording replay needs, in recorded (write) order."""

    path: Path
    metadata: dict[str, dict[str, str]]
    rx_bytes: bytes
    rx_chunks: int
    live_estimates: list[dict]
    sim_truth: list[dict]
    frames: list[tuple[int, dict]]  # (log_time_ns, foxglove.CompressedImage message)
    camera_truth: list[dict]
    sample_log_time_ns: list[tuple[int, int]] = field(default_factory=list)  # (t_us, log_time_ns)
    topic_counts: dict | None = None  # messages per topic, from the summary (read_header)
    span_ns: tuple[int, int] = (0, 0)  # first and last log time (read_header)
    lost: str | None = None  # a damaged last chunk: what it held (replayed up to it)


# What replay takes from the metadata: a record without its digest is accepted with a warning.
TRUSTED_METADATA = ("rig", "estimator", "session", "device")


def check_protocol(path: Path, metadata: dict[str, dict[str, str]]) -> None:
    """Refuse a recording whose device spoke another major version of the protocol: its
    /wire/rx bytes do not decode with this codec (protocol 2.0 sized the arrays by the rig)."""
    major = metadata.get("device", {}).get("proto_major")
    if major is not None and str(major) != str(PROTO_MAJOR):
        minor = metadata["device"].get("proto_minor", "?")
        raise ReplayError(f"{path}: recorded with protocol {major}.{minor} (its device's INFO); this hil decodes "
                          f"protocol {PROTO_MAJOR}.x: replay it with the parallel-hil version that recorded it")


def verify_metadata(path: Path, metadata: dict[str, dict[str, str]], *, trust: bool = False) -> None:
    """Refuse a recording whose metadata does not match the digests recorded with it."""
    if trust:
        return
    for name, values in metadata.items():
        if check_metadata(name, values) == "altered":
            raise ReplayError(f"{path}: metadata record {name!r} does not match its sha256: the recording's "
                              "metadata was altered after it was recorded (give --trust-metadata to use it anyway)")
    unchecked = [name for name in TRUSTED_METADATA if name in metadata and check_metadata(name, metadata[name]) == "missing"]
    if unchecked:
        print(f"hil: warning: {path}: metadata {', '.join(unchecked)} carry no checksum (an older recording); "
              "not verified", file=sys.stderr)


def _check_exists(path: Path) -> None:
    if not path.is_file():
        hint = " (an interrupted recording? run `hil recover` on the .part file)" if Path(str(path) + ".part").exists() else ""
        raise ReplayError(f"{path}: no such recording{hint}")


def check_recording_metadata(path: Path, metadata, *, trust_metadata: bool = False) -> None:
    if "rig" not in metadata:
        raise ReplayError(f"{path}: no 'rig' metadata record (the rig file the session ran with)")
    verify_metadata(path, metadata, trust=trust_metadata)
    check_protocol(path, metadata)


def read_header(path, *, trust_metadata: bool = False) -> RecordedMessages:
    """A recording's metadata (verified as `read_recording` does) and its summary's message
    counts and time span, without reading one message: what a streaming replay plans with."""
    path = Path(path)
    _check_exists(path)
    topics = ["/wire/rx", "/estimate/live", "/sim/truth", "/camera/truth", "/device/sample", "/camera/image"]
    with open_topics(path, topics, need="/wire/rx") as reader:
        metadata, counts, span = reader.metadata, reader.counts, reader.span_ns
    check_recording_metadata(path, metadata, trust_metadata=trust_metadata)
    return RecordedMessages(path, metadata, b"", 0, [], [], [], [], topic_counts=counts, span_ns=span)


def read_recording(path, *, with_frames: bool = True, trust_metadata: bool = False) -> RecordedMessages:
    """Read the topics replay uses from an MCAP recording; its metadata is verified against the
    recorded digests unless `trust_metadata`."""
    path = Path(path)
    _check_exists(path)
    topics = ["/wire/rx", "/estimate/live", "/sim/truth", "/camera/truth", "/device/sample"]
    if with_frames:
        topics.append("/camera/image")
    rx: list[bytes] = []
    live, truth, frames, cam_truth, sample_times = [], [], [], [], []
    # Truncated, damaged or foreign files are refused there, in one line (hil.host.mcap_json).
    with open_topics(path, topics, need="/wire/rx", damaged_tail="warn") as reader:
        metadata = reader.metadata
        for message in reader.messages():
            _keep(message, rx, live, truth, frames, cam_truth, sample_times)
        lost = reader.lost
    check_recording_metadata(path, metadata, trust_metadata=trust_metadata)
    return RecordedMessages(path, metadata, b"".join(rx), len(rx), live, truth, frames, cam_truth, sample_times,
                            lost=lost)


def _keep(message, rx, live, truth, frames, cam_truth, sample_times) -> None:
    topic, data = message.topic, message.data
    if topic == "/wire/rx":
        rx.append(base64.b64decode(data["data_b64"]))
    elif topic == "/device/sample":
        sample_times.append((data["t_us"], message.log_time_ns))
    elif topic == "/estimate/live":
        live.append(data)
    elif topic == "/sim/truth":
        truth.append(data)
    elif topic == "/camera/image":
        frames.append((message.log_time_ns, data))
    elif topic == "/camera/truth":
        cam_truth.append(data)


def recorded_estimator_config(recorded: RecordedMessages, rig=None):
    """The estimator configuration the live session ran with, if the recording holds it (read for
    the recorded rig's kind when `rig` is given)."""
    for record, key in (("estimator", "toml"), ("session", "estimator_toml")):
        text = recorded.metadata.get(record, {}).get(key)
        if text:
            return EstimatorConfig.from_toml(text, f"{recorded.path} metadata {record}.{key}", rig)
    return None


def json_metadata(recorded: RecordedMessages, record: str, key: str):
    """A metadata value recorded as JSON text, parsed (the text itself where it is not JSON)."""
    value = recorded.metadata.get(record, {}).get(key)
    if value is None:
        return None
    try:
        return json.loads(value)
    except (TypeError, ValueError):
        return value


def nan_if_null(value) -> float:
    """A recorded number, NaN where it was recorded as null (JSON has no NaN)."""
    return float("nan") if value is None else float(value)
