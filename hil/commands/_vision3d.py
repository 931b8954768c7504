"""`hil vision track|calibrate|render` for spatial rigs: marker pose by PnP, full camera
calibration and the spatial synthetic camera (vision.pipeline3d, vision.camera_calibration,
vision.synthetic3d). Reached from hil.commands.vision when the rig's kind is not planar."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from hil.core.rig import resolve_rig
from hil.host.outputs import check_output_file
from vision.accuracy3d import errors_vs_truth
from vision.board import calibration_views, render_board
from vision.camera import CameraModel
from vision.camera_calibration import (STD_NAMES, CameraCalibration, calibrate_intrinsics, calibrate_intrinsics_charuco,
                                       extrinsics_from_board, load_any)
from vision.charuco import CharucoSpec, charuco_views, render_charuco
from vision.extrinsics import extrinsics_from_charuco, extrinsics_from_markers, read_base_markers
from vision.synthetic_spheres import render_spheres
from vision.errors import CalibrationError, VisionError
from vision.markers3d import MarkerLayout
from vision.pipeline3d import track3d
from vision.synthetic import Effects
from vision.synthetic3d import SpatialSyntheticCamera, load_truth3d, render_video3d, workspace_trajectory3d
from vision.video import VideoReader

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
NOT_VIEWS = ("extrinsics.png", "base_markers.png")  # what render --calibration-views writes beside the views
N_CALIBRATION_VIEWS = 15


def _camera_calibration(args) -> CameraCalibration:
    if args.mm_per_px is not None or args.origin_px is not None:
        raise CalibrationError("--mm-per-px/--origin-px are for planar rigs; a spatial rig needs --calibration CAL.json "
                               "(hil vision calibrate --views ...)")
    if not args.calibration:
        raise CalibrationError("a spatial rig needs --calibration CAL.json (a camera calibration from hil vision calibrate --views)")
    cal = load_any(args.calibration)
    if not isinstance(cal, CameraCalibration):
        raise CalibrationError(f"{args.calibration}: a planar ({cal.kind}) calibration cannot give a 3-D pose; "
                               "calibrate the camera with hil vision calibrate --views")
    return cal


def track(args, rig, progress_factory) -> int:
    layout = MarkerLayout.from_rig(rig)
    cal = _camera_calibration(args)
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
    if str(args.video).lower().endswith(".mcap"):
        reader, total = args.video, None
        source = "MCAP /camera/image"
    else:
        reader = VideoReader(args.video, fps=args.fps)
        cal.check_image_size((reader.width, reader.height), args.video)
        total, source = reader.frame_count or None, reader.timestamp_source
    truth = load_truth3d(args.truth) if args.truth else None
    try:  # fail before the work, not after it
        Path(args.out).open("w").close()
    except OSError as exc:
        raise VisionError(f"{args.out}: cannot write the poses file: {exc.strerror or exc}") from None
    counts = {"ok": 0, "degraded": 0, "invalid": 0, "unreadable": 0}
    show = not args.no_progress and not args.json
    start = time.perf_counter()
    with progress_factory(show) as progress:
        task = progress.add_task(Path(args.video).name, total=total, rate=0.0, counters="")
        printed = 0

        def on_frame(frame, result):
            nonlocal printed
            if frame.image is None:
                counts["unreadable"] += 1
                counts["invalid"] += 1
                if printed < 20:
                    progress.console.print(f"[yellow]frame {frame.index} (t={frame.t_s:.3f} s): {frame.error}")
                    printed += 1
            else:
                counts[result.quality] += 1
            done = frame.index + 1
            elapsed = time.perf_counter() - start
            progress.update(task, completed=done, rate=done / elapsed if elapsed > 0 else 0.0,
                            counters=f"degraded {counts['degraded']}  invalid {counts['invalid']}  unreadable {counts['unreadable']}")

        poses = track3d(reader, rig, cal, fps=args.fps, progress=on_frame)
    elapsed = time.perf_counter() - start
    poses.write_csv(args.out)
    valid = poses.quality != "invalid"
    summary = {
        "video": str(args.video),
        "frames": len(poses),
        "quality": poses.counts(),
        "timestamps": f"--fps {args.fps:g}" if args.fps else source,
        "calibration": cal.source,
        "markers": list(layout.names),
        "median_residual_px": float(np.median(poses.residual_px[valid])) if valid.any() else None,
        "median_sigma": ({k: float(v) for k, v in zip(layout.edge_names, np.nanmedian(poses.sigma_edge()[valid], axis=0))}
                         if valid.any() else None),
        "elapsed_s": round(elapsed, 3),
        "fps": round(len(poses) / elapsed, 1) if elapsed > 0 else None,
        "out": str(args.out),
    }
    if truth is not None:
        summary["error_vs_truth"] = errors_vs_truth(poses, truth, layout, args.truth)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    q = summary["quality"]
    print(f"{summary['frames']} frames ({summary['timestamps']} timestamps), {len(layout.names)} markers on "
          f"{layout.body_name}: ok {q['ok']}, degraded {q['degraded']}, invalid {q['invalid']} "
          f"(unreadable {q['unreadable']}); median residual {summary['median_residual_px'] or float('nan'):.3f} px; {summary['fps']} fps")
    if truth is not None:
        e = summary["error_vs_truth"]
        print(f"vs truth over {e['frames']} frames: position RMS {e['position_rms_mm']:.4f} mm (max {e['position_max_mm']:.4f}), "
              f"orientation RMS {e['orientation_rms_deg']:.4f} deg (max {e['orientation_max_deg']:.4f}); "
              f"label swaps in {e['label_swap_frames']} frames")
    print(f"wrote {args.out}")
    return 0


def _view_paths(items) -> list[Path]:
    paths = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() in IMAGE_SUFFIXES and q.name not in NOT_VIEWS)
            if not found:
                raise CalibrationError(f"{p}: no images ({', '.join(IMAGE_SUFFIXES)}) in this folder")
            paths += found
        else:
            paths.append(p)
    return paths


def _read_image(path: Path):
    import cv2

    if not path.is_file():
        raise CalibrationError(f"{path}: no such image file")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise CalibrationError(f"{path}: cannot read an image (not a PNG/JPEG, or damaged)")
    return img


def charuco_spec(args, parse_board) -> CharucoSpec | None:
    """The ChArUco board of --charuco/--marker-mm/--aruco-dict/--square-mm, or None."""
    if not args.charuco:
        if args.marker_mm is not None:
            raise CalibrationError("--marker-mm goes with --charuco")
        return None
    squares = parse_board(args.charuco)
    marker = args.marker_mm if args.marker_mm is not None else 0.75 * args.square_mm
    return CharucoSpec(squares, args.square_mm, marker, args.aruco_dict)


def calibrate(args, board, parse_board) -> int:
    if not args.extrinsics:
        raise CalibrationError("--views needs --extrinsics IMAGE: a view of the board lying on the base plate at "
                               "--board-origin-mm (or of the base markers with --base-markers), which places the "
                               "camera in the base frame")
    if args.rig and not args.base_markers:
        raise CalibrationError("--rig goes with --base-markers (its [camera] labels the markers)")
    spec = charuco_spec(args, lambda text: _squares(text, parse_board))
    markers = nominal = None
    if args.base_markers:
        if not args.rig:
            raise CalibrationError("--base-markers needs --rig R: the rig's [camera] is where the markers are looked for")
        rig = resolve_rig(args.rig)
        rig.require("camera", for_command="hil vision calibrate --base-markers")
        markers = read_base_markers(args.base_markers)
        nominal = CameraModel.from_rig(rig)
    out = check_output_file(args.out, replace=args.force, hint="give --force to replace it")
    paths = _view_paths(args.views)
    images = [_read_image(p) for p in paths]
    names = [str(p) for p in paths]
    if spec is not None:
        cal = calibrate_intrinsics_charuco(images, spec, names=names, k3=args.k3 or "auto")
    else:
        cal = calibrate_intrinsics(images, board, args.square_mm, names=names, k3=args.k3 or "auto")
    ext = Path(args.extrinsics)
    image = _read_image(ext)
    if markers is not None:
        cal = extrinsics_from_markers(cal, image, markers[1], rig.camera.marker_diameter_mm, nominal, source=str(ext))
    elif spec is not None:
        cal = extrinsics_from_charuco(cal, image, spec, args.board_origin_mm, source=str(ext))
    else:
        cal = extrinsics_from_board(cal, image, board, args.square_mm, args.board_origin_mm, source=str(ext))
    cal.save(out)
    if args.json:
        print(json.dumps(cal.to_dict(), indent=2))
        return 0
    K, d, sd = cal.camera_matrix, cal.dist_coeffs, cal.std_intrinsics
    print(f"camera calibration from {cal.n_views} of {len(paths)} views: RMS {cal.rms_reprojection_px:.4f} px; "
          f"fx {K[0, 0]:.2f} fy {K[1, 1]:.2f} cx {K[0, 2]:.2f} cy {K[1, 2]:.2f} px; "
          f"k1 {d[0]:.5f} k2 {d[1]:.5f} p1 {d[2]:.6f} p2 {d[3]:.6f} "
          + ("k3 held at 0 (not significant)" if "k3 held at 0" in cal.source else f"k3 {d[4]:.5f}"))
    print("  standard deviations: " + ", ".join(f"{n} {v:.3g}" for n, v in zip(STD_NAMES, sd) if not (n == "k3" and v == 0)))
    centre = -cal.R_cam_base.T @ cal.tvec
    print(f"extrinsics from {ext.name}: RMS {cal.extrinsic_rms_px:.4f} px; camera at "
          f"({centre[0]:.1f}, {centre[1]:.1f}, {centre[2]:.1f}) mm in the base frame; wrote {out}")
    return 0


def _squares(text, parse_board):
    try:
        return parse_board(text)
    except VisionError as exc:
        raise CalibrationError(str(exc).replace("--board", "--charuco").replace("inner corners", "squares")) from None


def render(args, rig, progress_factory, parse_board) -> int:
    import cv2

    out = Path(args.out)
    if out.suffix.lower() not in (".avi", ".mp4"):
        raise VisionError(f"{out}: a spatial rig renders to .avi (MJPG) or .mp4 (mp4v)")
    for flag, given in (("--occlude", args.occlude), ("--link-label", args.link_label), ("--checkerboard", args.checkerboard),
                        ("--rolling-shutter-us", args.rolling_shutter_us)):
        if given:
            raise VisionError(f"{flag} is for planar rigs (the spatial camera has links as occluders; "
                              "--calibration-views for calibration)")
    layout = MarkerLayout.from_rig(rig)
    rig.require("camera", for_command="hil vision render")
    views_dir = Path(args.calibration_views) if args.calibration_views else None
    if views_dir is not None and views_dir.exists() and (not views_dir.is_dir() or any(views_dir.iterdir())):
        raise VisionError(f"--calibration-views {views_dir}: must be a new or empty folder (nothing is overwritten)")
    board = parse_board(args.board)
    for flag, given in (("--charuco", args.charuco), ("--base-markers", args.base_markers)):
        if given and views_dir is None:
            raise VisionError(f"{flag} goes with --calibration-views DIR")
    spec = charuco_spec(args, lambda text: _squares(text, parse_board))
    base_markers = read_base_markers(args.base_markers) if args.base_markers else None
    fourcc = args.fourcc or ("MJPG" if out.suffix.lower() == ".avi" else "mp4v")
    fps = args.fps or rig.camera.fps
    common = dict(n_distractors=args.distractors)
    effects = Effects.realistic(**common) if args.effects == "realistic" else Effects(**common)
    overrides = dict(dist_coeffs=(args.k1, 0, 0, 0, 0), tilt_x_deg=args.tilt_deg[0], tilt_y_deg=args.tilt_deg[1])
    if args.resolution:
        overrides.update(width_px=args.resolution[0], height_px=args.resolution[1])
    model = CameraModel.from_rig(rig, **overrides)
    camera = SpatialSyntheticCamera(rig, camera=model, effects=effects, seed=args.seed)
    times = np.arange(int(round(args.duration * fps))) / fps
    trajectory = workspace_trajectory3d(rig, seed=args.seed)
    start = time.perf_counter()
    with progress_factory(not args.no_progress) as progress:
        task = progress.add_task(out.name, total=times.size, rate=0.0, counters="")

        def on_frame(done):
            elapsed = time.perf_counter() - start
            progress.update(task, completed=done, rate=done / elapsed if elapsed > 0 else 0.0)

        render_video3d(camera, out, times, trajectory, fourcc=fourcc, fps=fps, progress=on_frame)
    print(f"wrote {out} ({times.size} frames, {model.width_px}x{model.height_px}, {fourcc}, {fps:g} fps, "
          f"{layout.n_markers} markers on {layout.body_name})")
    print(f"wrote {out.name}.truth.json and {out.name}.timestamps.csv")
    if views_dir is not None:
        views_dir.mkdir(parents=True, exist_ok=True)
        if spec is not None:
            _write_charuco_views(views_dir, model, spec, effects, args)
        else:
            _write_checkerboard_views(views_dir, model, board, effects, args)
        if base_markers is not None:
            img, _ = render_spheres(model, base_markers[1], rig.camera.marker_diameter_mm,
                                    read_noise_dn=effects.read_noise_dn, seed=args.seed + 98)
            cv2.imwrite(str(views_dir / "base_markers.png"), img)
            print(f"wrote base_markers.png ({len(base_markers[0])} base markers of {args.base_markers}) into {views_dir}")
        CameraCalibration.from_camera_model(model, source="synthetic camera model (exact)").save(views_dir / "camera.json")
    return 0


def _write_checkerboard_views(views_dir, model, board, effects, args) -> None:
    import cv2

    cols, rows = board
    size_mm = np.array([(cols + 1) * args.square_mm, (rows + 1) * args.square_mm])
    origin = np.asarray(args.board_origin_mm if args.board_origin_mm is not None else -size_mm / 2, dtype=float)
    centre = origin + size_mm / 2
    K = model.camera_matrix
    # Near enough that the board spans ~3/4 of the image width (the lens field must be
    # seen out to the corners), far enough that a 25° tilt keeps it whole in the frame.
    distance = K[0, 0] * size_mm[0] / (0.73 * model.width_px)
    for i, view in enumerate(calibration_views(model.width_px, model.height_px, K[0, 0], model.dist_coeffs, centre,
                                               N_CALIBRATION_VIEWS, distance_mm=distance, max_tilt_deg=25.0,
                                               seed=args.seed)):
        img, _ = render_board(view, origin, args.square_mm, board, optical_blur_px=effects.optical_blur_px,
                              read_noise_dn=effects.read_noise_dn, seed=args.seed + i)
        cv2.imwrite(str(views_dir / f"view_{i:02d}.png"), img)
    img, _ = render_board(model, origin, args.square_mm, board, optical_blur_px=effects.optical_blur_px,
                          read_noise_dn=effects.read_noise_dn, seed=args.seed + 99)
    cv2.imwrite(str(views_dir / "extrinsics.png"), img)
    print(f"wrote {N_CALIBRATION_VIEWS} board views, extrinsics.png (board origin {origin[0]:.1f} {origin[1]:.1f} mm) "
          f"and the exact camera.json into {views_dir}")


def _write_charuco_views(views_dir, model, spec: CharucoSpec, effects, args) -> None:
    import cv2

    # the board's top-left corner (vision.charuco's origin), the board centred by default
    origin = np.asarray(args.board_origin_mm if args.board_origin_mm is not None
                        else (-spec.size_mm[0] / 2, spec.size_mm[1] / 2), dtype=float)
    centre = origin + np.array([spec.size_mm[0], -spec.size_mm[1]]) / 2
    for i, view in enumerate(charuco_views(model, spec, centre, N_CALIBRATION_VIEWS, seed=args.seed)):
        img = render_charuco(view, origin, spec, optical_blur_px=effects.optical_blur_px,
                             read_noise_dn=effects.read_noise_dn, seed=args.seed + i)
        cv2.imwrite(str(views_dir / f"view_{i:02d}.png"), img)
    img = render_charuco(model, origin, spec, optical_blur_px=effects.optical_blur_px,
                         read_noise_dn=effects.read_noise_dn, seed=args.seed + 99)
    cv2.imwrite(str(views_dir / "extrinsics.png"), img)
    print(f"wrote {N_CALIBRATION_VIEWS} views of the {spec.describe()}, extrinsics.png (board top-left corner "
          f"{origin[0]:.1f} {origin[1]:.1f} mm) and the exact camera.json into {views_dir}")
