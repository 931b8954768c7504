"""Replay: re-run every estimator on a recorded session and evaluate it against ground truth.

Samples are decoded from the recorded raw wire bytes (`/wire/rx`) with the same decoder the
live session used, converted with the rig recorded in the file, and run through the same
estimators (`hil.estimation`) with the given configuration. Ground truth comes from, in order
of preference unless told otherwise: a video file given on the command line, the camera frames
recorded in the session (both through `vision.pipeline`), or the simulation truth of an
emulated session. The outputs say which one was used.
"""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hil.errors import HilError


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


def read_recording(path, *, with_frames: bool = True) -> RecordedMessages:
    """Read the topics replay uses from an MCAP recording."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = Path(path)
    if not path.is_file():
        hint = " (an interrupted recording? run `hil recover` on the .part file)" if Path(str(path) + ".part").exists() else ""
        raise ReplayError(f"{path}: no such recording{hint}")
    topics = ["/wire/rx", "/estimate/live", "/sim/truth", "/camera/truth", "/device/sample"]
    if with_frames:
        topics.append("/camera/image")
    rx: list[bytes] = []
    live, truth, frames, cam_truth, sample_times = [], [], [], [], []
    metadata: dict[str, dict[str, str]] = {}
    try:
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            for record in reader.iter_metadata():
                metadata[record.name] = dict(record.metadata)
            for _schema, channel, message in reader.iter_messages(topics=topics, log_time_order=False):
                topic = channel.topic
                if topic == "/wire/rx":
                    rx.append(base64.b64decode(json.loads(message.data)["data_b64"]))
                    continue
                data = json.loads(message.data)
                if topic == "/device/sample":
                    sample_times.append((int(data["t_us"]), int(message.log_time)))
                elif topic == "/estimate/live":
                    live.append(data)
                elif topic == "/sim/truth":
                    truth.append(data)
                elif topic == "/camera/image":
                    frames.append((int(message.log_time), data))
                elif topic == "/camera/truth":
                    cam_truth.append(data)
    except (McapError, OSError, ValueError, KeyError) as exc:
        raise ReplayError(f"{path}: unreadable recording: {type(exc).__name__}: {exc}") from exc
    if "rig" not in metadata:
        raise ReplayError(f"{path}: no 'rig' metadata record (the rig file the session ran with)")
    return RecordedMessages(path, metadata, b"".join(rx), len(rx), live, truth, frames, cam_truth, sample_times)


def unwrap_u32(t_us) -> np.ndarray:
    """Unwrap device timestamps (u32 µs, wrapping every 71.6 minutes) to int64."""
    t = np.asarray(t_us, dtype=np.int64).ravel()
    if t.size == 0:
        return t
    steps = np.diff(t) % (1 << 32)
    # A negative step larger than half the range is a wrap; small backward steps stay negative.
    steps = np.where(steps >= (1 << 31), steps - (1 << 32), steps)
    return np.concatenate([[t[0]], t[0] + np.cumsum(steps)])


# --- outputs: per-sample CSV and an MCAP that Foxglove overlays on the recording ---------

def _number(value: float) -> float | None:
    value = float(value)
    return value if np.isfinite(value) else None


def csv_columns(session) -> tuple[list[str], np.ndarray]:
    """Per-sample table of estimates and errors of an EvaluatedSession: (header, (N, K) values)."""
    from hil.evaluation.errors import IMU_NAMES, angle_error_deg, pose_error

    names: list[str] = ["t_s", "truth_x_mm", "truth_y_mm", "truth_gamma_deg"]
    cols: list[np.ndarray] = [session.t_s, *session.truth_pose.T]
    names += [f"truth_{imu}_deg" for imu in IMU_NAMES]
    cols += list(session.truth_angles_deg.T)
    for filt, est in session.angles_deg.items():
        err = angle_error_deg(est, session.truth_angles_deg)
        names += [f"{filt}_{imu}_deg" for imu in IMU_NAMES] + [f"err_{filt}_{imu}_deg" for imu in IMU_NAMES]
        cols += list(est.T) + list(err.T)
    for method, est in session.poses.items():
        err = pose_error(est, session.truth_pose)
        names += [f"{method}_x_mm", f"{method}_y_mm", f"{method}_gamma_deg",
                  f"err_{method}_x_mm", f"err_{method}_y_mm", f"err_{method}_gamma_deg"]
        cols += list(est.T) + [err["x_mm"], err["y_mm"], err["gamma_deg"]]
    for k in range(3):
        names += [f"length_leg{k + 1}_mm", f"truth_length_leg{k + 1}_mm", f"err_length_leg{k + 1}_mm"]
        cols += [session.lengths_mm[:, k], session.truth_lengths_mm[:, k],
                 session.lengths_mm[:, k] - session.truth_lengths_mm[:, k]]
    return names, np.column_stack(cols)


def write_csv(session, path: Path) -> Path:
    names, values = csv_columns(session)
    # 10 significant digits: enough to compare replayed and live numbers sample for sample.
    np.savetxt(path, values, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
    return path


OVERLAY_SCHEMAS = {
    "hil.ReplayPose": {
        "type": "object",
        "properties": {k: {"type": ["number", "null"]} for k in
                       ("x_mm", "y_mm", "gamma_deg", "err_x_mm", "err_y_mm", "err_gamma_deg")}
        | {"t_us": {"type": "integer"}, "method": {"type": "string"}},
    },
    "hil.ReplayOrientation": {
        "type": "object",
        "properties": {"t_us": {"type": "integer"}, "filter": {"type": "string"},
                       "angle_deg": {"type": "array"}, "error_deg": {"type": "array"}},
    },
    "hil.ReplayTruth": {
        "type": "object",
        "properties": {"t_us": {"type": "integer"}, "kind": {"type": "string"},
                       "x_mm": {"type": ["number", "null"]}, "y_mm": {"type": ["number", "null"]},
                       "gamma_deg": {"type": ["number", "null"]}, "angle_deg": {"type": "array"},
                       "length_error_mm": {"type": "array"}},
    },
}


def write_overlay_mcap(session, t_us: np.ndarray, log_time_ns: np.ndarray, path: Path) -> Path:
    """Estimates and errors at the recorded samples' log times, so Foxglove shows them on the
    recording's timeline when both files are opened together."""
    from mcap.writer import CompressionType, Writer

    from hil import __version__
    from hil.evaluation.errors import angle_error_deg, pose_error

    with open(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="", library=f"parallel-hil {__version__} replay")
        schema_ids = {name: writer.register_schema(name, "jsonschema", json.dumps({"title": name, **s}).encode())
                      for name, s in OVERLAY_SCHEMAS.items()}
        channels: dict[str, int] = {}

        def channel(topic: str, schema: str) -> int:
            if topic not in channels:
                channels[topic] = writer.register_channel(topic, "json", schema_ids[schema])
            return channels[topic]

        pose_err = {m: pose_error(est, session.truth_pose) for m, est in session.poses.items()}
        angle_err = {f: angle_error_deg(est, session.truth_angles_deg) for f, est in session.angles_deg.items()}
        length_err = session.lengths_mm - session.truth_lengths_mm
        kind = session.ground_truth_kind
        seq = 0
        for i in range(t_us.size):
            log_ns, pub_ns, t = int(log_time_ns[i]), int(t_us[i]) * 1000, int(t_us[i])

            def add(topic, schema, msg):
                nonlocal seq
                writer.add_message(channel(topic, schema), log_time=log_ns, publish_time=pub_ns,
                                   data=json.dumps(msg, separators=(",", ":")).encode(), sequence=seq)
                seq += 1

            add("/replay/truth", "hil.ReplayTruth", {
                "t_us": t, "kind": kind, "x_mm": _number(session.truth_pose[i, 0]),
                "y_mm": _number(session.truth_pose[i, 1]), "gamma_deg": _number(session.truth_pose[i, 2]),
                "angle_deg": [_number(v) for v in session.truth_angles_deg[i]],
                "length_error_mm": [_number(v) for v in length_err[i]]})
            for method, est in session.poses.items():
                e = pose_err[method]
                add(f"/replay/pose/{method}", "hil.ReplayPose", {
                    "t_us": t, "method": method, "x_mm": _number(est[i, 0]), "y_mm": _number(est[i, 1]),
                    "gamma_deg": _number(est[i, 2]), "err_x_mm": _number(e["x_mm"][i]),
                    "err_y_mm": _number(e["y_mm"][i]), "err_gamma_deg": _number(e["gamma_deg"][i])})
            for filt, est in session.angles_deg.items():
                add(f"/replay/orientation/{filt}", "hil.ReplayOrientation", {
                    "t_us": t, "filter": filt, "angle_deg": [_number(v) for v in est[i]],
                    "error_deg": [_number(v) for v in angle_err[filt][i]]})
        writer.finish()
    return path


# --- decoding the recorded wire bytes --------------------------------------------------

@dataclass
class DecodedSamples:
    """SAMPLE frames decoded from the recorded received bytes."""

    t_us: np.ndarray  # (N,) int64, unwrapped device time
    t_device_us: np.ndarray  # (N,) as on the wire (u32)
    seq: np.ndarray  # (N,) frame sequence numbers
    imu_raw: np.ndarray  # (N, 24) int16 registers, per IMU accel xyz then gyro xyz
    pot_raw: np.ndarray  # (N, 3)
    drive: np.ndarray  # (N, 3)
    state: np.ndarray  # (N,)
    counters: object  # firmware_proto.Counters of the whole capture
    tables: dict  # every decoded message table (SIM_TRUTH, ONBOARD, ...)


def decode_samples(rx_bytes: bytes, source: str = "<recording>") -> DecodedSamples:
    """Decode every frame of the recorded received byte stream with the bulk decoder.

    Corrupted frames are counted in `counters` (the sampling table reports them), never raised.
    """
    from firmware_proto import decode_capture_arrays

    arrays = decode_capture_arrays(rx_bytes)
    table = arrays.tables.get("SAMPLE")
    if table is None or len(table["t_us"]) == 0:
        raise ReplayError(f"{source}: no SAMPLE frames in the {len(rx_bytes)} recorded bytes of /wire/rx")
    t_dev = np.asarray(table["t_us"], dtype=np.int64)
    return DecodedSamples(
        t_us=unwrap_u32(t_dev),
        t_device_us=t_dev,
        seq=np.asarray(table["seq"], dtype=np.int64),
        imu_raw=np.asarray(table["imu"], dtype=np.int64).reshape(-1, 24),
        pot_raw=np.asarray(table["pot"], dtype=np.int64).reshape(-1, 3),
        drive=np.asarray(table["drive"], dtype=np.int64).reshape(-1, 3),
        state=np.asarray(table["state"], dtype=np.int64),
        counters=arrays.counters,
        tables=arrays.tables,
    )


@dataclass
class GroundTruth:
    """Ground truth on its own instants, in device time (µs, unwrapped like the samples)."""

    kind: str  # "simulation", "optical-frames" or "optical-video"
    t_us: np.ndarray  # (M,)
    pose: np.ndarray  # (M, 3) x_mm, y_mm, gamma_deg
    angles_deg: np.ndarray | None  # (M, 4) when the source knows them (simulation)
    alignment: dict  # how camera time was mapped onto device time


def simulation_truth(samples: DecodedSamples, recorded: RecordedMessages) -> GroundTruth | None:
    """SIM_TRUTH from the wire (the emulator sends it with each sample), else /sim/truth."""
    table = samples.tables.get("SIM_TRUTH")
    if table is not None and len(table["t_us"]):
        t = np.asarray(table["t_us"], dtype=np.int64)
        pose = np.asarray(table["pose"], dtype=float).reshape(-1, 3)
        angles = np.asarray(table["angle_deg"], dtype=float).reshape(-1, 4)
    elif recorded.sim_truth:
        t = np.array([m["t_us"] for m in recorded.sim_truth], dtype=np.int64)
        pose = np.array([[_nan(m["x_mm"]), _nan(m["y_mm"]), _nan(m["gamma_deg"])] for m in recorded.sim_truth])
        angles = np.array([[_nan(v) for v in m["angle_deg"]] for m in recorded.sim_truth])
    else:
        return None
    # Truth shares the samples' device clock: unwrap it against the first sample.
    t_unwrapped = samples.t_us[0] + ((t - samples.t_device_us[0] + (1 << 31)) % (1 << 32)) - (1 << 31)
    t_unwrapped = unwrap_u32(t) - unwrap_u32(t)[0] + t_unwrapped[0]
    return GroundTruth("simulation", t_unwrapped, pose, angles, {"method": "same device clock"})


def _nan(value) -> float:
    return float("nan") if value is None else float(value)
