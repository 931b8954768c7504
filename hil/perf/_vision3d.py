"""`hil perf vision3d`: the 3-D optical pipeline on synthetic video of the 6-UPS bench.

* Accuracy: 1280×960 MJPG video of the bench camera (1 m above the platform, realistic
  effects: exposure blur, lens blur, read and shot noise, lighting gradient, vignetting,
  white balance, JPEG, four red distractors), tracked with the exact camera and with the
  camera calibrated from the 15 views below; position RMS (mm, body origin), orientation RMS
  (deg, angle of R_est·R_trueᵀ) and label swaps against the renderer's exact truth.
* Speed: the same scene at 1280×720, tracked end to end (decode + detect + label + PnP +
  covariance) on one pinned core with ``cv2.setNumThreads(1)``; median over passes, per
  wall-clock and per CPU second (the machine is shared).
* Calibration: 15 seeded views of a 17×12 board (20 mm squares) by a camera with known f and
  (k1, k2, p1, p2, k3); focal errors in %, each coefficient's error, and the error of the
  fitted lens displacement field over the image relative to the true field's largest
  displacement (the distortion figure: k2 and k3 trade off against each other, the field
  they make together is what the calibration must get right).
"""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from hil.core.rig import resolve_rig
from vision.accuracy3d import errors_vs_truth
from vision.board import calibration_views, render_board
from vision.camera import CameraModel
from vision.camera_calibration import calibrate_intrinsics, extrinsics_from_board
from vision.markers3d import MarkerLayout
from vision.pipeline3d import track3d
from vision.synthetic import Effects
from vision.synthetic3d import SpatialSyntheticCamera, load_truth3d, render_video3d, workspace_trajectory3d

TRUE_DIST = (-0.12, 0.08, 0.0008, -0.0005, 0.0)
BOARD, SQUARE_MM = (17, 12), 20.0
TARGETS = {"position_rms_mm": 0.1, "orientation_rms_deg": 0.05, "fps_720p": 200.0, "focal_pct": 0.2, "distortion_pct": 5.0}


def _pin_one_core():
    import cv2

    cv2.setNumThreads(1)
    if hasattr(os, "sched_setaffinity"):
        cpus = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpus[-1]})


def _calibration(model: CameraModel, effects: Effects):
    """15 views → intrinsics, then the extrinsics from the rig camera's view of a board on the plate."""
    K = model.camera_matrix
    size_mm = np.array([(BOARD[0] + 1) * SQUARE_MM, (BOARD[1] + 1) * SQUARE_MM])
    origin = -size_mm / 2
    views = calibration_views(model.width_px, model.height_px, K[0, 0], model.dist_coeffs, (0.0, 0.0), 15,
                              distance_mm=1150.0, max_tilt_deg=25.0, seed=3)
    images = [render_board(v, origin, SQUARE_MM, BOARD, optical_blur_px=effects.optical_blur_px,
                           read_noise_dn=effects.read_noise_dn, seed=i)[0] for i, v in enumerate(views)]
    start = time.perf_counter()
    cal = calibrate_intrinsics(images, BOARD, SQUARE_MM)
    seconds = time.perf_counter() - start
    plate, _ = render_board(model, origin, SQUARE_MM, BOARD, optical_blur_px=effects.optical_blur_px,
                            read_noise_dn=effects.read_noise_dn, seed=99)
    cal = extrinsics_from_board(cal, plate, BOARD, SQUARE_MM, origin, source="board on the base plate")
    # Lens displacement field over a pixel grid: fitted vs true model, each about its own centre.
    fitted = cal.camera_model()
    u, v = np.meshgrid(np.linspace(0, model.width_px - 1, 33), np.linspace(0, model.height_px - 1, 25))
    grid = np.stack([u, v], axis=-1)
    true_shift = model.distort(grid) - grid
    fit_shift = fitted.distort(grid) - grid
    field_err = float(np.max(np.linalg.norm(fit_shift - true_shift, axis=-1)) / np.max(np.linalg.norm(true_shift, axis=-1)) * 100)
    d_fit, d_true = cal.dist_coeffs, np.asarray(TRUE_DIST)
    coeff = {name: (float((d_fit[i] / d_true[i] - 1) * 100) if d_true[i] else None) for i, name in enumerate(("k1", "k2", "p1", "p2"))}
    return cal, {
        "views": cal.n_views,
        "rms_px": cal.rms_reprojection_px,
        "fx_err_pct": float((cal.camera_matrix[0, 0] / K[0, 0] - 1) * 100),
        "fy_err_pct": float((cal.camera_matrix[1, 1] / K[1, 1] - 1) * 100),
        "coefficient_err_pct": coeff,
        "k3_fitted": float(d_fit[4]),
        "distortion_field_err_pct": field_err,
        "true_max_displacement_px": float(np.max(np.linalg.norm(true_shift, axis=-1))),
        "extrinsic_rms_px": cal.extrinsic_rms_px,
        "camera_centre_err_mm": float(np.linalg.norm(-cal.R_cam_base.T @ cal.tvec - (-model.R_cam_base.T @ model.t_cam_base_mm))),
        "calibrate_s": seconds,
    }


def _track_timed(path, rig, cal):
    start, cpu = time.perf_counter(), time.process_time()
    poses = track3d(path, rig, cal)
    return len(poses) / (time.perf_counter() - start), len(poses) / (time.process_time() - cpu), poses


def run(args) -> int:
    _pin_one_core()
    rig = resolve_rig("stewart_6ups_bench")
    layout = MarkerLayout.from_rig(rig)
    effects = Effects.realistic(n_distractors=4, jpeg_quality=None)  # MJPG: the video itself is JPEG
    model = CameraModel.from_rig(rig, dist_coeffs=TRUE_DIST)
    out = {"rig": rig.rig_id, "markers": layout.n_markers}
    with tempfile.TemporaryDirectory(prefix="hil-bench-vision3d-") as tmp:
        cal, out["calibration"] = _calibration(model, effects)
        cam = SpatialSyntheticCamera(rig, camera=model, effects=effects, seed=11)
        path = Path(tmp) / "accuracy.avi"
        times = np.arange(args.frames) / rig.camera.fps
        render_video3d(cam, path, times, workspace_trajectory3d(rig, seed=11))
        truth = load_truth3d(path.with_name(path.name + ".truth.json"))
        acc = {}
        for name, c in (("exact camera", cam.exact_calibration()), ("calibrated camera", cal)):
            poses = track3d(path, rig, c)
            acc[name] = errors_vs_truth(poses, truth, layout) | {"quality": poses.counts(),
                                                                 "median_residual_px": float(np.nanmedian(poses.residual_px))}
        out["accuracy_1280x960"] = acc
        K = model.camera_matrix.copy()
        K[1, 2] -= 120.0  # 720 rows: the centre row moves up by (960 − 720) / 2
        model720 = CameraModel(1280, 720, K, model.dist_coeffs, model.R_cam_base, model.t_cam_base_mm)
        cam720 = SpatialSyntheticCamera(rig, camera=model720, effects=effects, seed=12)
        path720 = Path(tmp) / "speed_720p.avi"
        render_video3d(cam720, path720, np.arange(args.speed_frames) / rig.camera.fps, workspace_trajectory3d(rig, seed=12, fraction=0.6))
        runs = [_track_timed(path720, rig, cam720.exact_calibration()) for _ in range(args.repeats)]
        out["speed_1280x720"] = {
            "frames": args.speed_frames,
            "repeats": args.repeats,
            "pipeline_fps": statistics.median(r[0] for r in runs),
            "pipeline_cpu_fps": statistics.median(r[1] for r in runs),
            "quality": runs[-1][2].counts(),
        }
    out["load_average_1min"] = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    out["targets"] = TARGETS
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    c = out["calibration"]
    print(f"6-UPS bench, {layout.n_markers} markers, camera 1 m above the platform (load average {out['load_average_1min']:.1f})")
    for name, a in acc.items():
        q = a["quality"]
        print(f"  accuracy 1280x960 ({name}, {a['frames']} frames, ok {q['ok']} degraded {q['degraded']} invalid {q['invalid']}): "
              f"position RMS {a['position_rms_mm']:.4f} mm (target <= 0.1), orientation RMS {a['orientation_rms_deg']:.4f} deg "
              f"(target <= 0.05), label swaps {a['label_swap_frames']}, median residual {a['median_residual_px']:.3f} px")
    s = out["speed_1280x720"]
    print(f"  speed 1280x720, one core: {s['pipeline_fps']:.1f} fps wall, {s['pipeline_cpu_fps']:.1f} fps CPU "
          f"(target >= 200; median of {s['repeats']} passes over {s['frames']} frames)")
    print(f"  calibration from {c['views']} views: RMS {c['rms_px']:.4f} px, fx {c['fx_err_pct']:+.4f} %, fy {c['fy_err_pct']:+.4f} % "
          f"(target 0.2 %), lens field error {c['distortion_field_err_pct']:.2f} % of {c['true_max_displacement_px']:.1f} px (target 5 %); "
          + ", ".join(f"{k} {v:+.2f} %" for k, v in c["coefficient_err_pct"].items() if v is not None)
          + f", k3 {c['k3_fitted']:+.4f} (true 0); camera centre {c['camera_centre_err_mm']:.3f} mm off")
    return 0
