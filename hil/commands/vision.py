"""`hil vision track|calibrate|render`: optical ground truth from red platform markers."""

from __future__ import annotations

import io
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from hil.commands import _args
from hil.host.recording import Recorder
from hil.core.rig import resolve_rig
from hil.host.textfile import TextFileError, read_text
from hil.commands import _vision3d as vision3d
from vision.calibration import Calibration, calibrate_checkerboard
from vision.camera import CameraModel
from vision.camera_calibration import CameraCalibration, load_any
from vision.errors import CalibrationError, VisionError
from vision.pipeline import track
from vision.synthetic import Effects, Occlusion, SyntheticCamera, workspace_trajectory
from vision.synthetic_video import load_truth, render_video
from vision.video import VideoReader

MM_PER_PX = _args.number("mm", 0.0, 1e3, lo_open=True)
PIXEL = _args.number("pixels", -1e5, 1e5)
FPS = _args.number("Hz", 0.0, 1e5, lo_open=True)
SQUARE_MM = _args.number("mm", 0.0, 1e4, lo_open=True)
PLANE_MM = _args.number("mm", -1e6, 1e6)


def register(subparsers) -> None:
    parser = subparsers.add_parser("vision", help="optical ground truth: track red markers, calibrate, render synthetic video")
    sub = parser.add_subparsers(dest="vision_command", metavar="ACTION")
    sub.required = True

    p = sub.add_parser("track", help="track the platform markers in a video and write poses as CSV")
    p.add_argument("video", help="video file (mp4v, MJPG, anything OpenCV's FFmpeg reads)")
    p.add_argument("--rig", required=True, help="rig file or name in rigs/")
    p.add_argument("--calibration", help="calibration JSON from `hil vision calibrate`")
    p.add_argument("--mm-per-px", type=MM_PER_PX, help="simple calibration: plane scale S (x = (u - U0)·S)")
    p.add_argument("--origin-px", type=PIXEL, nargs=2, metavar=("U0", "V0"), help="pixel of the base origin (y = (V0 - v)·S)")
    p.add_argument("--fps", type=FPS, help="frame i is at i/FPS s (default: timestamps file, else container)")
    p.add_argument("--out", required=True, help="output CSV: t_s,x_mm,y_mm,gamma_deg,quality,residual_mm (planar rigs); "
                   "t_s,x_mm,y_mm,z_mm,roll_deg,pitch_deg,yaw_deg,quality,residual_px (spatial rigs, by PnP)")
    p.add_argument("--truth", help="synthetic truth JSON: also report the error against it")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_track)

    p = sub.add_parser("calibrate", help="fit the pixel → base-frame mm calibration and write it")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--checkerboard", help="image (or video: first frame) of a checkerboard lying on the plane")
    src.add_argument("--points", help="CSV with columns u_px,v_px,x_mm,y_mm")
    src.add_argument("--mm-per-px", type=MM_PER_PX, help="write a simple scale calibration instead")
    src.add_argument("--views", nargs="+", metavar="IMAGE",
                     help="full camera calibration (3-D rigs): checkerboard views (images, or a folder of them) "
                          "for the intrinsics; needs --extrinsics")
    p.add_argument("--extrinsics", metavar="IMAGE",
                   help="with --views: one view of the board lying on the base plate at --board-origin-mm "
                        "(gives the camera's pose in the base frame)")
    p.add_argument("--origin-px", type=PIXEL, nargs=2, metavar=("U0", "V0"), help="with --mm-per-px")
    p.add_argument("--board", default="9x6", help="checkerboard inner corners COLSxROWS (default 9x6)")
    p.add_argument("--square-mm", type=SQUARE_MM, default=20.0, help="checkerboard square size")
    p.add_argument("--board-origin-mm", type=PLANE_MM, nargs=2, default=(0.0, 0.0), metavar=("X", "Y"),
                   help="base-frame position of the board's outer corner next to its first inner corner")
    p.add_argument("--no-distortion", action="store_true", help="fit a pure homography (no k1, k2)")
    p.add_argument("--charuco", metavar="COLSxROWS",
                   help="with --views: the views (and --extrinsics) show a ChArUco board of COLSxROWS squares "
                        "(corners identified by their ArUco ids; the board may run off the image)")
    p.add_argument("--marker-mm", type=SQUARE_MM, help="with --charuco: ArUco marker side (default 3/4 of --square-mm)")
    p.add_argument("--aruco-dict", default="DICT_5X5_250", help="with --charuco: OpenCV ArUco dictionary (default DICT_5X5_250)")
    p.add_argument("--k3", choices=("auto", "free", "zero"), default=None,
                   help="with --views: fit k3 (free), hold it at 0 (zero), or fit it and hold it at 0 when it is not "
                        "significant, under 2 standard deviations (auto, the default: on a narrow field k2 and k3 "
                        "cannot be told apart, BENCHMARKS.md issue 14)")
    p.add_argument("--base-markers", metavar="MARKERS.csv",
                   help="with --views: --extrinsics shows markers fixed to the base at these positions "
                        "(columns name,x_mm,y_mm,z_mm), not a board; needs --rig (its [camera] labels them)")
    p.add_argument("--rig", help="with --base-markers: rig file or name in rigs/ (nominal camera, marker diameter)")
    p.add_argument("--force", action="store_true", help="with --views: replace an existing --out file")
    p.add_argument("--out", required=True, help="calibration JSON to write")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_calibrate)

    p = sub.add_parser("render", help="render a synthetic video of the rig with exact ground truth")
    p.add_argument("out", help="file to write: .mp4 (mp4v), .avi (MJPG), or .mcap (CompressedImage + truth)")
    p.add_argument("--rig", required=True, help="rig file or name in rigs/")
    p.add_argument("--duration", type=_args.number("seconds", 0.0, 3600.0, lo_open=True), default=5.0,
                   help="seconds (default 5)")
    p.add_argument("--fps", type=FPS, help="frame rate (default: the rig camera's)")
    p.add_argument("--seed", type=_args.seed, default=0)
    p.add_argument("--fourcc", choices=("mp4v", "MJPG"), help="codec (default from the file extension)")
    p.add_argument("--effects", choices=("clean", "realistic"), default="realistic")
    p.add_argument("--distractors", type=_args.integer("", 0, 100), default=0, help="static red objects off the platform")
    p.add_argument("--link-label", action="store_true", help="a red label moving on leg 1")
    p.add_argument("--occlude", action="append", default=[], metavar="JOINT:T0:T1",
                   help="hide marker JOINT (1-3) behind a link between T0 and T1 s (repeatable)")
    p.add_argument("--rolling-shutter-us", type=_args.number("µs", 0.0, 1e5), default=0.0, help="line delay of a rolling shutter")
    p.add_argument("--k1", type=_args.number("", -1.0, 1.0), default=0.0, help="radial lens distortion of the camera")
    p.add_argument("--tilt-deg", type=_args.number("degrees", -60.0, 60.0), nargs=2, default=(0.0, 0.0), metavar=("TX", "TY"), help="camera tilt")
    p.add_argument("--resolution", type=_args.integer("pixels", 16, 20000), nargs=2, metavar=("W", "H"), help="override the rig camera's")
    p.add_argument("--checkerboard", help="also write a calibration frame (PNG) of a board on the plane")
    p.add_argument("--board", default="9x6", help="inner corners COLSxROWS of that board")
    p.add_argument("--square-mm", type=SQUARE_MM, default=20.0)
    p.add_argument("--board-origin-mm", type=PLANE_MM, nargs=2, metavar=("X", "Y"),
                   help="default: centred on the camera's view")
    p.add_argument("--calibration-views", metavar="DIR",
                   help="spatial rigs: also write 15 board views, a board on the base plate (extrinsics.png) "
                        "and the exact camera.json into DIR (new or empty), for `hil vision calibrate --views`")
    p.add_argument("--charuco", metavar="COLSxROWS",
                   help="with --calibration-views: a ChArUco board of COLSxROWS squares instead of the checkerboard")
    p.add_argument("--marker-mm", type=SQUARE_MM, help="with --charuco: ArUco marker side (default 3/4 of --square-mm)")
    p.add_argument("--aruco-dict", default="DICT_5X5_250", help="with --charuco: OpenCV ArUco dictionary")
    p.add_argument("--base-markers", metavar="MARKERS.csv",
                   help="with --calibration-views: also write base_markers.png, these base markers "
                        "(columns name,x_mm,y_mm,z_mm) seen by the rig camera")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=_render)


# --- helpers ---------------------------------------------------------------------------


def _progress(enabled: bool):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]:>7.1f} fps"),
        TextColumn("{task.fields[counters]}"),
        TimeRemainingColumn(),
        disable=not enabled,
        transient=False,
    )


def _board(text: str) -> tuple[int, int]:
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise VisionError(f"--board must be COLSxROWS such as 9x6, got {text!r}") from None
    if cols < 2 or rows < 2:
        raise VisionError(f"--board needs at least 2x2 inner corners, got {text!r}")
    return cols, rows


def _calibration_from_args(args):
    if args.calibration and args.mm_per_px is not None:
        raise CalibrationError("give either --calibration or --mm-per-px/--origin-px, not both")
    if args.calibration:
        return load_any(args.calibration)
    if args.mm_per_px is not None:
        if args.origin_px is None:
            raise CalibrationError("--mm-per-px needs --origin-px U0 V0")
        return Calibration.scale(args.mm_per_px, args.origin_px)
    raise CalibrationError("a calibration is needed: --calibration FILE or --mm-per-px S --origin-px U0 V0")


# --- track ---------------------------------------------------------------------------


def _track(args) -> int:
    rig = resolve_rig(args.rig)
    if not getattr(rig.mechanism, "planar", False):
        return vision3d.track(args, rig, _progress)
    calibration = _calibration_from_args(args)
    if isinstance(calibration, CameraCalibration):
        calibration = calibration.planar()  # the plane z = 0 of a full calibration
    try:  # fail before the work, not after it
        Path(args.out).open("w").close()
    except OSError as exc:
        raise VisionError(f"{args.out}: cannot write the poses file: {exc.strerror or exc}") from None
    # FFmpeg's own decoder log would interleave with the progress bar; damaged frames
    # are reported below, frame by frame.
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    if str(args.video).lower().endswith(".mcap"):
        reader, total, source = args.video, None, "MCAP /camera/image"
    else:
        reader = VideoReader(args.video, fps=args.fps)
        total, source = reader.frame_count or None, None
    counts = {"ok": 0, "degraded": 0, "invalid": 0, "unreadable": 0}
    start = time.perf_counter()
    show = not args.no_progress and not args.json
    errors_printed = 0

    with _progress(show) as progress:
        task = progress.add_task(Path(args.video).name, total=total, rate=0.0, counters="")

        def on_frame(frame, result):
            nonlocal errors_printed
            if frame.image is None:
                counts["unreadable"] += 1
                counts["invalid"] += 1
                if errors_printed < 20:
                    progress.console.print(f"[yellow]frame {frame.index} (t={frame.t_s:.3f} s): {frame.error}")
                    errors_printed += 1
            else:
                counts[result.quality] += 1
            done = frame.index + 1
            elapsed = time.perf_counter() - start
            progress.update(
                task,
                completed=done,
                rate=done / elapsed if elapsed > 0 else 0.0,
                counters=f"degraded {counts['degraded']}  invalid {counts['invalid']}  unreadable {counts['unreadable']}",
            )

        poses = track(reader, rig, calibration, fps=args.fps, progress=on_frame)
    elapsed = time.perf_counter() - start
    poses.write_csv(args.out)
    summary = {
        "video": str(args.video),
        "frames": len(poses),
        "quality": poses.counts(),
        "timestamps": f"--fps {args.fps:g}" if args.fps else (source or reader.timestamp_source),
        "calibration": calibration.source,
        "elapsed_s": round(elapsed, 3),
        "fps": round(len(poses) / elapsed, 1) if elapsed > 0 else None,
        "out": str(args.out),
    }
    if args.truth:
        summary["error_vs_truth"] = _truth_errors(poses, args.truth)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        q = summary["quality"]
        print(
            f"{summary['frames']} frames ({summary['timestamps']} timestamps): ok {q['ok']}, degraded {q['degraded']}, "
            f"invalid {q['invalid']} (unreadable {q['unreadable']}); {summary['fps']} fps"
        )
        if "error_vs_truth" in summary:
            e = summary["error_vs_truth"]
            print(
                f"vs truth over {e['frames']} frames: RMS x {e['rms_x_mm']:.4f} mm, y {e['rms_y_mm']:.4f} mm, "
                f"gamma {e['rms_gamma_deg']:.4f} deg (max {e['max_position_mm']:.4f} mm, {e['max_gamma_deg']:.4f} deg)"
            )
        print(f"wrote {args.out}")
    return 0


def _truth_errors(poses, truth_path) -> dict:
    truth = load_truth(truth_path)
    n = min(len(poses), truth["t_s"].size)
    if n == 0:
        raise VisionError(f"{truth_path}: no frames to compare")
    est = poses.pose[:n]
    ref = np.column_stack([truth["x_mm"], truth["y_mm"], truth["gamma_deg"]])[:n]
    err = est - ref
    err[:, 2] = (err[:, 2] + 180.0) % 360.0 - 180.0
    ok = np.all(np.isfinite(err), axis=1)
    if not ok.any():
        raise VisionError(f"{truth_path}: no valid pose to compare")
    e = err[ok]
    return {
        "frames": int(ok.sum()),
        "rms_x_mm": float(np.sqrt(np.mean(e[:, 0] ** 2))),
        "rms_y_mm": float(np.sqrt(np.mean(e[:, 1] ** 2))),
        "rms_gamma_deg": float(np.sqrt(np.mean(e[:, 2] ** 2))),
        "max_position_mm": float(np.max(np.hypot(e[:, 0], e[:, 1]))),
        "max_gamma_deg": float(np.max(np.abs(e[:, 2]))),
    }


# --- calibrate -------------------------------------------------------------------------


def _read_points_csv(path):
    import csv

    px, mm = [], []
    try:
        text = read_text(path, what="points file")
    except TextFileError as exc:
        raise CalibrationError(str(exc)) from None
    try:
        reader = csv.DictReader(io.StringIO(text, newline=""))
        need = ["u_px", "v_px", "x_mm", "y_mm"]
        if not reader.fieldnames or any(c not in reader.fieldnames for c in need):
            raise CalibrationError(f"{path}: expected columns u_px,v_px,x_mm,y_mm, got {reader.fieldnames}")
        for row in reader:
            line_no = reader.line_num
            try:
                u, v, x, y = (float(row[k]) for k in need)
            except (TypeError, ValueError):
                raise CalibrationError(f"{path}: line {line_no}: not numbers: {row}") from None
            if not all(map(math.isfinite, (u, v, x, y))):
                raise CalibrationError(f"{path}: line {line_no}: not finite numbers: {row}")
            px.append((u, v))
            mm.append((x, y))
    except csv.Error as exc:
        raise CalibrationError(f"{path}: not a CSV file ({exc})") from None
    return np.array(px), np.array(mm)


def _calibrate(args) -> int:
    import cv2

    if args.views:
        return vision3d.calibrate(args, _board(args.board), _board)
    if args.extrinsics:
        raise CalibrationError("--extrinsics goes with --views (a full camera calibration)")
    for flag, given in (("--charuco", args.charuco), ("--marker-mm", args.marker_mm is not None), ("--k3", args.k3),
                        ("--base-markers", args.base_markers), ("--rig", args.rig), ("--force", args.force)):
        if given:
            raise CalibrationError(f"{flag} goes with --views (a full camera calibration)")
    if args.mm_per_px is not None:
        if args.origin_px is None:
            raise CalibrationError("--mm-per-px needs --origin-px U0 V0")
        cal = Calibration.scale(args.mm_per_px, args.origin_px)
    elif args.points:
        px, mm = _read_points_csv(args.points)
        if len(px) < 4:
            # Calibration.from_points fits an affine map to 3 points, but a camera's map is a
            # homography (8 unknowns): 3 points cannot fix it, nor show its residual.
            raise CalibrationError(f"{args.points}: a homography needs at least 4 points, got {len(px)}")
        cal = Calibration.from_points(px, mm, estimate_distortion=False if args.no_distortion else None, source=args.points)
    else:
        path = Path(args.checkerboard)
        image = cv2.imread(str(path), cv2.IMREAD_COLOR) if path.is_file() else None
        if image is None and path.is_file():
            cap = cv2.VideoCapture(str(path))
            ok, image = cap.read()
            cap.release()
            image = image if ok else None
        if image is None:
            raise CalibrationError(f"{path}: cannot read an image or video frame")
        cal = calibrate_checkerboard(
            image,
            _board(args.board),
            args.square_mm,
            args.board_origin_mm,
            estimate_distortion=not args.no_distortion,
            source=str(path),
        )
    cal.save(args.out)
    d = cal.to_dict()
    if args.json:
        print(json.dumps(d, indent=2))
    elif cal.kind == "scale":
        print(f"scale calibration: {cal.mm_per_px} mm/px, origin at pixel {cal.origin_px}; wrote {args.out}")
    else:
        k1, k2 = cal.dist_coeffs[:2]
        print(
            f"homography from {cal.n_points} points: residual RMS {cal.residual_rms_mm:.4f} mm, "
            f"max {cal.residual_max_mm:.4f} mm; k1 {k1:.5f}, k2 {k2:.5f}; wrote {args.out}"
        )
    return 0


# --- render ----------------------------------------------------------------------------


def _render(args) -> int:
    import cv2

    rig = resolve_rig(args.rig)
    if not getattr(rig.mechanism, "planar", False):
        return vision3d.render(args, rig, _progress, _board)
    for flag, given in (("--calibration-views", args.calibration_views), ("--charuco", args.charuco),
                        ("--base-markers", args.base_markers)):
        if given:
            raise VisionError(f"{flag} is for spatial rigs; planar rigs use --checkerboard")
    out = Path(args.out)
    fourcc = args.fourcc or ("MJPG" if out.suffix.lower() == ".avi" else "mp4v")
    fps = args.fps or rig.camera.fps
    if args.duration <= 0 or fps <= 0:
        raise VisionError("--duration and --fps must be positive")
    occlusions = []
    for spec in args.occlude:
        try:
            j, t0, t1 = spec.split(":")
            occlusions.append(Occlusion(int(j), float(t0), float(t1)))
        except ValueError:
            raise VisionError(f"--occlude expects JOINT:T0:T1 such as 2:1.0:1.5, got {spec!r}") from None
        if occlusions[-1].joint not in (1, 2, 3):
            raise VisionError(f"--occlude {spec!r}: joint must be 1, 2 or 3")
    common = dict(
        n_distractors=args.distractors,
        link_label_distractor=args.link_label,
        occlusions=tuple(occlusions),
        line_delay_s=args.rolling_shutter_us * 1e-6,
    )
    effects = Effects.realistic(**common) if args.effects == "realistic" else Effects(**common)
    overrides = dict(dist_coeffs=(args.k1, 0, 0, 0, 0), tilt_x_deg=args.tilt_deg[0], tilt_y_deg=args.tilt_deg[1])
    if args.resolution:
        overrides.update(width_px=args.resolution[0], height_px=args.resolution[1])
    camera = SyntheticCamera(rig, camera=CameraModel.from_rig(rig, **overrides), effects=effects, seed=args.seed)
    times = np.arange(int(round(args.duration * fps))) / fps
    trajectory = workspace_trajectory(rig, seed=args.seed)
    start = time.perf_counter()
    with _progress(not args.no_progress) as progress:
        task = progress.add_task(out.name, total=times.size, rate=0.0, counters="")

        def on_frame(done):
            elapsed = time.perf_counter() - start
            progress.update(task, completed=done, rate=done / elapsed if elapsed > 0 else 0.0)

        if out.suffix.lower() == ".mcap":
            _render_mcap(camera, rig, out, times, trajectory, on_frame)
        else:
            render_video(camera, out, times, trajectory, fourcc=fourcc, fps=fps, progress=on_frame)
    size = f"{camera.camera.width_px}x{camera.camera.height_px}"
    if out.suffix.lower() == ".mcap":
        print(f"wrote {out} ({times.size} frames, {size}, JPEG /camera/image + /camera/truth, {fps:g} fps)")
    else:
        print(f"wrote {out} ({times.size} frames, {size}, {fourcc}, {fps:g} fps)")
        print(f"wrote {out.name}.truth.json and {out.name}.timestamps.csv")
    if args.checkerboard:
        cols, rows = _board(args.board)
        if args.board_origin_mm is None:
            w, h = camera.camera.image_size
            centre = camera.camera.unproject_to_plane(np.array([(w - 1) / 2, (h - 1) / 2]))
            origin = centre - args.square_mm * np.array([cols + 1, rows + 1]) / 2
        else:
            origin = np.asarray(args.board_origin_mm, dtype=float)
        board, _ = camera.render_checkerboard(origin, args.square_mm, (cols, rows))
        cv2.imwrite(args.checkerboard, board)
        print(
            f"wrote {args.checkerboard} ({cols}x{rows} inner corners, {args.square_mm:g} mm squares, "
            f"board origin {origin[0]:.1f} {origin[1]:.1f} mm)"
        )
    return 0


def _render_mcap(camera, rig, out, times, trajectory, on_frame) -> None:
    """Frames as foxglove.CompressedImage on /camera/image and their truth on /camera/truth,
    as a session recording stores them (hil.host.recording schemas)."""
    import base64

    with Recorder(out) as rec:
        rec.metadata("rig", {"toml": rig.source_text})
        for i, t in enumerate(times):
            jpeg, truth = camera.render_jpeg(lambda r, t=t: trajectory(t + np.asarray(r)), float(t))
            t_us = int(round(t * 1e6))
            stamp = {"sec": t_us // 1_000_000, "nsec": (t_us % 1_000_000) * 1000}
            rec.write("/camera/image", {"timestamp": stamp, "frame_id": "camera",
                                        "data": base64.b64encode(jpeg).decode(), "format": "jpeg"},
                      t_us * 1000, t_us * 1000)
            msg = truth.to_dict()
            msg.update({"t_us": t_us, "frame": i})
            rec.write("/camera/truth", msg, t_us * 1000, t_us * 1000)
            on_frame(i + 1)
