"""Replay: re-run every estimator on a recorded session and evaluate it against ground truth.

Samples are decoded from the recorded raw wire bytes (`/wire/rx`) with the same decoder the
live session used, converted with the rig recorded in the file, and run through the same
estimators (`hil.core.estimation`) with the given configuration. Ground truth comes from, in order
of preference unless told otherwise: a video file given on the command line, the camera frames
recorded in the session (both through `vision.pipeline`), or the simulation truth of an
emulated session. The outputs say which one was used.

Units: ground truth is a pose in the kind's pose coordinates in the core's mm + rad (and body
angles in rad) from the moment it is read: `simulation_truth` converts SIM_TRUTH's and
/sim/truth's degrees, `optical_truth` vision's degrees, each with `pose_from_edge`. Replay
converts back once, with `pose_to_edge`, where it builds the EvaluatedSession (the edge form of
the CSV, the overlay MCAP, metrics.json and the report), whose columns are the kind's edge names.
"""

from __future__ import annotations

import base64
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from firmware_proto import decode_capture_arrays
from firmware_proto.samples import SAMPLE_NAMES, sample_columns
from hil import __version__
from hil.host.device_time import unwrap_u32
from hil.errors import INPUT_ERRORS, HilError
from hil.core.estimation.config import FILTERS, EstimatorConfig, defaults_origin
from hil.core.estimation.pipeline import estimate_batch, pose_method_name
from hil.core.evaluation.errors import POSE_AXES, interpolate_truth
from hil.core.evaluation.evaluated import EvaluatedSession
from hil.core.evaluation.metrics import compute_metrics
from hil.core.evaluation.sampling import lost_samples_before, sampling_stats
from hil.core.kinematics.interface import angular_mask, pose_from_edge, pose_names, pose_to_edge
from hil.host.mcap_json import read_topics
# hil.host.replay's outputs, written by hil.host.replay_outputs
from hil.host.replay_outputs import OVERLAY_SCHEMAS, csv_columns, overlay_schemas, write_csv, write_overlay_mcap  # noqa: F401
from hil.host.recording import check_metadata
from hil.core.rig import loads_rig
from vision.calibration import Calibration
from vision.camera import CameraModel
from vision.pipeline import track
from vision.timesync import DEFAULT_MIN_CORRELATION, check_alignment, estimate_clock_offset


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


# What replay takes from the metadata: a record without its digest is accepted with a warning.
TRUSTED_METADATA = ("rig", "estimator", "session", "device")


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


def read_recording(path, *, with_frames: bool = True, trust_metadata: bool = False) -> RecordedMessages:
    """Read the topics replay uses from an MCAP recording; its metadata is verified against the
    recorded digests unless `trust_metadata`."""
    path = Path(path)
    if not path.is_file():
        hint = " (an interrupted recording? run `hil recover` on the .part file)" if Path(str(path) + ".part").exists() else ""
        raise ReplayError(f"{path}: no such recording{hint}")
    topics = ["/wire/rx", "/estimate/live", "/sim/truth", "/camera/truth", "/device/sample"]
    if with_frames:
        topics.append("/camera/image")
    rx: list[bytes] = []
    live, truth, frames, cam_truth, sample_times = [], [], [], [], []
    # Truncated, damaged or foreign files are refused there, in one line (hil.host.mcap_json).
    metadata, messages = read_topics(path, topics, need="/wire/rx")
    for message in messages:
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
    if "rig" not in metadata:
        raise ReplayError(f"{path}: no 'rig' metadata record (the rig file the session ran with)")
    verify_metadata(path, metadata, trust=trust_metadata)
    return RecordedMessages(path, metadata, b"".join(rx), len(rx), live, truth, frames, cam_truth, sample_times)


# The per-sample outputs (estimates.csv, the Foxglove overlay) live in hil.host.replay_outputs.


# --- decoding the recorded wire bytes --------------------------------------------------

@dataclass
class DecodedSamples:
    """Sample frames (SAMPLE, and SAMPLE_POTS as SAMPLEs without valid IMUs) decoded from the
    recorded received bytes."""

    t_us: np.ndarray  # (N,) int64, unwrapped device time
    t_device_us: np.ndarray  # (N,) as on the wire (u32)
    seq: np.ndarray  # (N,) frame sequence numbers
    imu_raw: np.ndarray  # (N, 6·n_imu) int16 registers, per IMU accel xyz then gyro xyz (0 for SAMPLE_POTS)
    pot_raw: np.ndarray  # (N, n_act)
    drive: np.ndarray  # (N, n_act)
    state: np.ndarray  # (N,)
    counters: object  # firmware_proto.Counters of the whole capture
    tables: dict  # every decoded message table (SIM_TRUTH, ONBOARD, ...)


def decode_samples(rx_bytes: bytes, source: str = "<recording>", rig=None) -> DecodedSamples:
    """Decode every frame of the recorded received byte stream with the bulk decoder.

    The arrays are sized by the recorded counts (protocol 2.0), or by `rig`'s IMUs and
    actuators when given, which the recorded counts must then match (ReplayError naming both).
    Corrupted frames are counted in `counters` (the sampling table reports them), never raised.
    """
    arrays = decode_capture_arrays(rx_bytes)
    table = sample_columns(arrays.tables, None if rig is None else len(rig.imus))
    if table is None:
        raise ReplayError(f"{source}: no SAMPLE or SAMPLE_POTS frames in the {len(rx_bytes)} recorded bytes of /wire/rx")
    if rig is not None:
        sent_imus = table["n_imu"][table["has_imu"]]
        bad_imu = sent_imus[sent_imus != len(rig.imus)]
        bad_act = table["n_act"][table["n_act"] != len(rig.actuators)]
        if len(bad_imu) or len(bad_act):
            raise ReplayError(
                f"{source}: recorded samples carry {int(bad_imu[0]) if len(bad_imu) else len(rig.imus)} IMUs and "
                f"{int(bad_act[0]) if len(bad_act) else len(rig.actuators)} actuators; the recorded rig has "
                f"{len(rig.imus)} and {len(rig.actuators)}")
    t_dev = table["t_us"]
    return DecodedSamples(
        t_us=unwrap_u32(t_dev),
        t_device_us=t_dev,
        seq=table["seq"],
        imu_raw=table["imu"],
        pot_raw=table["pot"],
        drive=table["drive"],
        state=table["state"],
        counters=arrays.counters,
        tables=arrays.tables,
    )


@dataclass
class GroundTruth:
    """Ground truth on its own instants, in device time (µs, unwrapped like the samples), in the
    core's units: `pose` in the kind's pose coordinates, mm + rad; `angles` every body angle
    (the kind's `body_angles` order), rad. Each source converts its edge units where it reads them."""

    kind: str  # "simulation", "optical-frames" or "optical-video"
    t_us: np.ndarray  # (M,)
    pose: np.ndarray  # (M, n_pose) mm + rad
    angles: np.ndarray | None  # (M, n_angles) rad, when the source knows them (simulation)
    alignment: dict  # how camera time was mapped onto device time


def simulation_truth(samples: DecodedSamples, recorded: RecordedMessages, rig=None) -> GroundTruth | None:
    """SIM_TRUTH from the wire (the emulator sends it with each sample), else /sim/truth, for the
    recorded rig's kind (`rig`, by default the recording's own). Both carry edge units (the pose
    in mm and degrees, /sim/truth under the kind's pose edge names; body angles in degrees): they
    are converted to mm + rad here."""
    if rig is None:
        rig = loads_rig(recorded.metadata["rig"]["toml"], f"{recorded.path} metadata rig")
    mech = rig.mechanism
    names = pose_names(mech)
    table = samples.tables.get("SIM_TRUTH")
    if table is not None and len(table["t_us"]):
        t = np.asarray(table["t_us"], dtype=np.int64)
        # counted arrays: the bulk table is zero-padded to the declared maxima
        pose = np.asarray(table["pose"], dtype=float)[:, : int(table["n_pose"].max())]
        angles = np.asarray(table["angle_deg"], dtype=float)[:, : int(table["n_angle"].max())]
    elif recorded.sim_truth:
        t = np.array([m["t_us"] for m in recorded.sim_truth], dtype=np.int64)
        missing = [k for k in names if k not in recorded.sim_truth[0]]
        if missing:
            raise ReplayError(f"{recorded.path}: /sim/truth has no {', '.join(missing)} "
                              f"(rig kind {mech.kind} has pose coordinates {', '.join(names)})")
        pose = np.array([[_nan(m[k]) for k in names] for m in recorded.sim_truth])
        angles = np.array([[_nan(v) for v in m["angle_deg"]] for m in recorded.sim_truth])
    else:
        return None
    n_angles = sum(len(b.angles) for b in mech.bodies)
    if pose.shape[1] != len(names) or angles.shape[1] != n_angles:
        raise ReplayError(f"{recorded.path}: simulation truth carries {pose.shape[1]} pose coordinates and "
                          f"{angles.shape[1]} body angles; rig kind {mech.kind} has {len(names)} "
                          f"({', '.join(names)}) and {n_angles}")
    # Truth shares the samples' device clock: unwrap it with the samples' wrap offset.
    t_unwrapped = unwrap_u32(t) + (samples.t_us[0] - samples.t_device_us[0])
    return GroundTruth("simulation", t_unwrapped, pose_from_edge(mech, pose), np.radians(angles),
                       {"method": "same device clock"})


def _nan(value) -> float:
    return float("nan") if value is None else float(value)


# --- evaluation against ground truth ---------------------------------------------------

def truth_on_samples(rig, truth: GroundTruth, t_us: np.ndarray, max_gap_s: float = 0.1):
    """Ground truth at the sample instants, in the core's units: pose (N, n_pose) mm + rad,
    body angles (N, n_angles) rad, actuator values by inverse kinematics of the nominal rig
    geometry (N, n_act) and platform joints in the base frame (N, n_legs, 3) mm. Angles are
    unwrapped before interpolating, so a step across ±π interpolates through π."""
    mech = rig.mechanism
    t_truth_s = (truth.t_us - t_us[0]) * 1e-6
    t_s = (t_us - t_us[0]) * 1e-6
    pose = interpolate_truth(t_truth_s, truth.pose, t_s, angle_columns=np.flatnonzero(angular_mask(mech)),
                             max_gap_s=max_gap_s, period=2 * np.pi)
    ik = mech.inverse(pose)
    lengths, joints = ik.actuators, ik.platform_joints_mm
    if truth.angles is not None:
        angles = interpolate_truth(t_truth_s, truth.angles, t_s, angle_columns=range(truth.angles.shape[1]),
                                   max_gap_s=max_gap_s, period=2 * np.pi)
    else:
        # The paper's optical reference: leg directions from the optically found platform joints.
        angles = mech.body_angles(pose)
    return pose, angles, lengths, joints


# --- optical ground truth --------------------------------------------------------------

def nominal_calibration(rig):
    """Pixels → plane mm of the rig's nominal camera (exact for the synthetic camera)."""
    cam = CameraModel.from_rig(rig)
    return Calibration("homography", H_mm_from_px=np.linalg.inv(cam.plane_to_undistorted),
                       camera_matrix=np.asarray(cam.camera_matrix, dtype=float), dist_coeffs=np.asarray(cam.dist_coeffs, dtype=float),
                       image_size=cam.image_size, source=f"rig {rig.rig_id} nominal camera")


def _decode_frame(item):
    import cv2

    _log_ns, msg = item
    ts = msg.get("timestamp", {})
    t_s = float(ts.get("sec", 0)) + float(ts.get("nsec", 0)) * 1e-9
    buf = np.frombuffer(base64.b64decode(msg["data"]), dtype=np.uint8)
    return t_s, cv2.imdecode(buf, cv2.IMREAD_COLOR)


def _recorded_frame_iter(frames):
    """(t_s, image) of the recorded JPEG frames, in order, decoded one at a time (a
    thread pool was measured slower: OpenCV's decoder already uses the cores it can)."""
    for item in frames:
        yield _decode_frame(item)


def _frame_count(video) -> int | None:
    import cv2

    cap = cv2.VideoCapture(str(video))
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()
    return n if n > 0 else None


# vision.pipeline's pose columns: the planar markers' fit (x, y and the in-plane angle)
VISION_POSE = ("x_mm", "y_mm", "gamma_deg")


def optical_truth_measures(rig) -> bool:
    """Whether the camera pipeline measures this rig's whole pose."""
    return pose_names(rig.mechanism) == VISION_POSE


def optical_truth(recorded: RecordedMessages, rig, samples: DecodedSamples, *, video=None, calibration=None,
                  platform_rate_dps=None, console=None, min_correlation: float | None = None) -> GroundTruth:
    """Optical ground truth from a video file or the recorded frames, on the device clock.

    The camera clock is mapped onto the device clock by cross-correlating the optical
    platform rate with the platform gyro (`vision.timesync`). `calibration` (pixels to
    plane mm, `vision.calibration`) defaults to the rig's nominal camera, which is exact
    for the synthetic camera; a real camera needs its own (`hil vision calibrate`).
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    if not optical_truth_measures(rig):
        raise ReplayError(f"{video or recorded.path}: optical ground truth measures planar poses "
                          f"({', '.join(VISION_POSE)}); rig kind {rig.mechanism.kind} has "
                          f"{', '.join(pose_names(rig.mechanism))}: use --truth simulation")
    if calibration is None:
        calibration = nominal_calibration(rig)
    if video is not None:
        video = Path(video)
        if not video.is_file():
            raise ReplayError(f"{video}: no such video file")
        frames, kind, total = str(video), "optical-video", _frame_count(video)
    else:
        if not recorded.frames:
            raise ReplayError(f"{recorded.path}: no /camera/image frames recorded; give --video or use simulation truth")
        frames, kind, total = _recorded_frame_iter(recorded.frames), "optical-frames", len(recorded.frames)
    counts = {"ok": 0, "degraded": 0, "invalid": 0}
    with Progress(TextColumn("optical pipeline"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("{task.fields[rate]:.0f} frames/s, lost {task.fields[lost]}"), TimeElapsedColumn(),
                  console=console, transient=True, disable=console is None) as progress:
        task = progress.add_task("frames", total=total, rate=0.0, lost=0)
        start = time.perf_counter()

        def on_frame(_frame, result):
            counts[result.quality] = counts.get(result.quality, 0) + 1
            done = sum(counts.values())
            progress.update(task, advance=1, rate=done / max(time.perf_counter() - start, 1e-9),
                            lost=counts.get("invalid", 0))

        pt = track(frames, rig, calibration, progress=on_frame)
    if len(pt) == 0:
        raise ReplayError(f"{video or recorded.path}: no camera frames could be read")
    t_dev_s = samples.t_us * 1e-6
    # Two coarse hypotheses: the camera already runs on the device clock (recorded frames
    # stamped by the session), or the two streams started together (a separate video).
    starts_s = float(t_dev_s[0] - pt.t_s[0])
    candidates = [0.0] if abs(starts_s) < 0.25 else [0.0, starts_s]
    alignment = {"frames": counts, "calibration": calibration.source}
    if platform_rate_dps is not None:
        span = float(min(t_dev_s[-1] - t_dev_s[0], pt.t_s[-1] - pt.t_s[0]))
        best = None
        for coarse_s in candidates:
            try:
                off = estimate_clock_offset(pt.t_s + coarse_s, pt.gamma_deg, t_dev_s, platform_rate_dps,
                                            max_offset_s=min(0.5, span / 8))
            except INPUT_ERRORS:  # vision's VisionError: no alignment at this coarse offset
                continue
            if best is None or off.correlation > best[1].correlation:
                best = (coarse_s, off)
        if best is None:
            raise ReplayError(f"{video or recorded.path}: camera and device streams could not be aligned in time "
                              "(too short an overlap, or the platform did not rotate)")
        if video is not None:
            # A separate video may be of another session; recorded frames are this one's by construction.
            check_alignment(best[1], DEFAULT_MIN_CORRELATION if min_correlation is None else min_correlation, video)
        offset_s = best[0] + best[1].offset_s
        alignment.update(method="platform gyro vs optical rate cross-correlation", coarse_offset_s=best[0],
                         offset_s=offset_s, correlation=best[1].correlation)
    else:
        offset_s = starts_s
        alignment.update(method="stream starts", offset_s=offset_s)
    valid = pt.quality != "invalid"
    pose = pt.pose.copy()
    pose[~valid] = np.nan
    t_us = np.rint((pt.t_s + offset_s) * 1e6).astype(np.int64)
    # vision hands over edge units (mm, degrees): converted once, here
    return GroundTruth(kind, t_us, pose_from_edge(rig.mechanism, pose), None, alignment)


# --- estimators ------------------------------------------------------------------------

# /estimate/live method names of recordings made before the LLS estimators had one name each
OLD_LIVE_METHODS = {"lls_13": "lls2", "lls_123": "lls3"}


def edge_pose(mech, pose, x_mm, y_mm, gamma_deg) -> np.ndarray:
    """(N, n_pose) edge-unit pose of one estimate, columns `pose_names(mech)`: the estimator's own
    x/y/γ views where they are the whole pose (the planar kind, whose LLS γ is the filtered
    platform angle itself, so its numbers stay bit for bit), else `pose_to_edge` of its mm + rad pose."""
    if pose_names(mech) == POSE_AXES:
        return np.column_stack([x_mm, y_mm, gamma_deg])
    return pose_to_edge(mech, pose)


@dataclass
class EstimatorRun:
    angles_deg: dict  # filter -> (N, n_angles), columns Estimates.angle_names
    poses: dict  # method -> (N, n_pose) edge units, columns pose_names(kind)
    lengths_mm: np.ndarray  # (N, n_act) potentiometer lengths
    rate_dps: np.ndarray  # (N, n_angles) body angle rates
    by_filter: dict  # filter -> hil.core.estimation.pipeline.Estimates


def run_estimators(rig, config, samples: DecodedSamples) -> EstimatorRun:
    """Every orientation filter, LLS on every configured leg set, and NR, in batch form."""
    imu_raw = samples.imu_raw.reshape(-1, len(rig.imus), 6)
    angles, poses, by_filter = {}, {}, {}
    nr_est = None
    for filt in FILTERS:
        # NR depends on the lengths only: computed once, with the configured filter's run.
        with_pots = filt == config.filter
        est = estimate_batch(rig, config.with_(filter=filt), samples.t_us, imu_raw,
                             samples.pot_raw if with_pots else None)
        by_filter[filt] = est
        angles[filt] = est.angle_deg
        for track in est.lls.values():
            poses[pose_method_name(track.legs, filt)] = edge_pose(rig.mechanism, track.pose, track.x_mm, track.y_mm,
                                                                  track.gamma_deg)
        if with_pots:
            nr_est = est
    poses["nr"] = edge_pose(rig.mechanism, nr_est.pose["nr"], nr_est.nr_x_mm, nr_est.nr_y_mm, nr_est.nr_gamma_deg)
    return EstimatorRun(angles, poses, nr_est.pot_lengths_mm, by_filter[config.filter].rate_dps, by_filter)


def _platform_angle_column(mech) -> int:
    """The column of the platform's first body angle (the planar γ) among the body angles."""
    col = 0
    for body in mech.bodies:
        if body.role == "platform":
            return col
        col += len(body.angles)
    raise ReplayError(f"rig kind {mech.kind} declares no platform body")


def config_summary(config, origin: str, axes=POSE_AXES) -> str:
    """One line of the configuration; `axes`: the kind's pose edge names (the NR guess's units)."""
    def nums(values):
        return "/".join(f"{v:g}" for v in values)

    q = "; ".join(f"({a:g}, {b:g})" for a, b in config.kalman_q)
    sets = ", ".join("{" + ",".join(map(str, s)) + "}" for s in config.lls_leg_sets)
    guess = ", ".join(f"{v:g}°" if name.endswith("_deg") else f"{v:g} mm"
                      for v, name in zip(config.nr_initial_guess, axes))
    return (f"{origin}: complementary τ = {nums(config.tau)}; Kalman diag Q = {q}, R = {nums(config.kalman_r)}; "
            f"LLS legs {sets}; NR {config.nr_iterations} iterations from ({guess})")


# --- the replay ------------------------------------------------------------------------

@dataclass
class ReplayResult:
    session: object  # hil.core.evaluation.evaluated.EvaluatedSession
    samples: DecodedSamples
    truth: GroundTruth
    estimates: EstimatorRun
    config: object  # EstimatorConfig
    log_time_ns: np.ndarray  # (N,) recording log time of each sample (for the overlay MCAP)
    live_check: dict | None
    notes: list[str]


def _json_meta(recorded: RecordedMessages, record: str, key: str):
    value = recorded.metadata.get(record, {}).get(key)
    if value is None:
        return None
    try:
        return json.loads(value)
    except (TypeError, ValueError):
        return value


def recorded_estimator_config(recorded: RecordedMessages, rig=None):
    """The estimator configuration the live session ran with, if the recording holds it (read for
    the recorded rig's kind when `rig` is given)."""
    for record, key in (("estimator", "toml"), ("session", "estimator_toml")):
        text = recorded.metadata.get(record, {}).get(key)
        if text:
            return EstimatorConfig.from_toml(text, f"{recorded.path} metadata {record}.{key}", rig)
    return None


def _log_times(recorded: RecordedMessages, samples: DecodedSamples) -> np.ndarray:
    """Recording log time of each replayed sample: from /device/sample, else device time
    shifted to the recording's first log time."""
    if recorded.sample_log_time_ns:
        known = dict(recorded.sample_log_time_ns)
        out = np.array([known.get(int(t), -1) for t in samples.t_us], dtype=np.int64)
        if np.all(out >= 0):
            return out
    base = recorded.sample_log_time_ns[0][1] if recorded.sample_log_time_ns else 0
    return base + (samples.t_us - samples.t_us[0]) * 1000


def compare_live(recorded: RecordedMessages, live_config, run: EstimatorRun, config, rig,
                 samples: DecodedSamples) -> dict | None:
    """Replayed values against /estimate/live, sample for sample, with the configuration
    the live session used (re-estimated with it when replay was given another one)."""
    if not recorded.live_estimates or live_config is None:
        return None
    if live_config == config:
        est = run.by_filter[config.filter]
        nr_est = next(e for e in run.by_filter.values() if e.nr_x_mm is not None)
    else:
        est = nr_est = estimate_batch(rig, live_config, samples.t_us, samples.imu_raw.reshape(-1, len(rig.imus), 6),
                                      samples.pot_raw)
    config = live_config
    row_of = {int(t): i for i, t in enumerate(samples.t_us)}
    tracks = {name: np.column_stack([tr.x_mm, tr.y_mm, tr.gamma_deg]) for name, tr in est.lls.items()}
    tracks["nr"] = np.column_stack([nr_est.nr_x_mm, nr_est.nr_y_mm, nr_est.nr_gamma_deg])
    compared, missing, max_diff = 0, 0, 0.0
    per_method: dict[str, int] = {}
    for msg in recorded.live_estimates:
        i = row_of.get(int(msg["t_us"]))
        method = OLD_LIVE_METHODS.get(msg["method"], msg["method"])
        track = tracks.get(method)
        if i is None or track is None:
            missing += 1
            continue
        live = np.array([_nan(msg["x_mm"]), _nan(msg["y_mm"]), _nan(msg["gamma_deg"])])
        replayed = track[i]
        both_nan = np.isnan(live) & np.isnan(replayed)
        diff = np.where(both_nan, 0.0, np.abs(live - replayed))
        if not np.all(np.isfinite(diff)):
            diff = np.full(3, np.inf)
        max_diff = max(max_diff, float(diff.max()))
        compared += 1
        per_method[method] = per_method.get(method, 0) + 1
    return {"filter": config.filter, "compared": compared, "unmatched": missing, "max_abs_diff": max_diff,
            "methods": per_method}


def replay_session(path, *, video=None, config_path=None, truth: str = "auto", label: str | None = None,
                   calibration_path=None, console=None, trust_metadata: bool = False,
                   min_alignment_correlation: float | None = None) -> ReplayResult:
    """Decode, estimate, find ground truth and evaluate one recording. `trust_metadata`: use the
    recorded metadata even if it does not match its digests. `min_alignment_correlation`: a
    --video whose clock alignment peaks lower is refused (default vision.timesync's)."""
    path = Path(path)
    want_frames = video is None and truth in ("auto", "frames")
    recorded = read_recording(path, with_frames=want_frames, trust_metadata=trust_metadata)
    rig = loads_rig(recorded.metadata["rig"]["toml"], f"{path} metadata rig")
    notes: list[str] = []
    live_config = recorded_estimator_config(recorded, rig)
    if config_path is not None:
        config = EstimatorConfig.load(config_path, rig)
        origin = str(config_path)
    else:
        defaults = f"defaults ({defaults_origin(rig.mechanism.kind)})"
        config, origin = (live_config, "the recorded live configuration") if live_config else (EstimatorConfig.for_rig(rig), defaults)
    samples = decode_samples(recorded.rx_bytes, str(path), rig)
    run = run_estimators(rig, config, samples)

    sim = simulation_truth(samples, recorded, rig)
    mech = rig.mechanism
    if truth == "auto":
        # a kind the camera cannot measure falls back to simulation truth
        truth = "video" if video is not None else (
            "frames" if recorded.frames and optical_truth_measures(rig) else "simulation")
    if truth in ("video", "frames"):
        if truth == "video" and video is None:
            raise ReplayError(f"{path}: --truth video needs --video")
        calibration = None
        if calibration_path is not None:
            calibration = Calibration.load(calibration_path)
        gt = optical_truth(recorded, rig, samples, video=video if truth == "video" else None,
                           calibration=calibration, platform_rate_dps=run.rate_dps[:, _platform_angle_column(mech)],
                           console=console,
                           min_correlation=min_alignment_correlation)
    else:
        if sim is None:
            raise ReplayError(f"{path}: no simulation truth recorded (a hardware session); give --video or record camera frames")
        gt = sim
    pose, angles, truth_lengths, joints = truth_on_samples(rig, gt, samples.t_us)
    # the one conversion to the edge form of every output (CSV, overlay, metrics.json, report)
    pose, angles = pose_to_edge(mech, pose), np.degrees(angles)
    axes = pose_names(mech)
    est = run.by_filter[config.filter]
    names = {"pose_names": axes, "angle_names": tuple(est.angle_names), "body_names": tuple(b.name for b in mech.bodies),
             "length_names": tuple(a.name for a in mech.actuators)}
    missing = int(np.sum(~np.all(np.isfinite(pose), axis=1)))
    if missing:
        notes.append(f"{missing} of {samples.t_us.size} samples have no ground truth nearby (excluded from statistics)")

    session_conf = _json_meta(recorded, "session", "configuration") or {}
    period = session_conf.get("period_us") if isinstance(session_conf, dict) else None
    sampling = session_sampling(samples, period if isinstance(period, (int, float)) and period > 0 else None)
    period_s = (sampling.mean_period_us or 1e4) * 1e-6
    live = compare_live(recorded, live_config, run, config, rig, samples)
    if live is not None:
        notes.append(f"live estimates ({live['filter']} filter): {live['compared']} compared, "
                     f"max |replayed − live| = {live['max_abs_diff']:.3g}")
    work_mode = session_conf.get("work_mode") if isinstance(session_conf, dict) else None
    source = {
        "session": str(path),
        "ground_truth": gt.kind,
        "ground_truth_alignment": gt.alignment,
        "video": str(video) if video is not None else None,
        "configuration": {"origin": origin, "toml": config.to_toml()},
        "software_version": __version__,
        "recorded_software": recorded.metadata.get("session", {}).get("software"),
        "rig": rig.rig_id,
        "work_mode": work_mode,
        "live_check": live,
    }
    metrics = compute_metrics(period_s=period_s, truth_pose=pose, truth_angles_deg=angles, angles_deg=run.angles_deg,
                              poses=run.poses, lengths_mm=run.lengths_mm, truth_lengths_mm=truth_lengths,
                              sampling=sampling, source=source, imu_dead=est.imu_dead, **names)
    dead = metrics["invalid_samples"]["imu_dead"]
    if any(dead.values()):
        notes.append("dead IMU (registers frozen for " + f"{config.dead_imu_hold_s:g} s): "
                     + ", ".join(f"{body} {n} samples" for body, n in dead.items() if n)
                     + " with NaN angles, excluded from statistics")
    summary = config_summary(config, origin, axes)
    session = EvaluatedSession(label=label or path.stem, t_s=(samples.t_us - samples.t_us[0]) * 1e-6, truth_pose=pose,
                               truth_angles_deg=angles, truth_joints_mm=joints, angles_deg=run.angles_deg,
                               poses=run.poses, lengths_mm=run.lengths_mm, truth_lengths_mm=truth_lengths,
                               metrics=metrics, config_summary=summary, config_toml=config.to_toml(), kind=mech.kind,
                               **names,
                               work_mode=work_mode, notes=list(notes))
    return ReplayResult(session, samples, gt, run, config, _log_times(recorded, samples), live, notes)


def session_sampling(samples: DecodedSamples, period_us=None):
    """Table 2 statistics of the decoded samples: rate, lost samples, CRC errors.
    `period_us`: the session's configured sample period, when the recording says."""
    all_seq, is_sample, is_truth = _frame_sequence(samples)
    lost_before = lost_samples_before(all_seq, is_sample, is_truth, samples.t_us, period_us)
    return sampling_stats(samples.t_us, lost_before, crc_errors=samples.counters.crc)


def _frame_sequence(samples: DecodedSamples):
    """Sequence numbers of all accepted device frames in wire order, and which are samples
    (SAMPLE or SAMPLE_POTS) and which SIM_TRUTH."""
    idx, seq, names = [], [], []
    for name, table in samples.tables.items():
        idx.append(np.asarray(table["index"], dtype=np.int64))
        seq.append(np.asarray(table["seq"], dtype=np.int64))
        names.append(np.full(len(table["index"]), name))
    idx, seq, names = np.concatenate(idx), np.concatenate(seq), np.concatenate(names)
    order = np.argsort(idx, kind="stable")
    return seq[order], np.isin(names[order], SAMPLE_NAMES), names[order] == "SIM_TRUTH"


def write_replay_outputs(result: ReplayResult, out_dir) -> dict[str, Path]:
    """estimates.csv, estimates.mcap (Foxglove overlay) and metrics.json into `out_dir`."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "estimates_csv": write_csv(result.session, out / "estimates.csv"),
        "overlay_mcap": write_overlay_mcap(result.session, result.samples.t_us, result.log_time_ns, out / "estimates.mcap"),
    }
    metrics_path = out / "metrics.json"
    metrics_path.write_text(json.dumps(result.session.metrics, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    paths["metrics"] = metrics_path
    return paths
