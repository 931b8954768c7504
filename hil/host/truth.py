"""Ground truth for replay, on the samples' device clock and in the core's units (mm + rad):
the simulation truth an emulator sends (SIM_TRUTH on the wire, or /sim/truth), or optical truth
from the recorded camera frames or a video (`vision.pipeline`, its clock mapped onto the device
clock by `hil.host.alignment`), and its interpolation onto the sample instants. Each source
converts its edge units (mm and degrees) with `pose_from_edge` where it reads them."""

from __future__ import annotations

import base64
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hil.core.evaluation.errors import interpolate_truth
from hil.core.kinematics.interface import angular_mask, pose_from_edge, pose_names
from hil.core.rig import loads_rig
from hil.host.alignment import camera_clock_offset, camera_clock_offset_3d
from hil.host.device_time import unwrap_u32
from hil.host.recorded import RecordedMessages, ReplayError, nan_if_null
from hil.host.recorded_samples import DecodedSamples
from vision.calibration import Calibration
from vision.camera import CameraModel
from vision.camera_calibration import CameraCalibration, load_any
from vision.pipeline import track
from vision.pipeline3d import track3d
from vision.video import VideoReader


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
        pose = np.array([[nan_if_null(m[k]) for k in names] for m in recorded.sim_truth])
        angles = np.array([[nan_if_null(v) for v in m["angle_deg"]] for m in recorded.sim_truth])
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
    if getattr(mech, "actuators_from_lengths", None) is not None:
        lengths = mech.lengths(pose)  # what the pots record: a 3-RRS's equivalent legs (mm), not its knees
    if truth.angles is not None:
        angles = interpolate_truth(t_truth_s, truth.angles, t_s, angle_columns=range(truth.angles.shape[1]),
                                   max_gap_s=max_gap_s, period=2 * np.pi)
    else:
        # The paper's optical reference: leg directions from the optically found platform joints.
        angles = mech.body_angles(pose)
    return pose, angles, lengths, joints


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


def load_calibration(path):
    """`--calibration`: a camera calibration (3-D, `hil vision calibrate --views`) or a planar
    one (pixels to plane mm); the optical truth of each kind takes what it can use."""
    return load_any(path)


# vision.pipeline's pose columns: the planar markers' fit (x, y and the in-plane angle)
VISION_POSE = ("x_mm", "y_mm", "gamma_deg")


def optical_truth_measures(rig) -> bool:
    """Whether the camera pipeline measures this rig's whole pose: the planar markers' fit, or
    PnP of a spatial rig's [[markers]] (vision.pipeline3d)."""
    return pose_names(rig.mechanism) == VISION_POSE or _tracked_in_3d(rig)


def _tracked_in_3d(rig) -> bool:
    return bool(rig.markers) and not getattr(rig.mechanism, "planar", False)


def optical_truth(recorded: RecordedMessages, rig, samples: DecodedSamples, *, video=None, calibration=None,
                  platform_rate_dps=None, console=None, min_correlation: float | None = None) -> GroundTruth:
    """Optical ground truth from a video file or the recorded frames, on the device clock.

    The camera clock is mapped onto the device clock by cross-correlating the optical
    platform rate with the platform gyro (`vision.timesync`). `calibration` (pixels to
    plane mm, `vision.calibration`) defaults to the rig's nominal camera, which is exact
    for the synthetic camera; a real camera needs its own (`hil vision calibrate`).
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    if _tracked_in_3d(rig):
        return _optical_truth_3d(recorded, rig, samples, video=video, calibration=calibration, console=console,
                                 min_correlation=min_correlation)
    if not optical_truth_measures(rig):
        raise ReplayError(f"{video or recorded.path}: optical ground truth of a {rig.mechanism.kind} rig "
                          f"({', '.join(pose_names(rig.mechanism))}) needs [[markers]] on its platform in the "
                          f"rig file (at least 4, for PnP), and rig {rig.rig_id} has none: add them, or use "
                          f"--truth simulation")
    if calibration is None:
        calibration = nominal_calibration(rig)
    elif isinstance(calibration, CameraCalibration):
        calibration = calibration.planar()  # the plane z = 0 of a full camera calibration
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
    alignment = {"frames": counts, "calibration": calibration.source}
    alignment.update(camera_clock_offset(pt.t_s, pt.gamma_deg, samples.t_us * 1e-6, platform_rate_dps,
                                         source=video or recorded.path, video=video,
                                         min_correlation=min_correlation))
    offset_s = alignment["offset_s"]
    valid = pt.quality != "invalid"
    pose = pt.pose.copy()
    pose[~valid] = np.nan
    t_us = np.rint((pt.t_s + offset_s) * 1e6).astype(np.int64)
    # vision hands over edge units (mm, degrees): converted once, here
    return GroundTruth(kind, t_us, pose_from_edge(rig.mechanism, pose), None, alignment)


def platform_gyro_body_dps(rig, samples: DecodedSamples) -> np.ndarray | None:
    """(N, 3) deg/s: the platform IMU's gyro in the platform's body frame, or None without one."""
    platform = next((b.name for b in rig.mechanism.bodies if b.role == "platform"), None)
    index = next((i for i, imu in enumerate(rig.imus) if imu.body == platform), None)
    if index is None:
        return None
    imu = rig.imus[index]
    raw = samples.imu_raw.reshape(-1, len(rig.imus), 6)[:, index, 3:6].astype(float)
    return raw * imu.gyro_lsb_dps @ np.asarray(imu.R_body_sensor, dtype=float).T  # columns: sensor axes in the body


def _platform_rotations(rig, pose) -> np.ndarray:
    """(N, 3, 3) platform rotations in the base frame at poses (N, n_pose) mm + rad (NaN rows stay NaN)."""
    mech = rig.mechanism
    body = next(i for i, b in enumerate(mech.bodies) if b.role == "platform")
    R = np.full((len(pose), 3, 3), np.nan)
    ok = np.all(np.isfinite(pose), axis=1)
    if ok.any():
        p = pose[ok]
        R[ok] = mech.body_motion(p, np.zeros_like(p), np.zeros_like(p)).rotations[:, body]
    return R


def _optical_truth_3d(recorded: RecordedMessages, rig, samples: DecodedSamples, *, video=None, calibration=None,
                      console=None, min_correlation: float | None = None) -> GroundTruth:
    """Optical ground truth of a spatial rig: its [[markers]] by PnP (vision.pipeline3d), in the
    recorded /camera/image frames, which the session stamps on the device clock (no alignment
    needed), or in a separate `video` on its own clock, mapped onto the device clock by the
    platform's optical angular speed against its gyro (hil.host.alignment). `calibration`: a
    camera calibration (vision.camera_calibration); default the rig's nominal camera, exact for
    the synthetic camera."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    if calibration is None:
        calibration = CameraCalibration.from_camera_model(CameraModel.from_rig(rig), source=f"rig {rig.rig_id} nominal camera")
    if not isinstance(calibration, CameraCalibration):
        raise ReplayError(f"{calibration.source}: a spatial rig needs a camera calibration (hil vision calibrate --views), "
                          "not a planar one")
    if video is not None:
        video = Path(video)
        # FFmpeg's own log of a damaged file would break the one-line error the reader raises
        os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
        reader = VideoReader(video)
        calibration.check_image_size((reader.width, reader.height), str(video))
        gyro = platform_gyro_body_dps(rig, samples)
        if gyro is None:
            raise ReplayError(f"{video}: the rig has no platform IMU to align a separate video's clock with; "
                              "record the camera frames with the session (--camera synthetic)")
        frames, kind, total = reader, "optical-video", reader.frame_count or None
    elif not recorded.frames:
        raise ReplayError(f"{recorded.path}: no /camera/image frames recorded; record with --camera synthetic or use simulation truth")
    else:
        frames, kind, total = _recorded_frame_iter(recorded.frames), "optical-frames", len(recorded.frames)
    counts = {"ok": 0, "degraded": 0, "invalid": 0}
    with Progress(TextColumn("optical pipeline (PnP)"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console, transient=True, disable=console is None) as progress:
        task = progress.add_task("frames", total=total)

        def on_frame(_frame, result):
            counts[result.quality] += 1
            progress.update(task, advance=1)

        pt = track3d(frames, rig, calibration, progress=on_frame)
    if len(pt) == 0:
        raise ReplayError(f"{video or recorded.path}: no camera frames could be read")
    pose = pt.pose.copy()  # vision.pipeline3d hands over the core's units (mm, rad)
    pose[pt.quality == "invalid"] = np.nan
    alignment = {"frames": counts, "calibration": calibration.source,
                 "median_residual_px": float(np.nanmedian(pt.residual_px)) if np.isfinite(pt.residual_px).any() else None}
    if video is None:
        alignment.update({"method": "recorded frames carry the device clock", "offset_s": 0.0})
    else:
        alignment.update(camera_clock_offset_3d(pt.t_s, _platform_rotations(rig, pose), samples.t_us * 1e-6, gyro,
                                                source=video, video=video, min_correlation=min_correlation))
    t_us = np.rint((pt.t_s + alignment["offset_s"]) * 1e6).astype(np.int64)
    return GroundTruth(kind, t_us, pose, None, alignment)
